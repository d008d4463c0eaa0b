"""Dual-quaternion skinning (Kavan et al. 2007/2008) with scale and shear.

Skinning matrices map rest (bind) space to deformed space: M = world @ inverse bind.

How scale and shear are handled (Kavan's 'DQS with scale'): each matrix's
3x3 part is split by polar decomposition into A = R @ S, R a rotation and S
symmetric (the scale/shear in rest space), so M p = R (S p) + t. Per vertex,
the S parts are blended linearly (weights normalised to sum 1) and applied to
the rest point; then the blended rigid part (R, t), as a unit dual quaternion,
moves it. Rigid matrices have S = I, so this reduces to plain DQS; a single
influence reproduces M exactly.

Memory: influences are gathered one slot k at a time (a Python loop over the
K influence slots of a vertex, never over frames or joints), so temporaries
are O(F·V), not O(F·V·J) or O(F·V·K).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigc.kernels.rotation import orthonormalize, quat_conjugate, quat_from_matrix, quat_multiply, quat_rotate

Array = NDArray[np.float64]

_TINY = 1e-12


def dual_quaternion_from_matrix(m: ArrayLike) -> tuple[Array, Array, Array]:
    """(..., 4, 4) affine -> (real (..., 4), dual (..., 4), stretch (..., 3, 3)).

    real is the polar rotation of the 3x3 part (w >= 0), dual = t * real / 2
    with t the translation as a pure quaternion, and stretch = R^T A the
    symmetric rest-space scale/shear, so M p = rotate(real, stretch p) + t.
    """
    m = np.asarray(m, dtype=np.float64)
    linear, t = m[..., :3, :3], m[..., :3, 3]
    rotation = orthonormalize(linear)
    real = quat_from_matrix(rotation)
    t_quat = np.concatenate([t, np.zeros(t.shape[:-1] + (1,))], axis=-1)
    return real, 0.5 * quat_multiply(t_quat, real), np.swapaxes(rotation, -1, -2) @ linear


def skin_from_dual_quaternions(
    real: ArrayLike,
    dual: ArrayLike,
    stretch: ArrayLike,
    rest_points: ArrayLike,
    influence_index: ArrayLike,
    influence_weight: ArrayLike,
) -> Array:
    """Blend per-joint dual quaternions real/dual (F, J, 4) and stretch (F, J, 3, 3) onto points.

    rest_points is (V, 3) or (F, V, 3); influence_index (V, K) ints in [0, J)
    and influence_weight (V, K). Any F may be 1 and broadcasts. Per vertex,
    every influence's dual quaternion is sign-aligned to the highest-weight
    influence's (so q and -q give the same result), blended, and divided by
    the norm of the blended real part. Weights are normalised per vertex (DQS
    is insensitive to their sum anyway); a vertex whose weights sum to zero,
    or whose blended real part vanishes, keeps its rest position.
    Returns (F, V, 3) float64.
    """
    real, dual = np.asarray(real, np.float64), np.asarray(dual, np.float64)
    stretch, points = np.asarray(stretch, np.float64), np.asarray(rest_points, np.float64)
    index = np.asarray(influence_index, dtype=np.intp)
    weight = np.asarray(influence_weight, dtype=np.float64)
    n_vertices = index.shape[0]

    total = weight.sum(axis=1)
    unweighted = total == 0.0
    weight = weight / np.where(unweighted, 1.0, total)[:, None]
    pivot = np.take(real, index[np.arange(n_vertices), np.argmax(weight, axis=1)], axis=-2)

    shape = np.broadcast_shapes(real.shape[:-2] + (n_vertices, 3), points.shape)
    blend_real = np.zeros(shape[:-1] + (4,))
    blend_dual = np.zeros(shape[:-1] + (4,))
    stretched = np.zeros(shape)
    for k in range(index.shape[1]):
        joints, w = index[:, k], weight[:, k]
        q_real = np.take(real, joints, axis=-2)
        signed = np.where(np.sum(q_real * pivot, axis=-1) < 0.0, -w, w)[..., None]
        blend_real += signed * q_real
        blend_dual += signed * np.take(dual, joints, axis=-2)
        stretched += w[:, None] * (np.take(stretch, joints, axis=-3) @ points[..., None])[..., 0]

    norm = np.linalg.norm(blend_real, axis=-1, keepdims=True)
    rigid = norm >= _TINY
    blend_real = np.where(rigid, blend_real / np.where(rigid, norm, 1.0), np.array([0.0, 0.0, 0.0, 1.0]))
    blend_dual = np.where(rigid, blend_dual / np.where(rigid, norm, 1.0), 0.0)
    translation = 2.0 * quat_multiply(blend_dual, quat_conjugate(blend_real))[..., :3]
    moved = quat_rotate(blend_real, stretched) + translation
    keep = unweighted[:, None] | ~rigid
    return np.where(keep, np.broadcast_to(points, shape), moved)


def skin_dual_quaternion(
    skin_matrices: ArrayLike,
    rest_points: ArrayLike,
    influence_index: ArrayLike,
    influence_weight: ArrayLike,
) -> Array:
    """Dual-quaternion skinning: skin_matrices (F, J, 4, 4) rest -> deformed; points (V, 3) or (F, V, 3).

    influence_index (V, K) ints, influence_weight (V, K) -> (F, V, 3) float64.
    Scale/shear and degenerate vertices: see the module docstring and
    skin_from_dual_quaternions.
    """
    real, dual, stretch = dual_quaternion_from_matrix(skin_matrices)
    return skin_from_dual_quaternions(real, dual, stretch, rest_points, influence_index, influence_weight)


def skin_weight_blended(lbs_points: ArrayLike, dq_points: ArrayLike, blend: ArrayLike) -> Array:
    """Maya's 'weight blended' skinning: per-vertex blend (V,) of results, 0 = linear, 1 = DQ.

    (1 - b) * lbs + b * dq, so b = 0 and b = 1 return the inputs exactly.
    """
    lbs = np.asarray(lbs_points, dtype=np.float64)
    dq = np.asarray(dq_points, dtype=np.float64)
    b = np.asarray(blend, dtype=np.float64)[:, None]
    return (1.0 - b) * lbs + b * dq
