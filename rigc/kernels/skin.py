"""Linear blend skinning, as a few large array operations.

    p'_v = Σ_j w_vj · M_j · [p_v, 1],   M_j = jointWorld_j · inverse(bind_j)

With constant bind-space points the whole batch is one sparse product:
S (V × 4J) holds w_vj·[p_v,1] and multiplies the (4J × 3F) stack of every
frame's skinning matrices. With per-frame points (blend shapes upstream) the
blended per-vertex matrices Σ w·M are formed first. Small batches (a pose)
take `skin_gather` instead: the same sum by gathering each influence's
matrices, in plain numpy — importing scipy.sparse costs more (~0.2 s) than a
pose's whole evaluation.
"""

from __future__ import annotations

import numpy as np


def sparse_weights(index: np.ndarray, weight: np.ndarray, joints: int):
    """(V,K) tables -> scipy CSR (V,J)."""
    from scipy import sparse

    v, k = index.shape
    rows = np.repeat(np.arange(v), k)
    return sparse.csr_matrix((weight.ravel(), (rows, index.ravel())), shape=(v, joints))


def lbs_operator(index: np.ndarray, weight: np.ndarray, joints: int, points: np.ndarray):
    """The constant (V × 4J) sparse operator S for fixed bind-space points."""
    from scipy import sparse

    v, k = index.shape
    hom = np.concatenate([points, np.ones((v, 1))], axis=1)  # (V,4)
    rows = np.repeat(np.arange(v), k * 4)
    cols = (index[:, :, None] * 4 + np.arange(4)).reshape(-1)
    vals = (weight[:, :, None] * hom[:, None, :]).reshape(-1)
    return sparse.csr_matrix((vals, (rows, cols)), shape=(v, joints * 4))


def skin_static(operator, skin_matrices: np.ndarray) -> np.ndarray:
    """S (V×4J) with skinning matrices (F,J,4,4) -> (F,V,3)."""
    f, j = skin_matrices.shape[:2]
    m = skin_matrices[:, :, :3, :].transpose(1, 3, 0, 2).reshape(j * 4, f * 3)  # [(j,a),(f,c)]
    out = operator @ m  # (V, F*3)
    return out.reshape(-1, f, 3).transpose(1, 0, 2)


def skin_dynamic(weights_csr, skin_matrices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Per-frame bind-space points (F|1,V,3): blend matrices per vertex, then apply."""
    f = max(skin_matrices.shape[0], points.shape[0])
    j = skin_matrices.shape[1]
    mats = np.broadcast_to(skin_matrices[:, :, :3, :], (f, j, 3, 4))
    m = mats.transpose(1, 0, 2, 3).reshape(j, f * 12)
    blended = (weights_csr @ m).reshape(-1, f, 3, 4).transpose(1, 0, 2, 3)  # (F,V,3,4)
    pts = np.broadcast_to(points, (f,) + points.shape[1:])
    return np.einsum("fvij,fvj->fvi", blended[..., :3], pts) + blended[..., 3]


GATHER_WORK = 1 << 18  # vertex-frames up to which skin_gather is used (~25 MB temporaries)


def csr_rows(cols: np.ndarray, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the entries scipy's CSR holds, in its order: sorted by column, a run of
    equal columns summed in order into its first entry (the others become 0.0, which
    adds nothing)."""
    order = np.argsort(cols, axis=1, kind="stable")
    cols = np.take_along_axis(cols, order, axis=1)
    vals = np.take_along_axis(vals, order, axis=1).copy()
    start = np.zeros(len(cols), dtype=np.int64)  # where the current run of equal columns began
    for p in range(1, cols.shape[1]):
        same = cols[:, p] == cols[:, p - 1]
        start = np.where(same, start, p)
        rows = np.flatnonzero(same)
        vals[rows, start[rows]] += vals[rows, p]
        vals[rows, p] = 0.0
    return cols, vals


def skin_gather(index: np.ndarray, weight: np.ndarray, points: np.ndarray,
                skin_matrices: np.ndarray) -> np.ndarray:
    """The reference's sums without scipy, for small batches: points (V,3) or
    (F|1,V,3) -> (F,V,3), bit for bit what skin_static / skin_dynamic give.

    The sparse products add one CSR entry after another into zeros; here the
    same entries (csr_rows) are added in the same order, each product rounded
    before its sum, so the results are identical, not merely close (a rig whose
    output is sensitive to the last bit, e.g. skin sliding's closest points,
    must not change with the path a pose takes)."""
    f = skin_matrices.shape[0]
    if points.ndim == 2 or points.shape[0] == 1:  # the constant operator S = w·[p, 1]
        pts = points.reshape(-1, 3)
        v, k = index.shape
        hom = np.concatenate([pts, np.ones((v, 1))], axis=1)
        cols, vals = csr_rows((index[:, :, None] * 4 + np.arange(4)).reshape(v, k * 4),
                               (weight[:, :, None] * hom[:, None, :]).reshape(v, k * 4))
        m = skin_matrices[:, :, :3, :].transpose(1, 3, 0, 2)  # (J, 4, F, 3)
        out = np.zeros((v, f, 3))
        for p in range(cols.shape[1]):
            out += vals[:, p, None, None] * m[cols[:, p] // 4, cols[:, p] % 4]
        return out.transpose(1, 0, 2)
    cols, vals = csr_rows(index, weight)
    frames = max(f, len(points))
    mats = np.broadcast_to(skin_matrices[:, :, :3, :], (frames,) + skin_matrices.shape[1:2]
                           + (3, 4)).transpose(1, 0, 2, 3)  # (J, F, 3, 4)
    blended = np.zeros((len(index), frames, 3, 4))
    for p in range(cols.shape[1]):
        blended += vals[:, p, None, None, None] * mats[cols[:, p]]
    blended = blended.transpose(1, 0, 2, 3)
    pts = np.broadcast_to(points, (frames,) + points.shape[1:])
    return np.einsum("fvij,fvj->fvi", blended[..., :3], pts) + blended[..., 3]
