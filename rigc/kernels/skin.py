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


def skin_gather(index: np.ndarray, weight: np.ndarray, points: np.ndarray,
                skin_matrices: np.ndarray) -> np.ndarray:
    """Σ_k w_k · M_{j_k} · [p, 1] for points (V,3) or (F|1,V,3) -> (F,V,3), no scipy."""
    mats = skin_matrices[:, :, :3, :]
    pts = points[None] if points.ndim == 2 else points
    out = 0.0
    for k in range(index.shape[1]):
        m = mats[:, index[:, k]]  # (F,V,3,4)
        moved = np.matmul(m[..., :3], pts[..., None])[..., 0] + m[..., 3]
        out = out + weight[None, :, k, None] * moved
    return np.broadcast_to(out, (max(len(mats), len(pts)),) + out.shape[1:])
