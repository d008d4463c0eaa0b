"""Lofted muscle surfaces: a B-spline loft through closed cross-sections.

A muscle has N sections, each S points around a closed curve, given per
frame as a pivot c_n (the section's origin) and offsets r_nj = q_nj - c_n.
The loft interpolates the sections in u (along the muscle) with the
interpolating B-spline of rigc.kernels.bspline, knots and chord-length
parameters fixed from the rest pivots, so one (U, N) matrix `Mu` maps
sections to rings every frame: ring centres Mu @ c, ring offsets Mu @ r.
Sections are resampled in v (around) once, at build time, to the same S
points (a circle is sampled exactly; a point list by periodic cubic
interpolation). The tessellated mesh is ring-major (vertex i*S + j is point
j of ring i), then two cap centres (the first and last pivots), closed with
triangle fans: a watertight mesh.

Volume preservation scales every offset by one factor k (sections scaled
about their pivots). Vertices are c + k r, so the mesh's signed volume
(1/6) sum det[p0, p1, p2] is a polynomial in k whose k^0 and k^1 terms
vanish exactly (every side triangle has two vertices on one ring; the k^1
terms telescope to zero around each ring; cap fans share their centre):
    V(k) = a2 k^2 + a3 k^3,
where a3 is non-zero only when the sections do not lie in parallel planes.
V(k) = target is solved in closed form (`preservation_factor`).
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.bspline import BSpline, averaged_knots, chord_params, interpolation_matrix

# Plane axes (e1, e2) of a circle with a given normal; e1 x e2 = normal.
_PLANE = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}


def circle_points(radius: float, count: int, normal: str = "x") -> np.ndarray:
    """(count, 3) points of a circle about the origin, point j at angle 2πj/count
    from e1 towards e2 (normal x: e1 = +Y, e2 = +Z, as rigc's tubes)."""
    phi = 2.0 * np.pi * np.arange(count) / count
    out = np.zeros((count, 3))
    a, b = _PLANE[normal]
    out[:, a] = radius * np.cos(phi)
    out[:, b] = radius * np.sin(phi)
    return out


def resample_closed(points: np.ndarray, count: int) -> np.ndarray:
    """(M, 3) points of a closed curve -> (count, 3) on its periodic cubic
    interpolant (uniform parameter by index). Point 0 is kept first; M == count
    returns the points unchanged. Needs M >= 3."""
    pts = np.asarray(points, dtype=np.float64)
    m = len(pts)
    if m == count:
        return pts.copy()
    t = np.arange(m + 1) / m
    closed = np.vstack([pts, pts[:1]])
    import scipy.interpolate  # lazily: it costs ~0.3 s to import

    spline = scipy.interpolate.make_interp_spline(t, closed, k=3, bc_type="periodic")
    return spline(np.arange(count) / count)


def loft_matrix(rest_pivots: np.ndarray, rings: int, degree: int = 3) -> np.ndarray:
    """(rings, N) matrix taking N section values to `rings` evenly spaced
    rings (u = 0 .. 1, the first and last rings are the end sections).
    Raises ValueError when two consecutive pivots coincide."""
    params = chord_params(rest_pivots)
    spline = BSpline(averaged_knots(params, degree), min(degree, len(params) - 1))
    return spline.basis(np.linspace(0.0, 1.0, rings)) @ interpolation_matrix(params, degree)


def loft_row(rest_pivots: np.ndarray, u: float, degree: int = 3) -> np.ndarray:
    """(N,) weights of the sections at one parameter u (e.g. the centre, 0.5)."""
    params = chord_params(rest_pivots)
    spline = BSpline(averaged_knots(params, degree), min(degree, len(params) - 1))
    return (spline.basis(np.array([u])) @ interpolation_matrix(params, degree))[0]


def loft_faces(rings: int, sides: int) -> np.ndarray:
    """Triangles of a ring-major tube with two cap fans (centres after the rings)."""
    j = np.arange(sides)
    r = np.arange(rings - 1)[:, None]
    a, b = r * sides + j, r * sides + (j + 1) % sides
    side = np.stack([np.stack([a, b, b + sides], -1), np.stack([a, b + sides, a + sides], -1)],
                    axis=2).reshape(-1, 3)
    start, end, last = rings * sides, rings * sides + 1, (rings - 1) * sides
    caps = [np.stack([np.full(sides, start), (j + 1) % sides, j], -1),
            np.stack([np.full(sides, end), last + j, last + (j + 1) % sides], -1)]
    return np.concatenate([side, *caps]).astype(np.int64)


def split_vertices(mu: np.ndarray, pivots: np.ndarray, offsets: np.ndarray):
    """Sections -> mesh vertices as centre + radial parts, each (F, U*S + 2, 3).

    pivots (F, N, 3), offsets (F, N, S, 3); cap centres have radial part 0."""
    f = max(len(pivots), len(offsets))
    pivots = np.broadcast_to(pivots, (f,) + pivots.shape[1:])
    centres = np.einsum("un,fnc->fuc", mu, pivots)  # (F,U,3)
    radial = np.broadcast_to(np.einsum("un,fnsc->fusc", mu, offsets),
                             (f, len(mu)) + offsets.shape[2:])  # (F,U,S,3)
    u, s = radial.shape[1:3]
    c = np.concatenate([np.broadcast_to(centres[:, :, None], radial.shape).reshape(f, u * s, 3),
                        pivots[:, [0, -1]]], axis=1)
    r = np.concatenate([radial.reshape(f, u * s, 3), np.zeros((f, 2, 3))], axis=1)
    return c, r, centres


def volume_coefficients(c: np.ndarray, r: np.ndarray, faces: np.ndarray):
    """(a2, a3), each (F,), with the volume of the mesh c + k r equal to
    a2 k^2 + a3 k^3 (see the module docstring)."""
    # Component planes (F, T) per face corner: the triple products written out, which is
    # several times faster than np.cross on (F, T, 3) stacks (its axis juggling and
    # temporaries dominate at muscle sizes).
    cx, cy, cz = (np.ascontiguousarray(c[..., i]) for i in range(3))
    rx, ry, rz = (np.ascontiguousarray(r[..., i]) for i in range(3))
    corner = [faces[:, i] for i in range(3)]
    C = [(cx[:, k], cy[:, k], cz[:, k]) for k in corner]
    R = [(rx[:, k], ry[:, k], rz[:, k]) for k in corner]

    def triple(a, b, d) -> np.ndarray:  # Σ over faces of a · (b × d), per frame
        return (a[0] * (b[1] * d[2] - b[2] * d[1]) + a[1] * (b[2] * d[0] - b[0] * d[2])
                + a[2] * (b[0] * d[1] - b[1] * d[0])).sum(axis=-1)

    a3 = triple(R[0], R[1], R[2]) / 6.0
    a2 = (triple(C[0], R[1], R[2]) + triple(R[0], C[1], R[2]) + triple(R[0], R[1], C[2])) / 6.0
    return a2, a3


def tube_volume_coefficients(c: np.ndarray, r: np.ndarray, rings: int, sides: int):
    """volume_coefficients for the mesh of loft_faces(rings, sides), from its structure:
    the same (a2, a3) without gathering face corners (several times less work per frame).

    Ring i's vertices are C_i + k a_j (one centre per ring), ring i+1's C_{i+1} + k b_j,
    j + 1 taken around the ring; its side triangles (A_j, A_j+1, B_j+1) and
    (A_j, B_j+1, B_j) sum, with X = a_j+1 - b_j, to 6 a3 = Σ a_j · (X × b_j+1) and
    6 a2 = Σ C_i · ((X - a_j) × b_j+1) + C_i+1 · (a_j × (X + b_j+1)), the centres'
    dot products taken after summing around the ring; the cap fans add
    E · Σ a_j+1 × a_j (first ring, E its cap centre) and E' · Σ b_j × b_j+1 (last ring)."""
    f, n = len(c), rings * sides
    ring = np.moveaxis(r[:, :n].reshape(f, rings, sides, 3), -1, 0)  # (3, F, U, S)
    centre = np.moveaxis(c[:, :n:sides], -1, 0)  # (3, F, U)
    start, end = np.moveaxis(c[:, n], -1, 0), np.moveaxis(c[:, n + 1], -1, 0)  # (3, F)
    nxt = np.roll(ring, -1, axis=-1)
    a, b, a1, b1 = ring[..., :-1, :], ring[..., 1:, :], nxt[..., :-1, :], nxt[..., 1:, :]
    x = a1 - b

    def cross(u, v):
        return np.stack([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                         u[0] * v[1] - u[1] * v[0]])

    def dot(u, v):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    a3 = dot(a, cross(x, b1)).sum(axis=(-2, -1))
    inner = cross(x - a, b1).sum(axis=-1)  # (3, F, U-1): dotted with C_i
    outer = cross(a, x + b1).sum(axis=-1)  # dotted with C_i+1
    caps = dot(start, cross(nxt[:, :, 0], ring[:, :, 0]).sum(axis=-1)) \
        + dot(end, cross(ring[:, :, -1], nxt[:, :, -1]).sum(axis=-1))
    a2 = (dot(centre[..., :-1], inner) + dot(centre[..., 1:], outer)).sum(axis=-1) + caps
    return a2 / 6.0, a3 / 6.0


class ScaledVolume:
    """The volume of a muscle's sections placed at rest and scaled about their pivots, as a
    polynomial in the scale factors: what volume preservation aims at, every frame.

    With s (3N,) the factors of each section's axes (scale / rest scale, section-major),
    section n's offsets are Σ_a s_na · L_n[:, a] · local_nj[a], so the mesh's radial parts
    are R = Σ_p s_p G_p (G_p (V, 3): p's field, lofted by Mu) about the fixed rest centres
    C, and its volume coefficients (volume_coefficients) are the forms
        b2 = Σ_pq Q_pq s_p s_q,    b3 = Σ_pqr T_pqr s_p s_q s_r,
    Q (3N, 3N) and T (3N, 3N, 3N) summed over the faces once, here, instead of re-lofting
    and re-summing the whole mesh on every frame."""

    def __init__(self, mu: np.ndarray, rest_pivots: np.ndarray, rest_linear: np.ndarray,
                 local: np.ndarray, faces: np.ndarray):
        n, sides = local.shape[:2]
        field = np.zeros((n, 3, len(mu), sides, 3))  # G[(n, a), ring, j, :]
        for sec in range(n):
            for a in range(3):
                offsets = rest_linear[sec][:, a] * local[sec, :, a, None]  # (S, 3)
                field[sec, a] = mu[:, sec, None, None] * offsets
        g = np.concatenate([field.reshape(3 * n, -1, 3), np.zeros((3 * n, 2, 3))], axis=1)
        c, _, _ = split_vertices(mu, rest_pivots[None], np.zeros((1,) + local.shape))
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        g0, g1, g2 = (g[:, faces[:, i]] for i in range(3))
        c0, c1, c2 = (c[0, faces[:, i]] for i in range(3))
        form = dict(optimize=True)
        self.cubic = np.einsum("ati,btj,ctk,ijk->abc", g0, g1, g2, eps, **form).ravel() / 6.0
        self.quadratic = (np.einsum("ti,btj,ctk,ijk->bc", c0, g1, g2, eps, **form)
                          + np.einsum("bti,tj,ctk,ijk->bc", g0, c1, g2, eps, **form)
                          + np.einsum("bti,ctj,tk,ijk->bc", g0, g1, c2, eps, **form)
                          ).ravel() / 6.0

    def volume(self, factors: np.ndarray) -> np.ndarray:
        """factors (F, N, 3) -> (F,) the scaled sections' loft volume b2 + b3. Elementwise
        products and row sums: a frame's value does not depend on the batch."""
        s = factors.reshape(len(factors), -1)
        pairs = (s[:, :, None] * s[:, None, :]).reshape(len(s), -1)
        triples = (pairs[:, :, None] * s[:, None, :]).reshape(len(s), -1)
        return (pairs * self.quadratic).sum(axis=1) + (triples * self.cubic).sum(axis=1)


_EPS_MAX = 2.0 / (3.0 * np.sqrt(3.0))  # y^3 - y - eps has three real roots for |eps| <= this


def preservation_factor(a2: np.ndarray, a3: np.ndarray, target: np.ndarray) -> np.ndarray:
    """k > 0 with a2 k^2 + a3 k^3 = target, in closed form (no iteration).

    With k0 = sqrt(target / a2), k = k0 / y where y is the root near 1 of
    y^3 - y - eps = 0, eps = a3 k0 / a2 (trigonometric form for
    |eps| <= 2/(3√3), hyperbolic beyond). a3 = 0 (parallel sections) gives
    k = k0 exactly. Degenerate cases, documented rather than NaN: a2 <= 0 or
    target <= 0 (a collapsed or inside-out loft) gives k = 1; eps below
    -2/(3√3) (the target exceeds the largest volume the k^3 term allows)
    gives the k of that largest volume.
    """
    a2, a3, target = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64)
                                           for x in (a2, a3, target)))
    ok = (a2 > 0) & (target > 0)
    k0 = np.sqrt(np.where(ok, target, 1.0) / np.where(ok, a2, 1.0))
    eps = np.where(ok, a3 * k0 / np.where(ok, a2, 1.0), 0.0)
    small = eps <= _EPS_MAX
    e = np.clip(eps, -_EPS_MAX, _EPS_MAX)
    y_trig = 2.0 / np.sqrt(3.0) * np.cos(np.arccos(np.clip(1.5 * np.sqrt(3.0) * e, -1, 1)) / 3.0)
    big = np.maximum(1.5 * np.sqrt(3.0) * eps, 1.0)
    y_hyp = 2.0 / np.sqrt(3.0) * np.cosh(np.arccosh(big) / 3.0)
    y = np.where(eps == 0.0, 1.0, np.where(small, y_trig, y_hyp))
    return np.where(ok, k0 / y, 1.0)


def polyline_length(points: np.ndarray) -> np.ndarray:
    """(F, U, 3) -> (F,) summed segment lengths."""
    return np.linalg.norm(np.diff(points, axis=1), axis=-1).sum(axis=1)


def influence_frame(centre: np.ndarray, first: np.ndarray, last: np.ndarray,
                    up: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(F,4,4) world matrix: origin `centre`, X along last - first, Y the part
    of `up` perpendicular to X, Z = X × Y, columns scaled by `scale` (F, 3).

    Degenerate cases (never NaN): coincident end pivots keep X = the part of
    world X perpendicular to `up` (or world Z); `up` parallel to X uses the
    world axis least aligned with X instead.
    """
    centre, first, last, up, scale = np.broadcast_arrays(centre, first, last, up, scale)
    x = last - first
    xn = np.linalg.norm(x, axis=-1, keepdims=True)
    fallback = _perpendicular(up, np.eye(3)[0])
    x = np.where(xn > 1e-12, x / np.where(xn > 1e-12, xn, 1.0), fallback)
    y = _perpendicular(x, up)
    z = np.cross(x, y)
    out = np.zeros(centre.shape[:-1] + (4, 4))
    out[..., :3, 0], out[..., :3, 1], out[..., :3, 2] = x, y, z
    out[..., :3, :3] *= scale[..., None, :]
    out[..., :3, 3] = centre
    out[..., 3, 3] = 1.0
    return out


def _perpendicular(axis: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit part of v perpendicular to unit `axis`; the least-aligned world axis if v ∥ axis."""
    axis, v = np.broadcast_arrays(axis, v)
    p = v - np.sum(v * axis, -1, keepdims=True) * axis
    n = np.linalg.norm(p, axis=-1, keepdims=True)
    world = np.eye(3)[np.argmin(np.abs(axis), axis=-1)]
    q = world - np.sum(world * axis, -1, keepdims=True) * axis
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(n > 1e-9, p / np.where(n > 1e-9, n, 1.0), q)
