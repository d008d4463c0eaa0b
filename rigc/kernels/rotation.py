"""Rotation math shared by every kernel: Euler angles, quaternions, polar parts.

Conventions (see design.md): column vectors, angles in radians, quaternions
(x, y, z, w), `order="xyz"` means X is applied first, so R = Rz @ Ry @ Rx
(Maya's rotateOrder). Euler angle arrays are always laid out by channel,
(rx, ry, rz), whatever the order. Every function broadcasts over leading
axes and never returns NaN for finite input; degenerate cases are stated in
each docstring.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

ROTATE_ORDERS = ("xyz", "yzx", "zxy", "xzy", "yxz", "zyx")

_TWO_PI = 2.0 * np.pi
# |cos(middle angle)| below this is treated as gimbal lock by matrix_to_euler.
_LOCK_EPS = 1e-10
# Quaternion / vector norms below this are treated as zero.
_TINY = 1e-12
ORTHOGONAL_TOLERANCE = 1e-12  # |QᵀQ - I| below which normalised columns are the polar factor
# Quaternion pairs closer than this (4D angle, radians) are nlerped, not slerped.
_SLERP_EPS = 1e-9


def _f64(x: ArrayLike) -> Array:
    return np.asarray(x, dtype=np.float64)


def _axes(order: str) -> tuple[int, int, int]:
    """Axis indices (first, middle, last applied) of a rotate order."""
    if order not in ROTATE_ORDERS:
        raise ValueError(f"unknown rotate order {order!r}; expected one of {ROTATE_ORDERS}")
    i, j, k = ("xyz".index(c) for c in order)
    return i, j, k


def _axis_matrix(axis: int, angle: Array) -> Array:
    """Right-handed rotation by `angle` (...) about coordinate axis 0, 1 or 2."""
    c, s = np.cos(angle), np.sin(angle)
    j, k = (axis + 1) % 3, (axis + 2) % 3
    m = np.zeros(np.shape(angle) + (3, 3))
    m[..., axis, axis] = 1.0
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


def unwrap_near(angle: ArrayLike, reference: ArrayLike) -> Array:
    """angle + 2πk with k chosen so the result is nearest `reference` (elementwise).

    Exact ties (difference an odd multiple of π) round half to even.
    """
    angle, reference = _f64(angle), _f64(reference)
    return angle + _TWO_PI * np.round((reference - angle) / _TWO_PI)


def euler_to_matrix(angles: ArrayLike, order: str = "xyz") -> Array:
    """(..., 3) channel angles (rx, ry, rz) -> (..., 3, 3) rotation, first order axis applied first."""
    angles = _f64(angles)
    i, j, k = _axes(order)
    return (
        _axis_matrix(k, angles[..., k])
        @ _axis_matrix(j, angles[..., j])
        @ _axis_matrix(i, angles[..., i])
    )


def matrix_to_euler(m: ArrayLike, order: str = "xyz", hint: ArrayLike | None = None) -> Array:
    """(..., 3, 3) rotation -> (..., 3) channel angles (rx, ry, rz) with euler_to_matrix(result) == m.

    Write the order as (a, b, c) = (first, middle, last applied axis). The last
    angle is read off first and the first angle is then solved from the
    remaining matrix R_c(-c) @ m, so the rebuild is accurate even close to
    gimbal lock. The middle angle comes from atan2 (never arcsin of an
    out-of-range value), so no NaN.

    Without `hint`: middle angle in [-π/2, π/2], the other two in [-π, π].
    Gimbal lock (|cos b| < 1e-10): the last-applied angle is set to 0 and all
    the free rotation goes to the first-applied axis.

    With `hint` (..., 3), e.g. the channel's current value or the previous
    pose: returns, among the two equivalent solutions (a, b, c) and
    (a + π, π - b, c + π) and all their 2π multiples, the one nearest the hint
    (sum of squared differences). At gimbal lock, where a one-parameter family
    of solutions rebuilds m, the split between the first and last angle
    nearest the hint is returned.
    """
    m = _f64(m)
    i, j, k = _axes(order)
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders (xyz, yzx, zxy)
    cos_b = np.hypot(m[..., i, i], m[..., j, i])
    locked = cos_b < _LOCK_EPS
    c = np.where(locked, 0.0, np.arctan2(s * m[..., j, i], m[..., i, i]))
    rest = _axis_matrix(k, -c) @ m  # = R_b(b) @ R_a(a)
    b = np.arctan2(-s * rest[..., k, i], rest[..., i, i])
    a = np.arctan2(-s * rest[..., j, k], rest[..., j, j])
    if hint is not None:
        a, b, c = _nearest_to_hint(a, b, c, locked, s, _f64(hint), (i, j, k))
    out = np.empty(np.broadcast_shapes(a.shape, b.shape, c.shape) + (3,))
    out[..., i], out[..., j], out[..., k] = a, b, c
    return out


def _nearest_to_hint(
    a: Array, b: Array, c: Array, locked: Array, s: float, hint: Array, axes: tuple[int, int, int]
) -> tuple[Array, Array, Array]:
    """The Euler solution equivalent to (a, b, c) nearest the hint; see matrix_to_euler."""
    i, j, k = axes
    ha, hb, hc = hint[..., i], hint[..., j], hint[..., k]

    def near(x: Array, y: Array, z: Array) -> tuple[Array, Array, Array, Array]:
        x, y, z = unwrap_near(x, ha), unwrap_near(y, hb), unwrap_near(z, hc)
        return x, y, z, (x - ha) ** 2 + (y - hb) ** 2 + (z - hc) ** 2

    a1, b1, c1, d1 = near(a, b, c)
    a2, b2, c2, d2 = near(a + np.pi, np.pi - b, c + np.pi)
    second = d2 < d1
    a_n, b_n, c_n = np.where(second, a2, a1), np.where(second, b2, b1), np.where(second, c2, c1)

    # Gimbal lock: m = R_c(c + tau * a) R_b(b), so only phi = c + tau * a is
    # fixed; move (a, c) from the hint along that constraint by the least amount.
    tau = -s * np.sign(np.sin(b))
    gap = unwrap_near(c + tau * a - (hc + tau * ha), 0.0)
    a_l, b_l, c_l = ha + tau * gap / 2, unwrap_near(b, hb), hc + gap / 2
    return np.where(locked, a_l, a_n), np.where(locked, b_l, b_n), np.where(locked, c_l, c_n)


def quat_normalize(q: ArrayLike) -> Array:
    """Unit quaternion along q; a (near-)zero quaternion (norm < 1e-12) becomes identity."""
    q = _f64(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    ok = n >= _TINY
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    return np.where(ok, q / np.where(ok, n, 1.0), identity)


def quat_conjugate(q: ArrayLike) -> Array:
    """(-x, -y, -z, w): the inverse of a unit quaternion."""
    q = _f64(q)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product a * b: the rotation b followed by a (R(a*b) = R(a) @ R(b))."""
    a, b = _f64(a), _f64(b)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vec = aw * bv + bw * av + np.cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([vec, w], axis=-1)


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vectors v (..., 3) by quaternions q (..., 4) (normalised first)."""
    q, v = quat_normalize(q), _f64(v)
    u, w = q[..., :3], q[..., 3:]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Rotation by `angle` (...) about `axis` (..., 3), normalised; a zero axis gives identity."""
    axis, angle = _f64(axis), _f64(angle)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = np.where(n >= _TINY, axis / np.where(n >= _TINY, n, 1.0), 0.0)
    half = angle[..., None] / 2.0
    vec = unit * np.sin(half)
    w = np.broadcast_to(np.cos(half), vec.shape[:-1] + (1,))
    return quat_normalize(np.concatenate([vec, w], -1))


def quat_from_matrix(m: ArrayLike) -> Array:
    """(..., 3, 3) rotation -> unit quaternion (..., 4) with w >= 0 (Shepperd's method).

    Of the four standard formulas the one with the largest pivot (trace or a
    diagonal entry) is used, so no small-number division; the result is
    normalised, so slightly non-orthonormal input is tolerated (orthonormalize
    scaled matrices first). The sign is fixed to w >= 0 (w == 0 keeps the
    pivot branch's sign).
    """
    m = _f64(m)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # Each candidate is 4 * (its pivot component) * q: no divisions needed.
    sx, sy, sz = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    pxy, pxz, pyz = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    candidates = np.stack(
        [
            np.stack([sx, sy, sz, 1.0 + trace], -1),
            np.stack([1.0 + m00 - m11 - m22, pxy, pxz, sx], -1),
            np.stack([pxy, 1.0 - m00 + m11 - m22, pyz, sy], -1),
            np.stack([pxz, pyz, 1.0 - m00 - m11 + m22, sz], -1),
        ],
        axis=-2,
    )
    pick = np.argmax(np.stack([trace, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(candidates, pick[..., None, None], axis=-2)[..., 0, :]
    q = quat_normalize(q)
    return np.where(q[..., 3:] < 0.0, -q, q)


def quat_to_matrix(q: ArrayLike) -> Array:
    """(..., 4) quaternion (normalised first; zero -> identity) -> (..., 3, 3) rotation."""
    x, y, z, w = np.moveaxis(quat_normalize(q), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Shortest-path spherical interpolation from a (t=0) to b (t=1); t broadcasts over leading axes.

    b is sign-aligned to a first. The 4D angle uses 2*atan2(|a-b|, |a+b|),
    accurate at any separation; pairs closer than 1e-9 rad are nlerped.
    """
    a, b, t = quat_normalize(a), quat_normalize(b), _f64(t)[..., None]
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0.0, -b, b)
    theta = 2.0 * np.arctan2(
        np.linalg.norm(a - b, axis=-1, keepdims=True), np.linalg.norm(a + b, axis=-1, keepdims=True)
    )
    close = theta < _SLERP_EPS
    sin_theta = np.where(close, 1.0, np.sin(theta))
    wa = np.where(close, 1.0 - t, np.sin((1.0 - t) * theta) / sin_theta)
    wb = np.where(close, t, np.sin(t * theta) / sin_theta)
    return quat_normalize(wa * a + wb * b)


def _reference(qs: Array, weights: Array) -> Array:
    """The highest-weight quaternion of each set (first one on ties), shape (..., 4)."""
    pick = np.argmax(weights, axis=-1)
    return np.take_along_axis(qs, pick[..., None, None], axis=-2)[..., 0, :]


def _broadcast_sets(qs: ArrayLike, weights: ArrayLike) -> tuple[Array, Array]:
    qs, weights = _f64(qs), _f64(weights)
    lead = np.broadcast_shapes(qs.shape[:-1], weights.shape)
    return np.broadcast_to(qs, lead + (4,)), np.broadcast_to(weights, lead)


def quat_weighted_average(qs: ArrayLike, weights: ArrayLike) -> Array:
    """Maya-style 'average' orient blend of qs (..., N, 4) with weights (..., N) -> (..., 4).

    Every quaternion is sign-aligned to the highest-weight one (so the result
    does not depend on target order and lies in its hemisphere), then the
    weighted sum is normalised. Weights are expected >= 0. All weights zero ->
    identity; the caller decides whether that means 'keep own value'.
    """
    qs, weights = _broadcast_sets(qs, weights)
    ref = _reference(qs, weights)
    sign = np.where(np.sum(qs * ref[..., None, :], axis=-1) < 0.0, -1.0, 1.0)
    total = np.sum(np.abs(weights), axis=-1, keepdims=True)
    w = weights / np.where(total > 0.0, total, 1.0)
    return quat_normalize(np.sum((w * sign)[..., None] * qs, axis=-2))


def quat_average_markley(qs: ArrayLike, weights: ArrayLike) -> Array:
    """Exact weighted quaternion mean (Markley et al. 2007): top eigenvector of sum w q q^T.

    Sign-invariant in every input; the result is sign-aligned to the
    highest-weight input. Weights are expected >= 0; all zero -> identity.
    """
    qs, weights = _broadcast_sets(qs, weights)
    scatter = np.einsum("...n,...ni,...nj->...ij", weights, qs, qs)
    mean = np.linalg.eigh(scatter)[1][..., :, -1]
    mean = np.where(np.sum(mean * _reference(qs, weights), -1, keepdims=True) < 0.0, -mean, mean)
    empty = np.sum(np.abs(weights), axis=-1, keepdims=True) == 0.0
    return np.where(empty, np.array([0.0, 0.0, 0.0, 1.0]), quat_normalize(mean))


def swing_twist(q: ArrayLike, axis: ArrayLike) -> tuple[Array, Array]:
    """Split q = swing * twist, twist about `axis` (applied first), swing ⊥ axis.

    axis is (3,) or (..., 3) and is normalised. Returns (swing (..., 4),
    twist_angle (...)) with the angle in (-π, π]. Degenerate case: when the
    projection of q on the twist axis vanishes (swing of 180°, or a zero
    axis), the twist is undefined; it is reported as 0 and swing = q.
    """
    q, axis = quat_normalize(q), _f64(axis)
    n_axis = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = np.where(n_axis >= _TINY, axis / np.where(n_axis >= _TINY, n_axis, 1.0), 0.0)
    d, w = np.sum(q[..., :3] * axis, axis=-1), q[..., 3]
    flip = w < 0.0  # w >= 0 keeps 2*atan2 in [-π, π]; -π is then mapped to π
    d, w = np.where(flip, -d, d), np.where(flip, -w, w)
    angle = 2.0 * np.arctan2(d, w)
    angle = np.where(np.hypot(d, w) < _TINY, 0.0, np.where(angle <= -np.pi, np.pi, angle))
    twist = quat_from_axis_angle(np.broadcast_to(axis, angle.shape + (3,)), angle)
    return quat_multiply(q, quat_conjugate(twist)), angle


def orthonormalize(m: ArrayLike) -> Array:
    """Nearest rotation (det +1) to m (..., 3, 3): the polar factor.

    For m = R @ S with S symmetric positive definite this is exactly R.
    Reflections (det < 0) flip the singular vector of the smallest singular
    value; rank-deficient input still yields a (non-unique) rotation.

    How: a rig's matrices are almost always a rotation times a positive axis scale
    (S diagonal), whose polar factor is m with its columns normalised; matrices where that
    gives a rotation (columns orthogonal to ORTHOGONAL_TOLERANCE, det > 0) take it, per
    matrix, and only the rest (shear, mirrors, degenerate) the SVD, which costs ~20x more on
    a batch. Either way a matrix's result does not depend on the batch it came in."""
    m = _f64(m)
    norm = np.sqrt(np.einsum("...ij,...ij->...j", m, m))  # column lengths (..., 3)
    q = m / np.where(norm > _TINY, norm, 1.0)[..., None, :]
    gram = np.einsum("...ki,...kj->...ij", q, q)
    off = np.abs(gram - np.eye(3)).max(axis=(-2, -1))
    plain = (off <= ORTHOGONAL_TOLERANCE) & (norm.min(axis=-1) > _TINY) \
        & (np.einsum("...i,...i->...", q[..., 0], np.cross(q[..., 1], q[..., 2])) > 0.0)
    if plain.all():
        return q
    out = q.copy()
    out[~plain] = _svd_polar(m[~plain])
    return out


def _svd_polar(m: Array) -> Array:
    """The polar rotation of (K, 3, 3) matrices by SVD (orthonormalize's general case)."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0.0, 1.0, d)
    u = u * np.stack([np.ones_like(d), np.ones_like(d), d], -1)[..., None, :]
    return u @ vt


def decompose_matrix(m: ArrayLike) -> tuple[Array, Array, Array]:
    """(..., 4, 4) matrix M = T @ R @ S -> (translate (..., 3), rotation (..., 3, 3), scale (..., 3)).

    scale is the column norms of the 3x3 part; a negative determinant (a
    mirror) is expressed by negating scale x. rotation is the polar rotation of
    the 3x3 part with that sign removed, so for shear-free input
    T @ R @ diag(scale) rebuilds M exactly; with shear, rotation is the nearest
    rotation and the shear is dropped.
    """
    m = _f64(m)
    linear = m[..., :3, :3]
    scale = np.linalg.norm(linear, axis=-2)
    mirror = np.linalg.det(linear) < 0.0
    sign_x = np.where(mirror, -1.0, 1.0)
    scale = scale * np.stack([sign_x, np.ones_like(sign_x), np.ones_like(sign_x)], -1)
    unmirrored = linear * np.stack([sign_x, np.ones_like(sign_x), np.ones_like(sign_x)], -1)[..., None, :]
    return m[..., :3, 3].copy(), orthonormalize(unmirrored), scale
