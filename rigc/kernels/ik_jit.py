"""Compiled two-bone rotate-plane IK: the solve and the rotate channels it writes.

The references are rigc.kernels.ik.solve_rotate_plane (N == 3, the analytic law-of-
cosines solve, with or without a pole, twist, soft IK, stretch) and, for the channels,
rigc.kernels.channels.world_rotation_to_rotate_matrix followed by
rigc.kernels.rotation.matrix_to_euler with a hint (what rigc.ops.ik_chain.ChainOp.write
does per joint). numpy runs each of those as a few dozen array operations over frames
with (3, F) temporaries; 100 legs over 10,000 frames spend about 1.5 s there. Here each
frame is one pass in registers (3-vectors are tuples), the same formulas in the same
order, so the results agree with the reference to a few float64 roundings
(tests/test_ik_jit.py: ≤ 1e-9 × size on random chains, every rotate order).

Layouts are the public ones (frames first); every input may have 1 frame instead of F
(a constant, read at index 0), outputs have F. Angles: radians for twist, degrees for
channels (spec units). A zero-length bone is checked by the caller
(rigc.kernels.ik.check_bone_lengths) before the solve, as the reference does.
Every frame is computed by the same instructions whatever the batch, so a chunk's length
never shows in the bits.
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.numba_start import njit  # cached kernels load without numba's registries
from rigc.kernels.skin_threads import in_frame_ranges


_TINY = 1e-12  # rigc.kernels.ik._TINY
_COLLINEAR = 1e-10  # rigc.kernels.ik._COLLINEAR
_LOCK_EPS = 1e-10  # rigc.kernels.rotation._LOCK_EPS
_TWO_PI = 2.0 * np.pi
_RAD = np.pi / 180.0
_DEG = 180.0 / np.pi


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _at(n, f):
    """Row f of an input with n rows (1: a constant)."""
    return f if n > 1 else 0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _vec(a, f):
    r = _at(a.shape[0], f)
    return (a[r, 0], a[r, 1], a[r, 2])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _mul(a, k):
    return (a[0] * k, a[1] * k, a[2] * k)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _div(a, k):
    return (a[0] / k, a[1] / k, a[2] / k)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _norm(a):
    return np.sqrt(_dot(a, a))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _perp(v, a):
    """Component of v perpendicular to the unit vector a."""
    d = _dot(v, a)
    return (v[0] - d * a[0], v[1] - d * a[1], v[2] - d * a[2])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _unit(v, fallback, tol):
    n = _norm(v)
    return _div(v, n) if n > tol else fallback


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _column(rw, r, joint, col):
    """Column `col` of joint's world rotation: rw (F?, N, 3, 3) at row r."""
    return (rw[r, joint, 0, col], rw[r, joint, 1, col], rw[r, joint, 2, col])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _perp_axis(first, second, a):
    p1 = _perp(first, a)
    p = p1 if _norm(p1) >= 0.5 else _perp(second, a)
    return _div(p, _norm(p))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _swing(a, b, v, axis180):
    """rigc.kernels.ik._swing_vec: v turned by the smallest rotation taking a to b."""
    c = _dot(a, b)
    if c < -1.0 + 1e-12:
        d = 2.0 * _dot(axis180, v)
        return (axis180[0] * d - v[0], axis180[1] * d - v[1], axis180[2] * d - v[2])
    k = _cross(a, b)
    kv = _cross(k, v)
    t = _dot(k, v) / (1.0 + c)
    return (v[0] * c + kv[0] + k[0] * t, v[1] * c + kv[1] + k[1] * t,
            v[2] * c + kv[2] + k[2] * t)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _rotate(v, axis, angle):
    """Rodrigues: v about the unit axis by angle."""
    c, s = np.cos(angle), np.sin(angle)
    av = _cross(axis, v)
    t = _dot(axis, v) * (1.0 - c)
    return (v[0] * c + av[0] * s + axis[0] * t, v[1] * c + av[1] * s + axis[1] * t,
            v[2] * c + av[2] * s + axis[2] * t)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _reach(D, Lsum, soft, stretch):
    """rigc.kernels.ik._reach for one frame: (effective distance, bone scale)."""
    Dr = min(D, Lsum)
    ds = min(soft, Lsum)
    if ds > 0.0:
        da = Lsum - ds
        if D > da:
            Dr = da - ds * np.expm1(min(-(D - da) / ds, 0.0))
    if not stretch:
        return Dr, 1.0
    if D > Dr:
        return D, D / max(Dr, _TINY * Lsum)
    return Dr, 1.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _bone_rotation(out, g_a, g_n, rw, r, joint, a_new, n_new):
    """out (3, 3) = [a_new n_new a_new×n_new] · [g_a; g_n; g_a×g_n] · Rw_joint."""
    g_c = _cross(g_a, g_n)
    c_new = _cross(a_new, n_new)
    for col in range(3):
        rc = (rw[r, joint, 0, col], rw[r, joint, 1, col], rw[r, joint, 2, col])
        g0, g1, g2 = _dot(g_a, rc), _dot(g_n, rc), _dot(g_c, rc)
        for row in range(3):
            out[row, col] = a_new[row] * g0 + n_new[row] * g1 + c_new[row] * g2


@njit(cache=True, nogil=True, error_model="numpy")
def solve_two_bone(P, Rw, target, pole, has_pole, twist, soft, stretch, Rw_out, P_out):
    """Rotate-plane IK of a three-joint chain, every frame f < len(Rw_out):
    P (F?, 3, 3) FK joint world positions, Rw (F?, 3, 3, 3) world rotations, target
    (F?, 3), pole (F?, 3) (ignored unless has_pole), twist (F?,) radians, soft (F?,) ≥ 0,
    stretch (F?,) bool -> Rw_out (F, 3, 3, 3), P_out (F, 3, 3)."""
    for f in range(Rw_out.shape[0]):
        rp, rr = _at(P.shape[0], f), _at(Rw.shape[0], f)
        s = (P[rp, 0, 0], P[rp, 0, 1], P[rp, 0, 2])
        p1 = (P[rp, 1, 0], P[rp, 1, 1], P[rp, 1, 2])
        p2 = (P[rp, 2, 0], P[rp, 2, 1], P[rp, 2, 2])
        b0, b1 = _sub(p1, s), _sub(p2, p1)
        L0, L1 = _norm(b0), _norm(b1)
        a0, a1 = _div(b0, L0), _div(b1, L1)
        Lsum = L0 + L1
        e_hat = _unit(_sub(p2, s), a0, _TINY * Lsum)
        d = _sub(_vec(target, f), s)
        dhat = _unit(d, e_hat, _TINY * Lsum)
        Dr, scale = _reach(_norm(d), Lsum, soft[_at(soft.shape[0], f)],
                           stretch[_at(stretch.shape[0], f)])
        # FK plane: normal n_fk (bend side w of the middle joint)
        w = _perp(b0, e_hat)
        n_fk = _cross(w, e_hat)
        nn = _norm(n_fk)
        if nn > _COLLINEAR * Lsum:
            n_fk = _div(n_fk, nn)
        else:
            n_fk = _perp_axis(_column(Rw, rr, 0, 2), _column(Rw, rr, 0, 1), e_hat)
        # solved plane: bend side u, normal n
        n_sw = _perp(_swing(e_hat, dhat, n_fk, n_fk), dhat)
        u = _cross(dhat, _div(n_sw, _norm(n_sw)))
        if has_pole:
            p = _sub(_vec(pole, f), s)
            u = _unit(_perp(p, dhat), u, _COLLINEAR * (_norm(p) + Lsum))
        angle = twist[_at(twist.shape[0], f)]
        if angle != 0.0:  # (a zero twist would change no bit)
            u = _rotate(u, dhat, angle)
        n = _cross(u, dhat)
        # the planar two-bone pose (rigc.kernels.ik._two_bone_2d)
        l0, l1 = L0 * scale, L1 * scale
        total, diff = l0 + l1, abs(l0 - l1)
        dist = max(min(max(Dr, diff), total), _TINY * total)
        x = ((l0 - l1) * total + dist * dist) / (2.0 * dist)
        prod = (total + dist) * (total - dist) * (dist - diff) * (dist + diff)
        y = np.sqrt(max(prod, 0.0)) / (2.0 * dist)
        fix = l0 / np.hypot(x, y)
        qx, qy = x * fix, y * fix
        for c in range(3):
            P_out[f, 0, c] = s[c] + 0.0 * dhat[c] + 0.0 * u[c]
            P_out[f, 1, c] = s[c] + qx * dhat[c] + qy * u[c]
            P_out[f, 2, c] = s[c] + dist * dhat[c] + 0.0 * u[c]
        dx0, dy0 = qx, qy
        dx1, dy1 = dist - qx, 0.0 - qy
        h0, h1 = np.hypot(dx0, dy0), np.hypot(dx1, dy1)
        a_new0 = (dx0 / h0 * dhat[0] + dy0 / h0 * u[0], dx0 / h0 * dhat[1] + dy0 / h0 * u[1],
                  dx0 / h0 * dhat[2] + dy0 / h0 * u[2])
        a_new1 = (dx1 / h1 * dhat[0] + dy1 / h1 * u[0], dx1 / h1 * dhat[1] + dy1 / h1 * u[1],
                  dx1 / h1 * dhat[2] + dy1 / h1 * u[2])
        _bone_rotation(Rw_out[f, 0], a0, n_fk, Rw, rr, 0, a_new0, n)
        _bone_rotation(Rw_out[f, 1], a1, n_fk, Rw, rr, 1, a_new1, n)
        _bone_rotation(Rw_out[f, 2], a1, n_fk, Rw, rr, 2, a_new1, n)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _wrap(angle, reference):
    """rigc.kernels.rotation.unwrap_near (rint: ties to even, as np.round)."""
    return angle + _TWO_PI * np.rint((reference - angle) / _TWO_PI)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _turn_rows(m, axis, c, s):
    """m = R_axis(angle) · m in place, c = cos(angle), s = sin(angle)."""
    p, q = (axis + 1) % 3, (axis + 2) % 3
    for col in range(3):
        mp, mq = m[p, col], m[q, col]
        m[p, col] = c * mp - s * mq
        m[q, col] = s * mp + c * mq


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _xyz_into(m, rx, ry, rz):
    """m = Rz · Ry · Rx (radians)."""
    for r in range(3):
        for c in range(3):
            m[r, c] = 1.0 if r == c else 0.0
    _turn_rows(m, 0, np.cos(rx), np.sin(rx))
    _turn_rows(m, 1, np.cos(ry), np.sin(ry))
    _turn_rows(m, 2, np.cos(rz), np.sin(rz))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _xyz_at(m, angles_deg, f):
    """m = the xyz rotation of angles_deg (F?, 3) at frame f, built at frame 0 only when
    constant; whether it is not the identity (all angles zero: skipped)."""
    o = _at(angles_deg.shape[0], f)
    x, y, z = angles_deg[o, 0], angles_deg[o, 1], angles_deg[o, 2]
    if x == 0.0 and y == 0.0 and z == 0.0:
        return False
    if f == 0 or angles_deg.shape[0] > 1:
        _xyz_into(m, x * _RAD, y * _RAD, z * _RAD)
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def rotate_channels(chain, joint, parent, has_parent, jo, ra, base, axes, R_out, deg_out):
    """Per frame f < len(R_out): R = JO^T · parent^T · W · RA^T (the rotate matrix of a
    joint whose world rotation is W = chain[:, joint]) into R_out (F, 3, 3), and its Euler
    channels in degrees on the branch nearest `base` (the FK channels, degrees) into
    deg_out (F, 3). chain (F?, N, 3, 3) world rotations; the parent rotation is
    chain[:, joint - 1] for joint > 0, else parent (F?, 3, 3) (none unless has_parent);
    jo, ra, base (F?, 3) degrees; axes (3,) the rotate order's (first, middle, last)."""
    rw = chain[:, joint]
    if joint > 0:
        parent, has_parent = chain[:, joint - 1], True
    i, j, k = axes[0], axes[1], axes[2]
    sgn = 1.0 if (j - i) % 3 == 1 else -1.0
    loc = np.empty((3, 3))
    tmp = np.empty((3, 3))
    m_jo = np.empty((3, 3))
    m_ra = np.empty((3, 3))
    for f in range(R_out.shape[0]):
        r = _at(rw.shape[0], f)
        if has_parent:
            q = _at(parent.shape[0], f)
            for a in range(3):
                for b in range(3):
                    loc[a, b] = (parent[q, 0, a] * rw[r, 0, b] + parent[q, 1, a] * rw[r, 1, b]
                                 + parent[q, 2, a] * rw[r, 2, b])
        else:
            loc[:, :] = rw[r]
        if _xyz_at(m_jo, jo, f):
            for a in range(3):
                for b in range(3):
                    tmp[a, b] = m_jo[0, a] * loc[0, b] + m_jo[1, a] * loc[1, b] \
                        + m_jo[2, a] * loc[2, b]
            loc[:, :] = tmp
        if _xyz_at(m_ra, ra, f):
            for a in range(3):
                for b in range(3):
                    tmp[a, b] = loc[a, 0] * m_ra[b, 0] + loc[a, 1] * m_ra[b, 1] \
                        + loc[a, 2] * m_ra[b, 2]
            loc[:, :] = tmp
        R_out[f] = loc
        # rigc.kernels.rotation.matrix_to_euler with a hint
        cos_b = np.hypot(loc[i, i], loc[j, i])
        locked = cos_b < _LOCK_EPS
        c, cos_c, sin_c = 0.0, 1.0, 0.0
        if not locked:  # cos and sin of c from the atan2 arguments (no trigonometry)
            c = np.arctan2(sgn * loc[j, i], loc[i, i])
            cos_c, sin_c = loc[i, i] / cos_b, sgn * loc[j, i] / cos_b
        _turn_rows(loc, k, cos_c, -sin_c)
        b = np.arctan2(-sgn * loc[k, i], loc[i, i])
        a = np.arctan2(-sgn * loc[j, k], loc[j, j])
        h = _at(base.shape[0], f)
        ha, hb, hc = base[h, i] * _RAD, base[h, j] * _RAD, base[h, k] * _RAD
        if locked:
            tau = -sgn * np.sign(np.sin(b))
            gap = _wrap(c + tau * a - (hc + tau * ha), 0.0)
            a, b, c = ha + tau * gap / 2, _wrap(b, hb), hc + gap / 2
        else:
            a1, b1, c1 = _wrap(a, ha), _wrap(b, hb), _wrap(c, hc)
            a2, b2, c2 = _wrap(a + np.pi, ha), _wrap(np.pi - b, hb), _wrap(c + np.pi, hc)
            d1 = (a1 - ha) ** 2 + (b1 - hb) ** 2 + (c1 - hc) ** 2
            d2 = (a2 - ha) ** 2 + (b2 - hb) ** 2 + (c2 - hc) ** 2
            a, b, c = (a2, b2, c2) if d2 < d1 else (a1, b1, c1)
        deg_out[f, i], deg_out[f, j], deg_out[f, k] = a * _DEG, b * _DEG, c * _DEG


def _rows(x: np.ndarray, a: int, b: int) -> np.ndarray:
    """Frames [a, b) of an input with a leading frame axis; a constant (1 frame) whole."""
    return x if x.shape[0] == 1 else x[a:b]


def _f64(x, ndim: int) -> np.ndarray:
    """x as a C-contiguous float64 array with a leading frame axis (ndim dimensions)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    return x.reshape((1,) * (ndim - x.ndim) + x.shape)


def rotate_plane(P, Rw, target, pole, twist, stretch, soft) -> tuple[np.ndarray, np.ndarray]:
    """solve_two_bone with the reference's arguments (rigc.kernels.ik.solve_rotate_plane
    for N == 3; the bone lengths already checked): P (F?,3,3), Rw (F?,3,3,3), target
    (F?,3), pole (F?,3) or None, twist (F?,) radians, stretch (F?,) bool, soft (F?,) ≥ 0
    -> (Rw_new (F,3,3,3), P_new (F,3,3))."""
    P, Rw, target = _f64(P, 3), _f64(Rw, 4), _f64(target, 2)
    has_pole = pole is not None
    pole = _f64(pole if has_pole else np.zeros(3), 2)
    twist, soft = _f64(twist, 1), _f64(soft, 1)
    stretch = np.ascontiguousarray(np.atleast_1d(stretch), dtype=np.bool_)
    frames = max(len(P), len(Rw), len(target), len(pole) if has_pole else 1, len(twist),
                 len(soft), len(stretch))
    Rw_new, P_new = np.empty((frames, 3, 3, 3)), np.empty((frames, 3, 3))

    def part(a: int, b: int) -> None:
        solve_two_bone(*(_rows(x, a, b) for x in (P, Rw, target, pole)), has_pole,
                       *(_rows(x, a, b) for x in (twist, soft, stretch)), Rw_new[a:b],
                       P_new[a:b])

    in_frame_ranges(part, frames)
    return Rw_new, P_new


def joint_rotation(chain_rot, joint: int, parent_rot, joint_orient, rotate_axis, base_deg,
                   axes: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """rotate_channels with the reference's arguments: chain_rot (F?,N,3,3) world
    rotations (the joint's parent is joint - 1 if joint > 0, else parent_rot (F?,3,3) or
    None), joint_orient, rotate_axis, base_deg (F?,3) degrees -> (R (F,3,3), channels
    (F,3) degrees on the branch nearest base_deg)."""
    chain = _f64(chain_rot, 4)
    has_parent = parent_rot is not None
    parent = _f64(parent_rot if has_parent else np.eye(3), 3)
    jo, ra, base = _f64(joint_orient, 2), _f64(rotate_axis, 2), _f64(base_deg, 2)
    frames = max(len(chain), len(parent), len(jo), len(ra), len(base))
    R, channels = np.empty((frames, 3, 3)), np.empty((frames, 3))
    order = np.array(axes, dtype=np.int64)

    def part(a: int, b: int) -> None:
        rotate_channels(_rows(chain, a, b), joint, _rows(parent, a, b), has_parent,
                        *(_rows(x, a, b) for x in (jo, ra, base)), order, R[a:b],
                        channels[a:b])

    in_frame_ranges(part, frames)
    return R, channels
