"""Linear blend skinning, as a few large array operations.

    p'_v = Σ_j w_vj · M_j · [p_v, 1],   M_j = jointWorld_j · inverse(bind_j)

With constant bind-space points the whole batch is one sparse product:
S (V × 4J) holds w_vj·[p_v,1] and multiplies the (4J × 3F) stack of every
frame's skinning matrices. With per-frame points (blend shapes upstream) the
blended per-vertex matrices Σ w·M are formed first. The sparse matrices are
rigc.kernels.csr's: scipy's product, without importing scipy.sparse (which
costs more than a pose's whole evaluation), for every call, a pose's included.
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.csr import Csr


def sparse_weights(index: np.ndarray, weight: np.ndarray, joints: int) -> Csr:
    """(V,K) tables -> CSR (V,J), float64; a joint repeated in a row is summed."""
    return Csr.from_rows(index, weight, joints)


def lbs_operator(index: np.ndarray, weight: np.ndarray, joints: int, points: np.ndarray) -> Csr:
    """The constant (V × 4J) sparse operator S for fixed bind-space points, float64:
    S[v, 4j + a] = Σ_k [index_vk = j] w_vk · [p_v, 1]_a."""
    v, k = index.shape
    hom = np.concatenate([points, np.ones((v, 1))], axis=1)  # (V,4)
    cols = (np.asarray(index)[:, :, None] * 4 + np.arange(4)).reshape(v, k * 4)
    vals = (weight[:, :, None] * hom[:, None, :]).reshape(v, k * 4)
    return Csr.from_rows(cols, vals, joints * 4)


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
