"""glTF morph targets -> a rigc blendShape deformer per primitive, with weight curves.

glTF's skinned, morphed vertex is  p' = Σ_j w_j · J_j · (p + Σ_t m_t · d_t)
(morph first, in bind space, then skin), which is rigc's blendShape listed
before the skinCluster on the mesh: each target `d_t` (its POSITION
accessor, sparse or not) becomes a target of the deformer
`<mesh>_blendShape`, named after `mesh.extras.targetNames` where the file
has them (rigc's exporter and Blender write them), else `target<k>`.

- Static weights: the node's `weights`, else the mesh's, else 0.
- Animated weights (a channel with path `weights` on the mesh's node) are
  one curve per target, `<mesh>_blendShape.<target>`: STEP keys with step
  tangents and LINEAR keys with linear tangents (exact at any time, as glTF
  interpolates weights linearly), CUBICSPLINE keys [frame, value, in slope,
  out slope] carrying glTF's tangents per frame (the same Hermite: exact at any
  time).
- Deltas are written inline while they are few, else to one npz per target
  beside the spec (rigc.io.shape_entries).
- Only POSITION is imported; NORMAL and TANGENT targets are noted.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.shape_entries import ShapeTarget, target_entries

_NOT_NAME = re.compile(r"[^A-Za-z0-9_]")


def deformer_name(mesh: str) -> str:
    return f"{mesh}_blendShape"


def target_names(g, node: int, count: int) -> list[str]:
    """Names of a mesh's `count` targets: extras.targetNames (cleaned, unique) or target<k>."""
    mesh = g.doc.meshes[g.doc.nodes[node].mesh]
    extras = mesh.extras if isinstance(mesh.extras, dict) else {}
    given = extras.get("targetNames")
    if not (isinstance(given, list) and len(given) == count
            and all(isinstance(n, str) and n for n in given)):
        given = [f"target{k}" for k in range(count)]
    names: list[str] = []
    taken: set[str] = set()
    for n in given:  # rigc identifiers, unique, and not the deformer's own `envelope`
        base = _NOT_NAME.sub("_", n)
        base = f"t_{base}" if base[0].isdigit() or base == "envelope" else base
        names.append(unused_name(base, taken))
    return names


def unused_name(name: str, taken: set[str]) -> str:
    """`name`, or `name_2`, `name_3`, ...: the first not in `taken` (which it joins)."""
    out, k = name, 1
    while out in taken:
        k += 1
        out = f"{name}_{k}"
    taken.add(out)
    return out


def default_weights(g, node: int, count: int) -> np.ndarray:
    """(T,) the static morph weights: the node's, else the mesh's, else zeros."""
    n = g.doc.nodes[node]
    given = getattr(n, "weights", None)  # pygltflib's Node has no field for them (yet)
    if given is None:
        given = g.doc.meshes[n.mesh].weights
    out = np.zeros(count)
    if given is not None:
        w = np.asarray(given, dtype=np.float64).reshape(-1)[:count]
        out[:len(w)] = w
    if not np.isfinite(out).all():
        raise SpecError(f"'{g.path}': node '{g.names[node]}' has non-finite morph weights",
                        Mark(str(g.path)))
    return out


def morph_deformer(g, node: int, prim, mesh: str, count: int, folder: Path, stem: str,
                   notes: list[str]) -> tuple[list[dict], list]:
    """([blendShape entry] or [], [(file, what, write it)]) for one primitive's targets;
    `count`: the primitive's vertex count."""
    if not prim.targets:
        return [], []
    what = f"mesh '{mesh}'"
    names = target_names(g, node, len(prim.targets))
    weights = default_weights(g, node, len(prim.targets))
    shapes, others = [], set()
    for k, target in enumerate(prim.targets):
        target = target if isinstance(target, dict) else vars(target)
        others |= {a for a, v in target.items() if v is not None and a != "POSITION"}
        if target.get("POSITION") is None:
            shapes.append(np.zeros((count, 3)))
            continue
        delta = g.accessor(target["POSITION"], f"{what} morph target {k} POSITION",
                           ("VEC3",), vertex=True)
        if delta.shape != (count, 3):
            raise SpecError(f"'{g.path}': {what} morph target {k} has {len(delta)} positions; "
                            f"the mesh has {count} vertices", Mark(str(g.path)))
        shapes.append(delta)
    if others:
        notes.append(f"{what}: morph target attributes {', '.join(sorted(others))} not imported "
                     "(rigc recomputes nothing from them; POSITION is)")
    name = deformer_name(mesh)
    targets, writes = target_entries(
        [ShapeTarget(name=t, delta=d, weight=float(w)) for t, d, w in zip(names, shapes, weights)],
        mesh, folder, stem)
    notes.append(f"{what}: {len(targets)} morph targets imported as blendShape '{name}'")
    return [{"type": "blendShape", "name": name, "mesh": mesh, "targets": targets}], writes


def weight_curves(g, clip: int, fps: float, morphed: dict[int, list[dict]],
                  notes: list[str]) -> tuple[dict, tuple[float, float]]:
    """({'<deformer>.<target>': (keys, {"tangents": ...})}, (first, last key time in s)) for
    the clip's `weights` channels, keys (K, 2) [frame, value] or, for CUBICSPLINE, (K, 4)
    [frame, value, in slope, out slope]; `morphed`: glTF node -> its blendShape entries."""
    anim = g.doc.animations[clip]
    out: dict[str, tuple[np.ndarray, dict]] = {}
    lo, hi = math.inf, -math.inf
    for ch in anim.channels:
        node = ch.target.node
        if ch.target.path != "weights" or node is None:
            continue
        if not morphed.get(node):
            notes.append(f"morph weight animation of '{g.names[node]}' not imported (its mesh "
                         "has no imported morph targets)")
            continue
        smp = anim.samplers[ch.sampler]
        what = f"animation channel weights of '{g.names[node]}'"
        interp = g.interpolation(smp, what)
        times = g.accessor(smp.input, what, ("SCALAR",))[:, 0]
        flat = g.accessor(smp.output, what, ("SCALAR",))[:, 0]
        count = len(morphed[node][0]["targets"])
        rows = len(times) * (3 if interp == "CUBICSPLINE" else 1)
        if len(times) == 0 or np.any(np.diff(times) <= 0):
            raise SpecError(f"'{g.path}': {what}: key times must increase", Mark(str(g.path)))
        if flat.size != rows * count:
            raise SpecError(f"'{g.path}': {what} has {flat.size} values; {len(times)} keys of "
                            f"{count} targets need {rows * count}", Mark(str(g.path)))
        values = flat.reshape(rows, count)
        if interp == "CUBICSPLINE":  # rows per key: in tangent, value, out tangent
            keys = [values[1::3], values[0::3] / fps, values[2::3] / fps]  # slopes per frame
        else:
            keys = [values]
        tangent = "step" if interp == "STEP" else "linear"
        lo, hi = min(lo, times[0]), max(hi, times[-1])
        for entry in morphed[node]:
            for k, target in enumerate(entry["targets"]):
                out[f"{entry['name']}.{target['name']}"] = (
                    np.column_stack([times * fps] + [part[:, k] for part in keys]),
                    {"tangents": tangent})
    return out, (lo, hi)
