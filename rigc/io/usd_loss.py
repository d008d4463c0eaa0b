"""What UsdSkel's half-float joint scales cost, for USD export's lossy report.

SkelAnimation stores `scales` as half floats (the schema's `half3[]`): a scale
s is rounded to 11 significant bits, a relative error of up to 2^-11 (4.9e-4).
`half_scale_loss` measures it on the exported rig: the largest relative change
of any node's local scale, and how far it moves the skinned points (each
node's world matrix rebuilt from its local TRS with the rounded scale, the
skins evaluated with both, in spec units). Unskinned meshes are written as
time-sampled points and lose nothing to it.
"""

from __future__ import annotations

import numpy as np

from rigc.io.rigview import RigExport
from rigc.kernels.rotation import quat_to_matrix

FLOAT32_RELATIVE = 2.0 ** -24  # below this, rounding is no worse than the float32 translations'


def half_scale_loss(rig: RigExport, trs: dict) -> str | None:
    """The lossy-report line for `rig`'s half-float scales, or None if none changes by
    more than float32 round-off (a decomposed scale of 1 - 1e-16 is not a loss).

    trs: rig.local_trs(), node -> (translate (F, 3), quaternion xyzw (F, 4), scale (F, 3)).
    """
    worst, node = FLOAT32_RELATIVE, None
    for name in rig.nodes:
        s = trs[name][2]
        rel = float(np.max(np.abs(_half(s) - s) / np.maximum(np.abs(s), 1e-30))) if s.size else 0.0
        if rel > worst:
            worst, node = rel, name
    if node is None:
        return None
    moved = _skinned_displacement(rig, trs)
    size = max((float(np.abs(m.rest).max(initial=0.0)) for m in rig.meshes), default=0.0)
    effect = (f"moving skinned points up to {moved:.3g} {rig.units}"
              if moved > 1e-12 * max(size, 1.0) else "which moves no skinned point")
    return (f"joint scales: UsdSkel stores them as half floats, up to {worst:.2g} relative "
            f"(node '{node}'), {effect}")


def _half(x: np.ndarray) -> np.ndarray:
    return x.astype(np.float16).astype(np.float64)


def _worlds(rig: RigExport, trs: dict, round_scale: bool) -> dict[str, np.ndarray]:
    """node -> (F, 4, 4) world matrices rebuilt from local TRS (scales rounded or not)."""
    out: dict[str, np.ndarray] = {}
    for name in rig.nodes:  # parents first
        t, q, s = trs[name]
        local = np.zeros((len(t), 4, 4))
        local[:, :3, :3] = quat_to_matrix(q) * (_half(s) if round_scale else s)[:, None, :]
        local[:, :3, 3] = t
        local[:, 3, 3] = 1.0
        parent = rig.parents[name]
        out[name] = local if parent is None else out[parent] @ local
    return out


def _skinned_displacement(rig: RigExport, trs: dict) -> float:
    """Largest |LBS with rounded scales - LBS with exact scales| over skinned points."""
    exact, rounded = _worlds(rig, trs, False), _worlds(rig, trs, True)
    worst = 0.0
    for mesh in rig.meshes:
        skin = mesh.skin
        if skin is None:
            continue
        rest = np.concatenate([mesh.rest, np.ones((len(mesh.rest), 1))], axis=1)  # (V, 4)
        for f in range(len(rig.frames)):
            delta = np.stack([rounded[n][f] - exact[n][f] for n in skin.influences]) \
                @ skin.bind_inverse  # (J, 4, 4)
            moved = np.einsum("vk,vkij,vj->vi", skin.weight, delta[skin.index], rest)[:, :3]
            worst = max(worst, float(np.max(np.linalg.norm(moved, axis=1), initial=0.0)))
    return worst
