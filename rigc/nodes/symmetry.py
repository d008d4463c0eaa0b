"""`mirror:` on a deformer: its per-vertex data was made for another mesh, reflected.

    deformers:
      - type: blendShape               # also corrective and skinCluster
        mesh: arm_skin_R
        mirror: {mesh: arm_skin_L, plane: yz}   # tolerance: 1e-4 (spec units), replace: [_L, _R]
        targets: [{name: bulge, deltas: [[134, 0, 0.006, 0.012], ...]}]   # arm_skin_L's vertices

The data (blend-shape deltas and full shapes, corrective sculpts and offsets, skin
weights as lists, npz or deformerWeights files, blendWeights) is read for `mesh`,
checked against its vertex count, and carried to this deformer's mesh through the
vertex symmetry map of the two rest meshes (rigc.kernels.symmetry): positions and
directions are reflected, weights move as they are. `replace` renames the influence
names a deformerWeights file gives (its sources are the other side's joints). A
mirrored component writes this field on its copies (rigc.spec.mirror); it can be
written by hand too, e.g. for the other side of one symmetric mesh (mesh: itself).

The default tolerance is 1e-6 × the rest mesh's bounding-box diagonal: procedural
meshes rebuilt from mirrored joints match to rounding (~1e-13 relative).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from rigc.compile.builder import Builder, MeshRecord
from rigc.errors import Mark, SpecError
from rigc.kernels.symmetry import Unpartnered, reflect, symmetry_map
from rigc.spec.base import Identifier, StrictModel, _list_to_tuple

DEFAULT_TOLERANCE = 1e-6  # × the rest mesh's bounding-box diagonal

Pair = Annotated[tuple[str, str], BeforeValidator(_list_to_tuple)]


class VertexMirror(StrictModel):
    mesh: Identifier  # the mesh the per-vertex data was made for
    plane: Literal["yz", "xz", "xy"] = "yz"
    tolerance: float | None = Field(None, gt=0)  # absolute, in spec units
    replace: list[Pair] = Field(default_factory=list)  # names inside data files


@dataclass(frozen=True)
class MirrorMap:
    """Carries per-vertex data given for `source` to the deformer's own mesh.

    partner (W,): the source vertex of each of the mesh's W vertices (None: no
    mirror, the data is the mesh's own and passes unchanged)."""

    source: MeshRecord
    partner: np.ndarray | None = None
    plane: str = "yz"
    replace: tuple[tuple[str, str], ...] = ()

    def points(self, data: np.ndarray) -> np.ndarray:
        """(V, 3) positions or directions of the source's vertices -> (W, 3) the mesh's."""
        return data if self.partner is None else reflect(data[self.partner], self.plane)

    def values(self, data: np.ndarray) -> np.ndarray:
        """(V, ...) per-vertex values (weights) -> (W, ...)."""
        return data if self.partner is None else data[self.partner]

    def sparse(self, index: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sparse (vertex numbers (K,), (K, 3) vectors) of the source -> of the mesh."""
        if self.partner is None:
            return index, delta
        dense = np.zeros((len(self.source.rest), 3))
        dense[index] = delta
        moved = self.points(dense)
        keep = np.flatnonzero(np.any(moved != 0.0, axis=1))
        return keep.astype(np.int64), moved[keep]

    def rename(self, name: str) -> str:
        if not self.replace:
            return name
        pairs = sorted(self.replace, key=lambda p: -len(p[0]))
        table = dict(pairs)
        return re.sub("|".join(re.escape(a) for a, _ in pairs), lambda m: table[m.group()], name)


def vertex_mirror(it) -> VertexMirror:
    """The `mirror:` a mirrored instance's copy of a deformer with per-vertex data gets
    (`it`: its rigc.spec.mirror.MirrorItem): the data stays the original's, for the
    original's mesh, reflected across the instance's plane at lowering."""
    if it.copy.mirror is not None:
        raise SpecError("this deformer's per-vertex data is mirrored already; a mirrored "
                        "instance cannot mirror it again", it.mark("mirror", key=True))
    spec = it.mirror.spec
    if not spec.keep:
        raise SpecError("per-vertex data (weights, blend shapes, correctives) is mirrored from "
                        "the original's mesh, so the original instance must be kept",
                        it.node.mark)
    return VertexMirror(mesh=it.original.mesh, plane=spec.plane,
                        replace=[tuple(p) for p in spec.replace])


def vertex_map(b: Builder, given: VertexMirror | None, mesh: MeshRecord, mark: Mark) -> MirrorMap:
    """The map for a deformer on `mesh` whose data is `given.mesh`'s (identity without)."""
    if given is None:
        return MirrorMap(mesh)
    source = b.mesh(given.mesh, mark)
    if len(source.rest) != len(mesh.rest):
        raise SpecError(f"mirror: mesh '{given.mesh}' has {len(source.rest)} vertices and "
                        f"'{mesh.name}' has {len(mesh.rest)}; per-vertex data mirrors only "
                        "between meshes that are mirror images at rest", mark)
    size = float(np.linalg.norm(np.ptp(mesh.rest, axis=0)))
    tol = given.tolerance if given.tolerance is not None else DEFAULT_TOLERANCE * max(size, 1e-300)
    try:
        partner = symmetry_map(source.rest, mesh.rest, given.plane, tol)
    except Unpartnered as bad:
        raise SpecError(f"mirror: {bad.count} of {bad.total} vertices of mesh '{mesh.name}' have "
                        f"no mirror partner on mesh '{given.mesh}' across the {given.plane} "
                        f"plane within {tol:.3g} (the worst, vertex {bad.vertex}, is "
                        f"{bad.worst:.3g} from the nearest): the rest meshes are not mirror "
                        "images (raise tolerance if they nearly are)", mark) from None
    return MirrorMap(source, partner, given.plane, tuple(given.replace))
