"""The local translate/rotate/scale channels an exporter writes for each node.

glTF and UsdSkel store a node as T · R · S relative to its parent. rigc's
local matrix (T · [IS] · JO · R · RA · S, rigc.kernels.xform) is that with
jointOrient and rotateAxis folded into R, except when it has shear: a node
under a non-uniformly scaled parent with segmentScaleCompensate, or any
node whose world matrix an IK or constraint writes in a sheared frame.

So, parents first, each node's local matrix is taken relative to the world
matrix a reader rebuilds for its parent from the channels already written
(not rigc's own): a node approximated above does not carry its error down,
every node's error is only its own. Where the local matrix is not a TRS, the
nearest TRS is written: the rotation of its polar decomposition and, for
that rotation, the best scale diag(Rᵀ · M). Those nodes are returned with
the frames and size of the difference, for the lossy report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.kernels.rotation import orthonormalize, quat_from_matrix

SHEAR_TOL = 1e-6  # relative: a local matrix further than this from its T·R·S is reported


@dataclass
class Approximated:
    """A node whose local matrix has no exact TRS at some frames."""

    node: str
    frames: np.ndarray  # (K,) the frames where it differs by more than SHEAR_TOL
    error: float  # the largest difference of a 3x3 entry (relative to the matrix's size)


def nearest_trs(local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, 4, 4) affine -> translate (F, 3), rotation (F, 3, 3), scale (F, 3).

    Exact (T · R · diag(s) == local) when the 3x3 part has no shear; a mirror
    (negative determinant) is a negative x scale.
    """
    linear = local[:, :3, :3]
    sign = np.where(np.linalg.det(linear) < 0.0, -1.0, 1.0)
    flip = np.stack([sign, np.ones_like(sign), np.ones_like(sign)], axis=-1)  # (F, 3)
    unmirrored = linear * flip[:, None, :]
    rot = orthonormalize(unmirrored)
    scale = np.einsum("fij,fij->fj", rot, unmirrored) * flip  # diag(Rᵀ M), sign restored
    return local[:, :3, 3].copy(), rot, scale


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """(F, 4) quaternions with signs flipped so consecutive keys have a non-negative dot."""
    if len(q) < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    sign = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return q * sign[:, None]


def export_locals(nodes: list[str], parents: dict[str, str | None], world: dict[str, np.ndarray],
                  frames: np.ndarray):
    """(trs, posed, approximated) for nodes listed parents first.

    trs[name]: (translate (F, 3), quaternion xyzw (F, 4), scale (F, 3)), signs continuous;
    posed[name]: (F, 4, 4) the world matrix a reader composes from those channels;
    approximated: the nodes written as their nearest TRS.
    """
    trs, posed, approximated = {}, {}, []
    for name in nodes:
        parent = parents[name]
        above = None if parent is None else posed[parent]
        local = world[name] if above is None else np.linalg.solve(above, world[name])
        t, rot, s = nearest_trs(local)
        rebuilt = np.zeros_like(local)
        rebuilt[:, :3, :3] = rot * s[:, None, :]
        rebuilt[:, :3, 3] = t
        rebuilt[:, 3, 3] = 1.0
        err = np.max(np.abs(rebuilt[:, :3, :3] - local[:, :3, :3]), axis=(1, 2))
        size = np.maximum(1.0, np.max(np.abs(local[:, :3, :3]), axis=(1, 2)))
        bad = err > SHEAR_TOL * size
        if bad.any():
            approximated.append(Approximated(name, frames[bad], float(np.max(err / size))))
        posed[name] = rebuilt if above is None else above @ rebuilt
        trs[name] = (t, continuous_quaternions(quat_from_matrix(rot)), s)
    return trs, posed, approximated


def frame_ranges(frames: np.ndarray) -> str:
    """'1:5, 9, 12:14' for sorted frames one apart within a range."""
    parts, start, prev = [], None, None
    for f in map(float, frames):
        if start is None:
            start = prev = f
        elif f == prev + 1.0:
            prev = f
        else:
            parts.append(f"{start:g}" if start == prev else f"{start:g}:{prev:g}")
            start = prev = f
    if start is not None:
        parts.append(f"{start:g}" if start == prev else f"{start:g}:{prev:g}")
    return ", ".join(parts)
