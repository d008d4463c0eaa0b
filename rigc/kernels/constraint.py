"""Constraint math: weighted target blends and aim frames (pure numpy, radians).

Shapes: F frames (any may be 1 and broadcasts), N targets. Weights are
clipped to >= 0 here; every function reports (or leaves to the caller) the
frames where the result is undefined instead of returning NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigc.kernels.rotation import (
    quat_from_matrix,
    quat_slerp,
    quat_to_matrix,
    quat_weighted_average,
)

Array = NDArray[np.float64]

# A perpendicular part shorter than this (relative to the vector) counts as parallel.
_PARALLEL_EPS = 1e-9
# Aim directions shorter than this (spec units) are undefined.
_TINY = 1e-12

INTERP_TYPES = ("average", "shortest")


def normalized_weights(weights: ArrayLike) -> tuple[Array, Array]:
    """(F,N) weights -> (weights / total with negatives clipped to 0, has_weight (F,) bool).

    A frame whose weights are all zero gets zeros and has_weight False: the
    caller keeps the node's own (base) value there.
    """
    w = np.maximum(np.asarray(weights, dtype=np.float64), 0.0)
    total = w.sum(axis=-1)
    ok = total > 0.0
    return w / np.where(ok, total, 1.0)[..., None], ok


def weighted_points(points: ArrayLike, weights: ArrayLike) -> Array:
    """Σ w_i p_i with normalised weights (F,N) and points (F,N,3) -> (F,3)."""
    return np.einsum("...n,...ni->...i", weights, np.asarray(points, dtype=np.float64))


def blend_rotations(rotations: ArrayLike, weights: ArrayLike, interp: str = "average") -> Array:
    """Blend N rotations (F,N,3,3) by normalised weights (F,N) -> (F,3,3).

    'average' (Maya's default): quaternions sign-aligned to the heaviest one,
    weighted sum normalised (order independent; equal weights give the slerp
    midpoint). 'shortest': successive slerps, q <- slerp(q, q_i, w_i / Σ_{j<=i} w_j),
    which is the shortest-arc slerp for two targets (for more it depends on
    the target order). All weights zero -> identity (callers keep base values).
    """
    q = quat_from_matrix(rotations)
    w = np.asarray(weights, dtype=np.float64)
    if interp == "average":
        return quat_to_matrix(quat_weighted_average(q, w))
    if interp != "shortest":
        raise ValueError(f"unknown interpType {interp!r}; expected one of {INTERP_TYPES}")
    q, w = np.broadcast_arrays(q, w[..., None])
    acc = w[..., 0, 0]
    out = q[..., 0, :]
    for i in range(1, q.shape[-2]):  # over targets, not frames
        acc = acc + w[..., i, 0]
        t = np.divide(w[..., i, 0], acc, out=np.zeros_like(acc), where=acc > 0.0)
        out = quat_slerp(out, q[..., i, :], t)
    return quat_to_matrix(out)


def slerp_rotations(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Shortest-arc interpolation between rotation matrices a (t=0) and b (t=1), t (F,)."""
    return quat_to_matrix(quat_slerp(quat_from_matrix(a), quat_from_matrix(b), t))


def _perpendicular(v: Array, unit: Array) -> tuple[Array, Array]:
    """Unit part of v perpendicular to unit, and whether it is usable (not parallel)."""
    p = v - np.sum(v * unit, axis=-1, keepdims=True) * unit
    n = np.linalg.norm(p, axis=-1, keepdims=True)
    scale = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > _PARALLEL_EPS * np.maximum(scale, _TINY)
    return p / np.where(ok, n, 1.0), ok[..., 0]


def frame(primary: ArrayLike, secondary: ArrayLike) -> Array:
    """Columns (e1, e2, e1 x e2): e1 along primary, e2 the part of secondary perpendicular to it.

    Callers guarantee primary is non-zero and secondary not parallel to it.
    """
    primary = np.asarray(primary, dtype=np.float64)
    e1 = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    e2, _ = _perpendicular(np.asarray(secondary, dtype=np.float64), e1)
    return np.stack(np.broadcast_arrays(e1, e2, np.cross(e1, e2)), axis=-1)


def aim_rotation(direction: ArrayLike, world_up: ArrayLike, aim_vector: ArrayLike,
                 up_vector: ArrayLike, fallback_up: ArrayLike) -> tuple[Array, Array]:
    """World rotation (F,3,3) turning aim_vector onto `direction` with up_vector towards world_up.

    direction, world_up, fallback_up (F,3); aim_vector, up_vector (3,) in the
    node's frame (not parallel: checked at compile time). Returns (rotation,
    defined (F,) bool): where direction is (nearly) zero — the target sits on
    the node — the rotation is undefined (identity returned, callers keep the
    base orientation). Where world_up is parallel to the aim direction, up
    falls back to `fallback_up` (the node's own current up direction), and if
    that is parallel too, to the world axis least aligned with the aim; so the
    result is always a finite rotation.
    """
    d = np.asarray(direction, dtype=np.float64)
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    defined = length[..., 0] > _TINY
    d = np.where(defined[..., None], d / np.where(defined[..., None], length, 1.0), [1.0, 0.0, 0.0])
    up, ok = _perpendicular(np.asarray(world_up, dtype=np.float64), d)
    alt, alt_ok = _perpendicular(np.asarray(fallback_up, dtype=np.float64), d)
    axis = np.eye(3)[np.argmin(np.abs(d), axis=-1)]
    last, _ = _perpendicular(axis, d)
    up = np.where(ok[..., None], up, np.where(alt_ok[..., None], alt, last))
    world = np.stack(np.broadcast_arrays(d, up, np.cross(d, up)), axis=-1)
    local = frame(aim_vector, up_vector)
    rot = world @ np.swapaxes(local, -1, -2)
    return np.where(defined[..., None, None], rot, np.eye(3)), defined
