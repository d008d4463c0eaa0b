"""The compiled (numba) jiggle kernel, imported only by rigc.kernels.flesh.JiggleKernel when
an evaluation asks for the compiled kernels (EvalContext.fast True), so numba loads only
then. Module-level functions: numba's cache (cache=True) keeps them across processes, which
it does not reliably for closures.

Semantics and the order of each element's arithmetic: rigc.kernels.flesh (the float64
reference, JiggleKernel). The differences are only in how sums are associated: inner
products here run serially (three accumulators, one per component), numpy's einsum and the
sparse incidence product pairwise, so the two agree to round-off, not bit for bit
(tests/test_jiggle_compiled.py). Each path alone is deterministic and carries its whole
state from chunk to chunk, so a bake cut into any chunks gives the same bits.

Layout: every per-vertex array is (R, 3) float64 (the op's stored layout; the reference
works component-major (3, R), which changes no element's arithmetic); the patch points
(P, 3); faces (Fp, 3) int64 into the patch; each region vertex's faces as a ring
(ring_start (R+1,), ring: face indices, ascending: VolumePatch.incidence's CSR rows).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")
def _dot(x, y):
    """Sum of x * y over every element of two (R, 3) arrays."""
    s0 = s1 = s2 = 0.0
    for i in range(x.shape[0]):
        s0 += x[i, 0] * y[i, 0]
        s1 += x[i, 1] * y[i, 1]
        s2 += x[i, 2] * y[i, 2]
    return s0 + s1 + s2


@numba.njit(cache=True, error_model="numpy", inline="always")
def _limit_vertex(u, du, u_limit, i):
    """Clamp |u_i| to u_limit_i in place, removing the outward velocity (the reference's
    _limit for one vertex); returns whether it was clamped. A vertex within half its
    limit (most of them) is passed without the square root."""
    r2 = u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2]
    if r2 <= 0.25 * (u_limit[i] * u_limit[i]):
        return False
    r = np.sqrt(r2)
    if not r > u_limit[i]:
        return False
    n0, n1, n2 = u[i, 0] / r, u[i, 1] / r, u[i, 2] / r
    scale = u_limit[i] / r
    u[i, 0] *= scale
    u[i, 1] *= scale
    u[i, 2] *= scale
    outward = max(du[i, 0] * n0 + du[i, 1] * n1 + du[i, 2] * n2, 0.0)
    du[i, 0] -= outward * n0
    du[i, 1] -= outward * n1
    du[i, 2] -= outward * n2
    return True


@numba.njit(cache=True, error_model="numpy")
def _limit(u, du, u_limit, held):
    """_limit_vertex over every vertex; held (R,) <- clamped; returns whether any was."""
    some = False
    for i in range(u.shape[0]):
        r2 = u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2]
        h = r2 > 0.25 * (u_limit[i] * u_limit[i]) and _limit_vertex(u, du, u_limit, i)
        held[i] = h
        some = some or h
    return some


@numba.njit(cache=True, error_model="numpy")
def _at_limit(u, u_limit, held):
    """held (R,) <- |u_i| >= u_limit_i (1 - 1e-12) (the reference's _at_limit); returns
    whether any is."""
    some = False
    for i in range(u.shape[0]):
        r = np.sqrt(u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2])
        h = r >= u_limit[i] * (1.0 - 1e-12)
        held[i] = h
        some = some or h
    return some


@numba.njit(cache=True, error_model="numpy")
def _direction(a, u, held, d):
    """The volume correction's direction into d (R, 3): a, made tangent to the limit sphere
    at the held vertices (zero where u = 0 there); returns <d, d> (the reference's
    _direction when some vertex is held)."""
    for i in range(a.shape[0]):
        if held[i]:
            r = np.sqrt(u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2])
            if r == 0.0:
                d[i, 0] = d[i, 1] = d[i, 2] = 0.0
                continue
            n0, n1, n2 = u[i, 0] / r, u[i, 1] / r, u[i, 2] / r
            an = a[i, 0] * n0 + a[i, 1] * n1 + a[i, 2] * n2
            d[i, 0], d[i, 1], d[i, 2] = a[i, 0] - an * n0, a[i, 1] - an * n1, a[i, 2] - an * n2
        else:
            d[i, 0], d[i, 1], d[i, 2] = a[i, 0], a[i, 1], a[i, 2]
    return _dot(d, d)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _capped(step, dd, cap):
    """The reference's _correct's step, its correction's norm |step| sqrt(dd) capped."""
    size = abs(step) * np.sqrt(dd)
    return step * (cap / size) if size > cap else step


@numba.njit(cache=True, error_model="numpy")
def _copy(dst, src):
    """dst[:] = src for (n, 3) arrays (a plain loop: numba's slice copy is slower)."""
    for i in range(src.shape[0]):
        for k in range(3):
            dst[i, k] = src[i, k]


@numba.njit(cache=True, error_model="numpy")
def _six_volume(p, faces, area):
    """6 x the patch's signed volume term sum_f a . ((b - a) x (c - a)) of points p (P, 3);
    area (Fp, 3) (if it has rows) receives each face's (b - a) x (c - a)."""
    keep = area.shape[0] > 0
    s = 0.0
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        a0, a1, a2 = p[i0, 0], p[i0, 1], p[i0, 2]
        e10, e11, e12 = p[i1, 0] - a0, p[i1, 1] - a1, p[i1, 2] - a2
        e20, e21, e22 = p[i2, 0] - a0, p[i2, 1] - a1, p[i2, 2] - a2
        c0 = e11 * e22 - e12 * e21
        c1 = e12 * e20 - e10 * e22
        c2 = e10 * e21 - e11 * e20
        s += a0 * c0 + a1 * c1 + a2 * c2
        if keep:
            area[f, 0], area[f, 1], area[f, 2] = c0, c1, c2
    return s


@numba.njit(cache=True, error_model="numpy")
def _weighted_gradient(a, area, ring_start, ring, weights):
    """a (R, 3) <- w grad V = w (sum of the region vertex's face areas, in face order as
    the reference's incidence product) / 6; ring_start (R+1,), ring: each region vertex's
    faces in the incidence matrix's CSR order (the reference's). Returns <a, a> (as _dot)."""
    for i in range(a.shape[0]):
        g0 = g1 = g2 = 0.0
        for j in range(ring_start[i], ring_start[i + 1]):
            f = ring[j]
            g0 += area[f, 0]
            g1 += area[f, 1]
            g2 += area[f, 2]
        a[i, 0] = (g0 / 6.0) * weights[i]
        a[i, 1] = (g1 / 6.0) * weights[i]
        a[i, 2] = (g2 / 6.0) * weights[i]
    return _dot(a, a)


@numba.njit(cache=True, error_model="numpy")
def _deformed(p, q, in_patch, weights, u):
    """p (P, 3) <- the goal patch q with w u added at the region's rows."""
    _copy(p, q)
    for i in range(u.shape[0]):
        j = in_patch[i]
        for k in range(3):
            p[j, k] += weights[i] * u[i, k]


@numba.njit(cache=True, error_model="numpy")
def _exact(u, du, a, u_ref, q, p, faces, ring_start, ring, in_patch, weights, u_limit,
           limited, volume_scale, held, d, area, vol_q):
    """Remove the exact volume change (the reference's _exact; vol_q: 6 V of the goal
    patch q); a, u_ref updated in place. Returns (<a, a>, <a, u_ref>). Each Newton step
    is a pass over the deformed patch's faces (volume and gradient) and a few simple
    passes over the region."""
    n = u.shape[0]
    aa = 0.0
    for _ in range(3):
        _deformed(p, q, in_patch, weights, u)
        dv = (_six_volume(p, faces, area) - vol_q) / 6.0
        aa = _weighted_gradient(a, area, ring_start, ring, weights)
        some = limited and _at_limit(u, u_limit, held)
        dd = _direction(a, u, held, d) if some else aa
        if dd > 0.0:
            direction = d if some else a
            step = _capped(dv / dd, dd, np.sqrt(_dot(u, u)))
            for i in range(n):
                for k in range(3):
                    u[i, k] -= step * direction[i, k]
        if limited:
            _limit(u, du, u_limit, held)
        if not abs(dv) > 1e-4 * volume_scale:
            break
    _copy(u_ref, u)
    return aa, _dot(a, u)


@numba.njit(cache=True, error_model="numpy")
def _substep(u, du, a, u_ref, phi, sag, has_sag, u_limit, limited, volume, aa, a_ref,
             held, d):
    """One substep (the reference's _substep): the exact oscillator transition, the limit,
    the sums the projection needs (<a, u>, |u - u_ref|), the capped projection with
    <d, du>, the velocity's projection; one simple pass each (simple loops compile to
    the fastest code)."""
    p00, p01, p10, p11 = phi[0], phi[1], phi[2], phi[3]
    some = False
    s0 = s1 = s2 = 0.0
    t0 = t1 = t2 = 0.0
    for i in range(u.shape[0]):
        for k in range(3):
            x = u[i, k] - sag[k] if has_sag else u[i, k]
            new = p00 * x + p01 * du[i, k]
            du[i, k] = p11 * du[i, k] + p10 * x
            u[i, k] = new + sag[k] if has_sag else new
    if limited:
        some = _limit(u, du, u_limit, held)
    if not volume:
        return
    for i in range(u.shape[0]):
        s0 += a[i, 0] * u[i, 0]
        s1 += a[i, 1] * u[i, 1]
        s2 += a[i, 2] * u[i, 2]
        e0, e1, e2 = u[i, 0] - u_ref[i, 0], u[i, 1] - u_ref[i, 1], u[i, 2] - u_ref[i, 2]
        t0 += e0 * e0
        t1 += e1 * e1
        t2 += e2 * e2
    dd = _direction(a, u, held, d) if some else aa
    if not dd > 0.0:
        return
    direction = d if some else a
    step = _capped(((s0 + s1 + s2) - a_ref) / dd, dd, np.sqrt(t0 + t1 + t2))
    s0 = s1 = s2 = 0.0
    for i in range(u.shape[0]):
        for k in range(3):
            u[i, k] -= step * direction[i, k]
        s0 += direction[i, 0] * du[i, 0]
        s1 += direction[i, 1] * du[i, 1]
        s2 += direction[i, 2] * du[i, 2]
    along = (s0 + s1 + s2) / dd
    for i in range(u.shape[0]):
        for k in range(3):
            du[i, k] -= along * direction[i, k]


@numba.njit(cache=True, error_model="numpy")
def advance(u, du, u_ref, a, g_prev, s_prev, flags, goal, take, patch, faces, ring_start,
            ring, in_patch, phi, substeps, weights, u_limit, sag, fps, volume_scale, out):
    """Advance the jiggle over a chunk of frames, in place on the state (u, du, u_ref, a,
    g_prev, s_prev: (R, 3) float64; flags (2,): [start frame seen, goal velocity known]).

    goal (C, V, 3) float32 or float64: the mesh's goal points per frame; take (R,): the
    region's vertices in the mesh; patch (P,): the volume patch's vertices in the mesh
    (empty: no volume preservation), faces (Fp, 3) into the patch, ring_start (R+1,) and
    ring: each region vertex's faces (ascending), in_patch (R,): the region's rows in the
    patch; phi (4,): the transition matrix, row-major; out (C, R, 3) float32 receives u.
    """
    n = u.shape[0]
    volume = patch.shape[0] > 0
    limited = False
    for i in range(n):
        limited = limited or np.isfinite(u_limit[i])
    has_sag = sag[0] != 0.0 or sag[1] != 0.0 or sag[2] != 0.0
    q = np.empty((patch.shape[0], 3))
    p = np.empty((patch.shape[0], 3))
    g = np.empty((n, 3))
    s = np.empty((n, 3))
    d = np.empty((n, 3))
    area = np.empty((faces.shape[0], 3))
    no_area = np.empty((0, 3))
    held = np.zeros(n, dtype=np.bool_)
    aa, a_ref = _dot(a, a), _dot(a, u_ref)
    started, have_s = flags[0] != 0.0, flags[1] != 0.0
    for f in range(goal.shape[0]):
        frame = goal[f]
        for j in range(patch.shape[0]):
            for k in range(3):
                q[j, k] = frame[patch[j], k]
        for i in range(n):
            for k in range(3):
                g[i, k] = frame[take[i], k]
        vol_q = _six_volume(q, faces, no_area) if volume else 0.0
        if not started:
            started = True
            if volume:
                aa, a_ref = _exact(u, du, a, u_ref, q, p, faces, ring_start, ring, in_patch,
                                   weights, u_limit, limited, volume_scale, held, d, area,
                                   vol_q)
        else:
            for i in range(n):
                for k in range(3):
                    s[i, k] = (g[i, k] - g_prev[i, k]) * fps
                    if have_s:
                        du[i, k] -= s[i, k]
                        du[i, k] += s_prev[i, k]
            have_s = True
            for _ in range(substeps):
                _substep(u, du, a, u_ref, phi, sag, has_sag, u_limit, limited, volume, aa,
                         a_ref, held, d)
            if volume:
                aa, a_ref = _exact(u, du, a, u_ref, q, p, faces, ring_start, ring, in_patch,
                                   weights, u_limit, limited, volume_scale, held, d, area,
                                   vol_q)
            _copy(s_prev, s)
        for i in range(n):
            for k in range(3):
                out[f, i, k] = u[i, k]
        _copy(g_prev, g)
    flags[0] = 1.0 if started else 0.0
    flags[1] = 1.0 if have_s else 0.0
