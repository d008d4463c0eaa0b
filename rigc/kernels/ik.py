"""IK solvers in world space, vectorised over a leading frame axis F.

An IK solve re-aims an FK chain. Inputs are the FK chain's world joint
positions `P` (F, N, 3) (joint 0 = chain start, joint N-1 = end effector) and
world rotations `Rw` (F, N, 3, 3). Every solver returns `(Rw_new, P_new)` with
`Rw_new[:, i] = D_i @ Rw[:, i]`, where the delta `D_i` maps joint i's FK bone
direction (P[i+1] - P[i]) onto the solved one; the end joint is carried by its
parent's delta (`D_{N-2}`). So each child's offset, seen in its parent's local
frame, is unchanged: `P_new[i+1] - P_new[i] = s * Rw_new[i] @ Rw[i].T @ (P[i+1] - P[i])`
with `s` the stretch factor (1 unless stretching). Joint 0 never moves.

Any input may have leading axis 1 instead of F (numpy broadcasting); outputs
have F frames. Bone lengths are the FK distances; a zero-length bone raises
ValueError("zero-length bone i ...") (`check_bone_lengths` at build time).
Results are finite for every finite input; degenerate cases are documented on
each solver.

Internally the frame axis is last and components first: vectors (3, [N,] F),
matrices (3, 3, [N,] F) (row, column first), scalars ([N,] F). Every
arithmetic op then runs over long contiguous frame arrays instead of length-3
inner loops, several times faster in numpy.
"""

from __future__ import annotations

import numpy as np

# Distances below _TINY * (chain length) count as zero.
_TINY = 1e-12
# A pole (or FK bend) whose offset from the start->target line is below
# _COLLINEAR * (its distance + chain length) counts as collinear.
_COLLINEAR = 1e-10


# --------------------------------------------------------------------------- layout


def _order(nd: int, ndim: int) -> tuple[int, ...]:
    return tuple(range(nd - ndim, nd)) + tuple(range(nd - ndim - 1, -1, -1))


def _cm(x: np.ndarray, ndim: int = 1) -> np.ndarray:
    """Public (F, [N,] 3) -> internal (3, [N,] F); ndim=2: (F, N, 3, 3) -> (3, 3, N, F)."""
    return np.ascontiguousarray(np.transpose(x, _order(x.ndim, ndim)))


def _api(x: np.ndarray, ndim: int, F: int) -> np.ndarray:
    """Internal -> public layout, broadcast to F frames."""
    x = np.transpose(x, np.argsort(_order(x.ndim, ndim)))
    if x.shape[0] != F:
        x = np.broadcast_to(x, (F,) + x.shape[1:])
    return np.ascontiguousarray(x)


# --------------------------------------------------------------------------- vectors (3, ...)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def _unit(v: np.ndarray, fallback, tol) -> np.ndarray:
    """v / |v|, or `fallback` (already unit) where |v| <= tol. A callable
    fallback is only evaluated when some |v| is that small (rare)."""
    n = _norm(v)
    ok = n > tol
    if ok.all():
        return v / n
    if callable(fallback):
        fallback = fallback()
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def _perp(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Component of v perpendicular to the unit vector a."""
    return v - _dot(v, a) * a


def _perp_axis(first: np.ndarray, second: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Unit part of `first` perpendicular to unit a; `second`'s if `first` is
    within 30 degrees of a. For orthonormal first/second one of them always
    keeps |perp| >= 1/sqrt(2), so the result is well defined."""
    p1 = _perp(first, a)
    p2 = _perp(second, a)
    p = np.where(_norm(p1) >= 0.5, p1, p2)
    return p / _norm(p)


def _rotate_vec(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate v about the unit axis by angle (right hand), Rodrigues."""
    c = np.cos(angle)
    return v * c + _cross(axis, v) * np.sin(angle) + axis * (_dot(axis, v) * (1.0 - c))


def _swing_vec(a: np.ndarray, b: np.ndarray, v: np.ndarray, axis180: np.ndarray) -> np.ndarray:
    """Apply to v the smallest rotation taking unit a to unit b,
    v c + k x v + k (k.v) / (1 + c) with k = a x b, c = a.b. When b is
    (nearly) -a it is half a turn about `axis180` (unit, perpendicular to a),
    so the result is stateless and never NaN."""
    c = _dot(a, b)
    k = _cross(a, b)
    anti = c < -1.0 + 1e-12
    general = v * c + _cross(k, v) + k * (_dot(k, v) / np.where(anti, 1.0, 1.0 + c))
    return np.where(anti, 2.0 * axis180 * _dot(axis180, v) - v, general)


def _matmul(A, B) -> np.ndarray:
    """3x3 product out[i, k] = sum_j A[i][j] * B[j][k] of nested entries
    (arrays that broadcast), written into one preallocated array: stacked
    small matmuls are allocation-bound in numpy, this is several times faster."""
    shape = np.broadcast_shapes(*(np.shape(A[i][j]) for i in range(3) for j in range(3)),
                                *(np.shape(B[j][k]) for j in range(3) for k in range(3)))
    out = np.empty((3, 3) + shape)
    tmp = np.empty(shape)
    for i in range(3):
        for k in range(3):
            o = out[i, k]
            np.multiply(A[i][0], B[0][k], out=o)
            o += np.multiply(A[i][1], B[1][k], out=tmp)
            o += np.multiply(A[i][2], B[2][k], out=tmp)
    return out


def _in_frame(a: np.ndarray, n: np.ndarray, R: np.ndarray) -> np.ndarray:
    """F^T @ R for the frame F with columns (a, n, a x n) and R (3, 3, ...)."""
    return _matmul((a, n, _cross(a, n)), R)


def _compose(x: np.ndarray, y: np.ndarray, z: np.ndarray, G: np.ndarray) -> np.ndarray:
    """[x y z] @ G for column vectors x, y, z (3, ...) and G (3, 3, ...)."""
    return _matmul([[c[i] for c in (x, y, z)] for i in range(3)], G)


# --------------------------------------------------------------------------- inputs


def _check_lengths(L: np.ndarray) -> None:
    """L (N-1, ...) bone lengths; zero = <= 1e-10 of the longest bone."""
    L = L.reshape(L.shape[0], -1)
    bad = ~(L > 1e-10 * L.max(axis=0))
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        raise ValueError(f"zero-length bone {i} (joint {i} -> joint {i + 1}): IK needs distinct joints")


def check_bone_lengths(P_rest) -> None:
    """Raise ValueError naming the first bone (joint i -> joint i+1) whose
    length is zero (<= 1e-10 of the longest bone) in any frame of `P_rest`
    (..., N, 3). Needs N >= 2."""
    P = np.asarray(P_rest, dtype=float)
    if P.ndim < 2 or P.shape[-1] != 3 or P.shape[-2] < 2:
        raise ValueError(f"a chain needs joint positions (..., N>=2, 3), got shape {P.shape}")
    _check_lengths(np.moveaxis(np.linalg.norm(np.diff(P, axis=-2), axis=-1), -1, 0))


def _inputs(P, Rw, points, *per_frame):
    """Validated float64 arrays and the frame count F they broadcast to.
    P, Rw, points come back in the internal layout and not broadcast (a
    constant FK chain is processed once): P (3, N, F?), Rw (3, 3, N, F?),
    points (3, ..., F?). per_frame: scalars or (F,) arrays (as (F?,)), or None."""
    P = np.asarray(P, dtype=float)
    Rw = np.asarray(Rw, dtype=float)
    points = np.asarray(points, dtype=float)
    if P.ndim != 3 or P.shape[-1] != 3 or P.shape[1] < 2:
        raise ValueError(f"P must be (F, N>=2, 3), got {P.shape}")
    if Rw.ndim != 4 or Rw.shape[1:] != (P.shape[1], 3, 3):
        raise ValueError(f"Rw must be (F, {P.shape[1]}, 3, 3), got {Rw.shape}")
    if points.ndim == 1:
        points = points[None]
    others = []
    for v in per_frame:
        v = None if v is None else np.asarray(v, dtype=float)
        others.append(v.reshape(1) if v is not None and v.ndim == 0 else v)
    leading = [P.shape[:1], Rw.shape[:1], points.shape[:1]] + [v.shape[:1] for v in others if v is not None]
    F = np.broadcast_shapes(*leading)[0]
    return (_cm(P), _cm(Rw, 2), _cm(points), *others, F)


def _reach(D, Lsum, soft, stretch: bool):
    """Effective start->end distance and bone scale for a target at distance D.

    Soft IK (Andersson): with softness distance d_s = min(soft, Lsum) and
    d_a = Lsum - d_s, a target beyond d_a is reached only to
    d_a + d_s * (1 - exp(-(D - d_a) / d_s)), which approaches full extension
    smoothly instead of snapping straight. soft = 0 is hard IK (min(D, Lsum)).
    stretch=True instead scales every bone by D / reach where the reach falls
    short, so the end effector lands on the target (never shrinks bones)."""
    Dr = np.minimum(D, Lsum)
    if np.any(soft > 0):
        ds = np.minimum(soft, Lsum)
        da = Lsum - ds
        decay = np.minimum(-(D - da) / np.where(ds > 0, ds, 1.0), 0.0)
        Dr = np.where((ds > 0) & (D > da), da - ds * np.expm1(decay), Dr)
    if not stretch:
        return Dr, np.ones_like(Dr)
    scale = np.where(D > Dr, D / np.maximum(Dr, _TINY * Lsum), 1.0)
    return np.where(D > Dr, D, Dr), scale


def _pole_dir(pole, s, dhat, fallback, Lsum):
    """Unit direction from the start->target line toward the pole; `fallback`
    where there is no pole or it is collinear with start->target."""
    if pole is None:
        return fallback
    p = pole - s
    return _unit(_perp(p, dhat), fallback, _COLLINEAR * (_norm(p) + Lsum))


# --------------------------------------------------------------------------- rotate plane


def solve_rotate_plane(P, Rw, target, pole=None, twist=0.0, stretch: bool = False,
                       soft=0.0, iterations: int = 128):
    """Rotate-plane IK (Maya's ikRPsolver) in world space.

    P (F,N,3), Rw (F,N,3,3), target (F,3), pole (F,3) world position or None,
    twist (F,) radians, soft (F,) or scalar softness distance (world units,
    see `_reach`), stretch bool. Returns (Rw_new (F,N,3,3), P_new (F,N,3)).

    N >= 3: the chain is solved in a plane through start and target. With a
    pole, the plane contains the pole point and the inner joints bulge toward
    the pole's side of the start->target line. Without a pole (or with a pole
    collinear with start->target) the plane is the FK chain's own plane,
    carried by the smallest rotation taking FK start->end onto start->target
    (single-chain behaviour). `twist` then rolls the plane about the
    start->target axis by exactly that angle (right hand). N == 3 is analytic
    (law of cosines); N > 3 runs `iterations` passes of FABRIK in that plane,
    started from the FK pose projected into it (deterministic; the end misses
    the target by the residual of the last pass, ~1e-11 of the chain length
    for the default count, more for targets near full extension).

    The FK plane: its bend side is the sum of the inner joints' offsets from
    the FK start->end line; if the FK chain is straight it is taken as if the
    middle joint had a small positive rotation about joint 0's world Z axis
    (plane normal = joint 0's Z, or Y if Z is within 30 degrees of the chain).
    Each delta maps the bone direction and the plane normal to the solved ones.

    N == 2 (single-joint IK, e.g. a clavicle): the joint aims at the target;
    the roll is set by the pole: the joint's world Y axis (made perpendicular
    to the bone; Z if Y is within 30 degrees of it) is turned to point at the
    pole's component perpendicular to the bone, then rolled by `twist`. No or
    collinear pole: the smallest aiming rotation (then twist). soft only
    matters with stretch for N == 2.

    Degenerate cases: out of reach, the chain straightens along start->target
    with the end on that ray at full reach (or stretches, or softens); target
    closer than the chain can fold, the chain folds as far as it can; target
    at the start (distance ~0) keeps the FK start->end direction; a target
    exactly behind the FK direction turns half a turn about the plane normal.
    """
    if pole is not None:
        pole = np.atleast_2d(np.asarray(pole, dtype=float))
        if pole.ndim != 2 or pole.shape[-1] != 3:
            raise ValueError(f"pole must be (F, 3), got {pole.shape}")
    P, Rw, target, pole, twist, soft, F = _inputs(P, Rw, target, pole, twist, soft)
    if pole is not None:
        pole = _cm(pole)
    if np.any(soft < 0):
        raise ValueError("soft must be >= 0")
    s = P[:, 0]
    b = np.diff(P, axis=1)
    L = _norm(b)
    _check_lengths(L)
    a = b / L
    Lsum = L.sum(axis=0)
    e_hat = _unit(P[:, -1] - s, a[:, 0], _TINY * Lsum)
    d = target - s
    dhat = _unit(d, e_hat, _TINY * Lsum)
    Dr, scale = _reach(_norm(d), Lsum, soft, stretch)
    if P.shape[1] == 2:
        Rw_new, P_new = _solve_one_bone(P, Rw, a, L, Lsum, dhat, pole, twist, scale)
    else:
        Rw_new, P_new = _solve_planar(P, Rw, a, L, Lsum, e_hat, dhat, Dr, scale, pole, twist, iterations)
    return _api(Rw_new, 2, F), _api(P_new, 1, F)


def solve_single_chain(P, Rw, target, twist=0.0, stretch: bool = False, soft=0.0,
                       iterations: int = 128):
    """Single-chain IK (Maya's ikSCsolver): `solve_rotate_plane` without a
    pole, i.e. the chain keeps its FK plane, swung by the smallest rotation
    that aims its start->end at the target, then rolled by `twist`."""
    return solve_rotate_plane(P, Rw, target, None, twist, stretch, soft, iterations)


def _solve_one_bone(P, Rw, a, L, Lsum, dhat, pole, twist, scale):
    s = P[:, 0]
    a0 = a[:, 0]
    r_fk = _perp_axis(Rw[:, 1, 0], Rw[:, 2, 0], a0)
    swung = _perp(_swing_vec(a0, dhat, r_fk, _cross(a0, r_fk)), dhat)
    r = _rotate_vec(_pole_dir(pole, s, dhat, swung / _norm(swung), Lsum), dhat, twist)
    G = _in_frame(a0[:, None], r_fk[:, None], Rw)
    Rw_new = _compose(dhat[:, None], r[:, None], _cross(dhat, r)[:, None], G)
    end = s + (L[0] * scale) * dhat
    P_new = np.stack([np.broadcast_to(s, end.shape), end], axis=1)
    return Rw_new, P_new


def _solve_planar(P, Rw, a, L, Lsum, e_hat, dhat, Dr, scale, pole, twist, iterations):
    s = P[:, 0]
    N = P.shape[1]
    # FK plane: normal n_fk, bend side u_fk = e_hat x n_fk.
    rel = P - s[:, None]
    w = _perp(rel[:, 1:-1], e_hat[:, None]).sum(axis=1)
    n_fk = _unit(_cross(w, e_hat), lambda: _perp_axis(Rw[:, 2, 0], Rw[:, 1, 0], e_hat),
                 _COLLINEAR * Lsum)
    # Solved plane: normal n, bend side u.
    n_sw = _perp(_swing_vec(e_hat, dhat, n_fk, n_fk), dhat)
    u_sw = _cross(dhat, n_sw / _norm(n_sw))
    u = _rotate_vec(_pole_dir(pole, s, dhat, u_sw, Lsum), dhat, twist)
    n = _cross(u, dhat)
    # 2D solve: x along start->target, y toward u; qx, qy (N, F).
    Ls = L * scale
    if N == 3:
        qx, qy = _two_bone_2d(Ls, Dr)
    else:
        u_fk = _cross(e_hat, n_fk)
        qx, qy = _fabrik_2d(_dot(rel, e_hat[:, None]), _dot(rel, u_fk[:, None]), Ls, Dr, iterations)
    P_new = s[:, None] + qx * dhat[:, None] + qy * u[:, None]
    dx, dy = np.diff(qx, axis=0), np.diff(qy, axis=0)
    h = np.hypot(dx, dy)
    # Bone i's delta maps (a_i, n_fk) to (a_new_i, n); the end joint uses bone N-2's.
    ext = np.r_[np.arange(N - 1), N - 2]
    a_ext = a[:, ext]
    if N == 3:  # n_fk is perpendicular to both bones by construction
        n_bone = n_fk[:, None]
    else:
        n_bone = _unit(_perp(n_fk[:, None], a_ext),
                       lambda: _perp_axis(Rw[:, 2][:, ext], Rw[:, 1][:, ext], a_ext), _COLLINEAR)
    G = _in_frame(a_ext, n_bone, Rw)
    a_new = (dx / h)[ext] * dhat[:, None] + (dy / h)[ext] * u[:, None]
    n_new = n[:, None]
    return _compose(a_new, n_new, _cross(a_new, n_new), G), P_new


def _two_bone_2d(Ls, Dr):
    """Planar two-bone pose, coordinates (3, F) each: start at the origin, end
    at (dist, 0), middle on the +y side; dist clamped to the reachable annulus.
    The middle's height comes from Heron's product of the triangle, exactly 0
    at the annulus' edges (cos/sqrt(1 - cos^2) loses half the digits there)."""
    L0, L1 = Ls[0], Ls[1]
    total, diff = L0 + L1, np.abs(L0 - L1)
    dist = np.maximum(np.clip(Dr, diff, total), _TINY * total)
    x = ((L0 - L1) * total + dist * dist) / (2.0 * dist)
    prod = (total + dist) * (total - dist) * (dist - diff) * (dist + diff)
    y = np.sqrt(np.maximum(prod, 0.0)) / (2.0 * dist)
    fix = L0 / np.hypot(x, y)  # bone 0 exactly L0 long
    z = np.zeros_like(x)
    return np.stack([z, x * fix, dist]), np.stack([z, y * fix, z])


def _unit2(x, y, fx, fy):
    n = np.hypot(x, y)
    ok = n > 0
    n = np.where(ok, n, 1.0)
    return np.where(ok, x / n, fx), np.where(ok, y / n, fy)


def _fabrik_2d(x0, y0, Ls, Dr, iterations: int):
    """FABRIK in the plane: start fixed at the origin, target at (Dr, 0).
    x0, y0 (N, F?) initial joints, Ls (N-1, F). A fixed number of
    backward/forward passes (bone lengths exact after each); out of reach, the
    chain is laid straight along +x. Returns qx, qy (N, F)."""
    N = x0.shape[0]
    F = Dr.shape[0]
    X = np.array(np.broadcast_to(x0, (N, F)))
    Y = np.array(np.broadcast_to(y0, (N, F)))
    Lt = np.ascontiguousarray(np.broadcast_to(Ls, (N - 1, F)))
    fx, fy = _unit2(np.diff(X, axis=0), np.diff(Y, axis=0), 1.0, 0.0)
    for _ in range(iterations):
        X[-1], Y[-1] = Dr, 0.0
        for i in range(N - 2, -1, -1):
            ux, uy = _unit2(X[i] - X[i + 1], Y[i] - Y[i + 1], -fx[i], -fy[i])
            X[i], Y[i] = X[i + 1] + Lt[i] * ux, Y[i + 1] + Lt[i] * uy
        X[0], Y[0] = 0.0, 0.0
        for i in range(1, N):
            ux, uy = _unit2(X[i] - X[i - 1], Y[i] - Y[i - 1], fx[i - 1], fy[i - 1])
            X[i], Y[i] = X[i - 1] + Lt[i - 1] * ux, Y[i - 1] + Lt[i - 1] * uy
    cum = np.concatenate([np.zeros((1, F)), np.cumsum(Lt, axis=0)])
    out = Dr >= cum[-1] * (1.0 - 1e-12)
    return np.where(out, cum, X), np.where(out, 0.0, Y)


# --------------------------------------------------------------------------- spline IK


def place_chain_on_curve(curve_points, bone_lengths, start=None, stretch: bool = False):
    """Joint positions (F,N,3) of a chain laid on a sampled curve (Maya spline IK).

    curve_points (F,S,3): dense samples of the curve, in order; the curve is
    the polyline through them. bone_lengths (N-1,) or (F,N-1). Joint 0 sits at
    the curve start (or at arc-length fraction `start` (scalar or (F,)) of the
    polyline, clipped to [0, 1], like Maya's ikHandle offset). Each next joint
    is where the polyline, walking on from the previous joint, first leaves
    the sphere of radius = bone length around it (exact line-sphere
    intersection inside the sample segment), so consecutive joints are exactly
    one bone length apart (chord, not arc). When the curve runs out, the chain
    continues straight along the last non-degenerate segment's direction (the
    end tangent). stretch=True scales all lengths by curve length / chain
    length (shrinking too). A curve whose samples all coincide continues
    along world +X.
    """
    C = np.asarray(curve_points, dtype=float)
    if C.ndim != 3 or C.shape[-1] != 3 or C.shape[1] < 2:
        raise ValueError(f"curve_points must be (F, S>=2, 3), got {C.shape}")
    L = np.asarray(bone_lengths, dtype=float)
    F = np.broadcast_shapes(C.shape[:1], L.shape[:-1] or (1,))[0]
    joints = _place_cm(_cm(C), np.broadcast_to(L, (F, L.shape[-1])).T, start, stretch)
    return _api(joints, 1, F)


def _place_cm(C, L, start, stretch: bool):
    """place_chain_on_curve in the internal layout: C (3, S, F?), L (N-1, F);
    returns joints (3, N, F)."""
    bad = ~(L > 0)
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        raise ValueError(f"zero-length bone {i} (joint {i} -> joint {i + 1}): spline IK needs bone lengths > 0")
    F = L.shape[1]
    C = np.ascontiguousarray(np.broadcast_to(C, C.shape[:2] + (F,)))
    S = C.shape[1]
    cols = np.arange(F)
    seg = np.diff(C, axis=1)
    seg_len = _norm(seg)
    cum = np.concatenate([np.zeros((1, F)), np.cumsum(seg_len, axis=0)])
    total = cum[-1]
    if stretch:
        L = L * (total / L.sum(axis=0))
    # End tangent: the last segment longer than a tiny fraction of the curve.
    long_seg = seg_len > _TINY * np.maximum(total, 1e-300)
    last = S - 2 - np.argmax(long_seg[::-1], axis=0)
    x_axis = np.array([1.0, 0.0, 0.0])[:, None]
    tangent = np.where(long_seg.any(axis=0), _unit(seg[:, last, cols], x_axis, 0.0), x_axis)
    # One more sample far along the tangent: the walk always finds an exit.
    far = C[:, -1] + tangent * (2.0 * L.sum(axis=0) + total)
    Cx = np.concatenate([C, far[:, None]], axis=1)
    # Start point p on segment j.
    if start is None:
        p, j = C[:, 0], np.zeros(F, dtype=int)
    else:
        s0 = np.clip(np.broadcast_to(np.asarray(start, dtype=float), (F,)), 0.0, 1.0) * total
        j = np.clip((cum[1:-1] <= s0).sum(axis=0), 0, S - 2)
        sl = seg_len[j, cols]
        t = np.clip((s0 - cum[j, cols]) / np.where(sl > 0, sl, 1.0), 0.0, 1.0)
        p = C[:, j, cols] + t * seg[:, j, cols]
    # Search a window of samples ahead first (the exit is usually a few
    # samples on); frames that leave it without an exit search the rest.
    window = np.arange(1, min(S, int(np.ceil(2.0 * S * (L / np.maximum(total, 1e-300)).max())) + 4) + 1)
    joints = [p]
    for Li in L:
        k = _first_exit(Cx, p, j, Li, window, cols)
        m = k - 1
        A = np.where(m == j, p, Cx[:, m, cols])
        v = Cx[:, k, cols] - A
        p = A + _exit_param(A - p, v, Li) * v
        j = m
        joints.append(p)
    return np.stack(joints, axis=1)


def _first_exit(Cx, p, j, radius, window, cols):
    """Index (F,) of the first sample of Cx (3, S+1, F) after sample j whose
    distance from p is >= radius (the last sample always qualifies)."""
    last = Cx.shape[1] - 1
    ahead = np.minimum(j + window[:, None], last)
    r = Cx[:, ahead, cols] - p[:, None]
    beyond = _dot(r, r) >= radius * radius
    k = ahead[np.argmax(beyond, axis=0), cols]
    missed = ~beyond.any(axis=0)
    if missed.any():
        f = np.flatnonzero(missed)
        r = Cx[:, :, f] - p[:, None, f]
        rest = (_dot(r, r) >= radius[f] ** 2) & (np.arange(last + 1)[:, None] > j[f])
        k[f] = np.argmax(rest, axis=0)
    return k


def _exit_param(r, v, radius):
    """t in [0, 1] with |r + t v| = radius, for r inside the sphere (|r| < radius)
    and r + v outside or on it: the larger root, in its stable form."""
    qa = _dot(v, v)
    qb = 2.0 * _dot(r, v)
    qc = _dot(r, r) - radius * radius
    root = np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))
    pos = qb >= 0
    den = np.where(pos, qb + root, 2.0 * qa)
    num = np.where(pos, -2.0 * qc, root - qb)
    return np.clip(num / np.where(den > 0, den, 1.0), 0.0, 1.0)


def solve_spline_ik(P, Rw, curve_points, roll=0.0, twist=0.0, stretch: bool = False, start=None):
    """Spline IK (Maya's ikSplineSolver) in world space.

    P (F,N,3), Rw (F,N,3,3) FK chain; curve_points (F,S,3) dense curve samples;
    roll, twist (F,) radians. Positions come from `place_chain_on_curve` with
    the FK bone lengths (`stretch`, `start` passed on). Joint i (< N-1) turns by
    the smallest rotation taking its FK bone direction onto its new one
    (half a turn about its world Z axis, or Y, if exactly reversed), then rolls
    about the new bone direction by roll + twist * i / (N-2): `roll` at the
    first joint, `roll + twist` at the last bone's joint (a one-bone chain gets
    roll + twist). The end joint is carried by its parent's delta.
    Returns (Rw_new (F,N,3,3), P_new (F,N,3)).
    """
    P, Rw, C, roll, twist, F = _inputs(P, Rw, curve_points, roll, twist)
    if C.ndim != 3 or C.shape[1] < 2:
        raise ValueError("curve_points must be (F, S>=2, 3)")
    N = P.shape[1]
    b = np.diff(P, axis=1)
    L = _norm(b)
    _check_lengths(L)
    P_new = _place_cm(C, np.broadcast_to(L, (N - 1, F)), start, stretch)
    b_new = np.diff(P_new, axis=1)
    ext = np.r_[np.arange(N - 1), N - 2]
    a = (b / L)[:, ext]
    a_new = (b_new / _norm(b_new))[:, ext]
    half_axis = _perp_axis(Rw[:, 2][:, ext], Rw[:, 1][:, ext], a)
    frac = np.arange(N - 1) / (N - 2) if N > 2 else np.ones(1)
    angle = (roll + twist * frac[:, None])[ext]
    # Turn Rw's columns Rw[:, k] (vectors along axis 0, k along axis 1).
    a, a_new, half_axis = a[:, None], a_new[:, None], half_axis[:, None]
    Rw_new = _rotate_vec(_swing_vec(a, a_new, Rw, half_axis), a_new, angle)
    return _api(Rw_new, 2, F), _api(P_new, 1, F)
