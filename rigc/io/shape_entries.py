"""Blend-shape targets as spec entries, for the importers (glTF morph targets, USD
BlendShapes): deltas inline while they are few, else in npz files beside the spec.

Inline, a shape is sparse rows [vertex, dx, dy, dz] (its non-zero rows; a shape
with none keeps one zero row, as a target needs a source). Past INLINE_DELTA_ROWS
rows over a mesh's shapes, each shape is an npz `<stem>.<mesh>.<shape>.delta.npz`
holding `index` (K,) and `delta` (K, 3), which the spec reads back under its
containment and size rules (rigc.io.npzdata).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from rigc.io.atomic import atomic_save_npz

INLINE_DELTA_ROWS = 2_000  # a mesh's non-zero delta rows written inline (~100 KB of YAML)


@dataclass
class ShapeTarget:
    """One target: its shape at weight 1 (`delta`: (V, 3) dense, or None when it only has
    inbetweens), its static weight and its inbetweens [(weight, (V, 3) delta)]."""

    name: str
    delta: np.ndarray | None
    weight: float = 0.0
    inbetweens: list[tuple[float, np.ndarray]] = field(default_factory=list)


def target_entries(targets: list[ShapeTarget], mesh: str, folder: Path,
                   stem: str) -> tuple[list[dict], list]:
    """(blendShape `targets:` entries, [(file, what, write it)]) for one mesh's targets."""
    shapes = [d for t in targets for d in [t.delta] + [d for _, d in t.inbetweens]
              if d is not None]
    inline = sum(int(np.any(d != 0.0, axis=1).sum()) for d in shapes) <= INLINE_DELTA_ROWS
    writes: list = []

    def source(delta: np.ndarray, label: str):
        keep = np.flatnonzero(np.any(delta != 0.0, axis=1))
        if inline:
            rows = [[int(i)] + [float(x) + 0.0 for x in delta[i]] for i in keep]
            return rows or [[0, 0.0, 0.0, 0.0]]
        npz = folder / f"{stem}.{mesh}.{label}.delta.npz"
        writes.append((npz, f"blend-shape target '{label}'",
                       partial(atomic_save_npz, npz, {"index": keep, "delta": delta[keep]})))
        return {"file": npz.name}

    entries = []
    for t in targets:
        entry: dict = {"name": t.name}
        if t.weight != 0.0:
            entry["weight"] = float(t.weight)
        if t.delta is not None:
            entry["deltas"] = source(t.delta, t.name)
        if t.inbetweens:
            entry["inbetweens"] = [{"weight": float(w), "deltas": source(d, f"{t.name}_{k}")}
                                   for k, (w, d) in enumerate(t.inbetweens)]
        entries.append(entry)
    return entries, writes
