"""The compiled (numba) jiggle kernel, imported only by rigc.kernels.flesh.JiggleKernel when
an evaluation asks for the compiled kernels (EvalContext.fast True), so numba loads only
then. Module-level functions: numba's cache (cache=True) keeps them across processes, which
it does not reliably for closures.

Semantics and the order of each element's arithmetic: rigc.kernels.flesh (the float64
reference, JiggleKernel). The differences are only in how sums are associated: here every
sum over vertices (or faces) is taken per BLOCK of them, serially inside a block, and the
blocks' sums are added in block order; numpy's einsum and the sparse incidence product
associate pairwise. So the two agree to round-off, not bit for bit
(tests/test_jiggle_compiled.py).

Threads: each pass is a parallel loop (numba prange) over the blocks. Blocks have a fixed
size, so which thread takes a block changes no bit: the result is the same with one thread
or two (numba's thread count, numba.set_num_threads), and, since the whole state is carried
from chunk to chunk, in any chunks.

Passes per frame (2 substeps, one Newton step of the volume), each over the region's
(R, 3) float64 arrays or the patch's faces: the goal gather with the velocity kick; per
substep, the oscillator with the limit and the four sums the projection needs, then the
projection; the goal's and the deformed patch's volumes over the faces; the gradient with
its sums; the correction with the limit (and, at the frame's last Newton step, u_ref,
<a, u> and the float32 output). Every substep needs sums over the whole region before it
can go on, so each pass ends at a barrier where the threads meet.

Layout: every per-vertex array is (R, 3) float64 (the op's stored layout; the reference
works component-major (3, R), which changes no element's arithmetic); the patch points
(P, 3); faces (Fp, 3) int64 into the patch; each region vertex's faces as a ring
(ring_start (R+1,), ring: face indices, ascending: VolumePatch.incidence's CSR rows).
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.numba_start import load_numba, njit

numba = load_numba()  # without its BLAS probe; OpenMP threads that wait sleep (see there)

BLOCK = 2048  # vertices or faces per unit of work: threads take blocks, sums go by block


@njit(cache=True, error_model="numpy", inline="always")
def _blocks(n):
    """How many BLOCKs cover n items."""
    return (n + BLOCK - 1) // BLOCK


@njit(cache=True, error_model="numpy", inline="always")
def _vdot(x, y, i):
    """x_i . y_i of two (R, 3) arrays' row i (the one form every per-vertex product takes,
    so a sum recomputed from stored rows has the same bits)."""
    return x[i, 0] * y[i, 0] + x[i, 1] * y[i, 1] + x[i, 2] * y[i, 2]


@njit(cache=True, error_model="numpy", inline="always")
def _total(part, count):
    """part[0] + ... + part[count - 1], in block order."""
    s = 0.0
    for b in range(count):
        s += part[b]
    return s


@njit(cache=True, error_model="numpy", parallel=True)
def _dot(x, y, part):
    """Sum of x_i . y_i over the rows of two (R, 3) arrays, by block (part: scratch)."""
    n = x.shape[0]
    for b in numba.prange(_blocks(n)):
        s = 0.0
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            s += _vdot(x, y, i)
        part[b] = s
    return _total(part, _blocks(n))


@njit(cache=True, error_model="numpy", inline="always")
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


@njit(cache=True, error_model="numpy", inline="always")
def _direction(a, u, held, some, i):
    """Row i of the volume correction's direction: a_i, made tangent to the sphere through
    u_i where the vertex is held at its limit (it slides along it; zero where u_i = 0),
    the reference's _direction. some: whether any vertex is held (else held is not read).
    One return statement: numba compiles a tuple returned from several places into a
    loop 6x slower."""
    d0, d1, d2 = a[i, 0], a[i, 1], a[i, 2]
    if some and held[i]:
        r = np.sqrt(u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2])
        if r == 0.0:
            d0 = d1 = d2 = 0.0
        else:
            n0, n1, n2 = u[i, 0] / r, u[i, 1] / r, u[i, 2] / r
            an = d0 * n0 + d1 * n1 + d2 * n2
            d0, d1, d2 = d0 - an * n0, d1 - an * n1, d2 - an * n2
    return d0, d1, d2


@njit(cache=True, error_model="numpy", inline="always")
def _capped(step, dd, cap):
    """The reference's _correct's step, its correction's norm |step| sqrt(dd) capped."""
    size = abs(step) * np.sqrt(dd)
    return step * (cap / size) if size > cap else step


@njit(cache=True, error_model="numpy", parallel=True)
def _start_frame(frame, take, patch, q, g_prev, s_prev, du, fps, moved, kick):
    """The frame's goal: q (P, 3) <- the patch's goal points (float64); for the region,
    s = (g - g_prev) fps (moved: not the start frame), the relative velocity's kick
    du += s_prev - s (kick: s_prev known), then s_prev <- s and g_prev <- g."""
    for b in numba.prange(_blocks(patch.shape[0])):
        for j in range(b * BLOCK, min(patch.shape[0], (b + 1) * BLOCK)):
            for k in range(3):
                q[j, k] = frame[patch[j], k]
    n = take.shape[0]
    for b in numba.prange(_blocks(n)):
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            for k in range(3):
                g = np.float64(frame[take[i], k])
                if moved:
                    s = (g - g_prev[i, k]) * fps
                    if kick:
                        du[i, k] -= s
                        du[i, k] += s_prev[i, k]
                    s_prev[i, k] = s
                g_prev[i, k] = g


@njit(cache=True, error_model="numpy", inline="always")
def _face_term(x, i0, i1, i2):
    """(a . c, c) of the face (a, b, c) = x[i0], x[i1], x[i2]: c = (b - a) x (c - a), twice
    its area vector, a . c its term of 6 V. One return statement (see _direction)."""
    a0, a1, a2 = x[i0, 0], x[i0, 1], x[i0, 2]
    e10, e11, e12 = x[i1, 0] - a0, x[i1, 1] - a1, x[i1, 2] - a2
    e20, e21, e22 = x[i2, 0] - a0, x[i2, 1] - a1, x[i2, 2] - a2
    c0 = e11 * e22 - e12 * e21
    c1 = e12 * e20 - e10 * e22
    c2 = e10 * e21 - e11 * e20
    return a0 * c0 + a1 * c1 + a2 * c2, c0, c1, c2


@njit(cache=True, error_model="numpy", parallel=True)
def _six_volume(p, q, faces, area, part):
    """(6 V(p), 6 V(q)): the patch's signed volume terms sum_f a . ((b - a) x (c - a)) of
    points p (P, 3) and, in the same pass, of q (if it has rows; else 0), by block of faces;
    area (Fp, 3) receives each face's (b - a) x (c - a) of p."""
    both = q.shape[0] > 0
    count = faces.shape[0]
    for b in numba.prange(_blocks(count)):
        s = t = 0.0
        for f in range(b * BLOCK, min(count, (b + 1) * BLOCK)):
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            term, c0, c1, c2 = _face_term(p, i0, i1, i2)
            s += term
            area[f, 0], area[f, 1], area[f, 2] = c0, c1, c2
            if both:
                t += _face_term(q, i0, i1, i2)[0]
        part[b, 0], part[b, 1] = s, t
    return _total(part[:, 0], _blocks(count)), _total(part[:, 1], _blocks(count))


@njit(cache=True, error_model="numpy", parallel=True)
def _oscillate(u, du, phi, sag, has_sag, u_limit, limited, volume, a, u_ref, held, part):
    """A substep's first pass (the reference's _substep up to its sums): the exact
    oscillator transition, the limit (held <- clamped), and per block the sums the volume
    projection needs: part[b] <- (<a, u>, |u - u_ref|^2, <d, d>, <d, du>, clamped count)
    with d the direction (a, tangent at the clamped vertices)."""
    p00, p01, p10, p11 = phi[0], phi[1], phi[2], phi[3]
    n = u.shape[0]
    for b in numba.prange(_blocks(n)):
        au = ee = dd = ddu = 0.0
        count = 0
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            for k in range(3):
                x = u[i, k] - sag[k] if has_sag else u[i, k]
                new = p00 * x + p01 * du[i, k]
                du[i, k] = p11 * du[i, k] + p10 * x
                u[i, k] = new + sag[k] if has_sag else new
            h = limited and _limit_vertex(u, du, u_limit, i)
            held[i] = h
            if volume:
                count += h
                au += _vdot(a, u, i)
                e0, e1, e2 = u[i, 0] - u_ref[i, 0], u[i, 1] - u_ref[i, 1], u[i, 2] - u_ref[i, 2]
                ee += e0 * e0 + e1 * e1 + e2 * e2
                d0, d1, d2 = _direction(a, u, held, h, i)
                dd += d0 * d0 + d1 * d1 + d2 * d2
                ddu += d0 * du[i, 0] + d1 * du[i, 1] + d2 * du[i, 2]
        part[b, 0], part[b, 1], part[b, 2], part[b, 3], part[b, 4] = au, ee, dd, ddu, count


@njit(cache=True, error_model="numpy", parallel=True)
def _project(u, du, a, held, some, step, along):
    """A substep's second pass: u -= step d, du -= along d (d: the direction)."""
    n = u.shape[0]
    for b in numba.prange(_blocks(n)):
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            d0, d1, d2 = _direction(a, u, held, some, i)
            u[i, 0] -= step * d0
            u[i, 1] -= step * d1
            u[i, 2] -= step * d2
            du[i, 0] -= along * d0
            du[i, 1] -= along * d1
            du[i, 2] -= along * d2


@njit(cache=True, error_model="numpy")
def _sums(part, count, width):
    """The per-block sums part[:count, :width] added in block order, (width,)."""
    sums = np.zeros(width)
    for b in range(count):
        for k in range(width):
            sums[k] += part[b, k]
    return sums


@njit(cache=True, error_model="numpy")
def _substep(u, du, a, u_ref, phi, sag, has_sag, u_limit, limited, volume, aa, a_ref,
             held, part):
    """One substep (the reference's _substep): oscillator and limit with the sums, then the
    capped projection onto the linearised volume constraint and the velocity's."""
    _oscillate(u, du, phi, sag, has_sag, u_limit, limited, volume, a, u_ref, held, part)
    if not volume:
        return
    sums = _sums(part, _blocks(u.shape[0]), 5)
    some = sums[4] > 0
    dd = sums[2] if some else aa
    if not dd > 0.0:
        return
    step = _capped((sums[0] - a_ref) / dd, dd, np.sqrt(sums[1]))
    _project(u, du, a, held, some, step, sums[3] / dd)


@njit(cache=True, error_model="numpy", parallel=True)
def _deformed(p, q, in_patch, weights, u, full):
    """p (P, 3) <- the goal patch q with w u added at the region's rows (full: the region
    is the whole patch, in order)."""
    if not full:
        for b in numba.prange(_blocks(q.shape[0])):
            for j in range(b * BLOCK, min(q.shape[0], (b + 1) * BLOCK)):
                for k in range(3):
                    p[j, k] = q[j, k]
    n = u.shape[0]
    for b in numba.prange(_blocks(n)):
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            j = in_patch[i]
            for k in range(3):
                p[j, k] = q[j, k] + weights[i] * u[i, k]


@njit(cache=True, error_model="numpy", parallel=True)
def _gradient(a, area, ring_start, ring, weights, u, u_limit, limited, held, part):
    """a (R, 3) <- w grad V = w (sum of the region vertex's face areas, in the incidence
    matrix's order) / 6; held <- at the limit (|u| >= u_limit (1 - 1e-12)); per block
    part[b] <- (<a, a>, <d, d>, |u|^2, held count)."""
    n = a.shape[0]
    for b in numba.prange(_blocks(n)):
        aa = dd = uu = 0.0
        count = 0
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            g0 = g1 = g2 = 0.0
            for j in range(ring_start[i], ring_start[i + 1]):
                f = ring[j]
                g0 += area[f, 0]
                g1 += area[f, 1]
                g2 += area[f, 2]
            a[i, 0] = (g0 / 6.0) * weights[i]
            a[i, 1] = (g1 / 6.0) * weights[i]
            a[i, 2] = (g2 / 6.0) * weights[i]
            aa += _vdot(a, a, i)
            r2 = _vdot(u, u, i)
            uu += r2
            # within half its limit (most vertices): not at it, without the square root
            h = limited and r2 >= 0.25 * (u_limit[i] * u_limit[i]) and \
                np.sqrt(r2) >= u_limit[i] * (1.0 - 1e-12)
            held[i] = h
            count += h
            d0, d1, d2 = _direction(a, u, held, h, i)
            dd += d0 * d0 + d1 * d1 + d2 * d2
        part[b, 0], part[b, 1], part[b, 2], part[b, 3] = aa, dd, uu, count


@njit(cache=True, error_model="numpy", parallel=True)
def _settle(u, du, a, held, some, step, u_limit, limited, last, u_ref, out, part):
    """A Newton step's correction u -= step d and the hard limit; at the frame's last step
    also u_ref <- u, out (R, 3) float32 <- u, and per block part[b] <- <a, u>."""
    n = u.shape[0]
    for b in numba.prange(_blocks(n)):
        s = 0.0
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            d0, d1, d2 = _direction(a, u, held, some, i)
            u[i, 0] -= step * d0
            u[i, 1] -= step * d1
            u[i, 2] -= step * d2
            if limited:
                _limit_vertex(u, du, u_limit, i)
            if last:
                for k in range(3):
                    u_ref[i, k] = u[i, k]
                    out[i, k] = u[i, k]
                s += _vdot(a, u, i)
        part[b] = s


@njit(cache=True, error_model="numpy")
def _exact(u, du, a, u_ref, q, p, faces, ring_start, ring, in_patch, weights, u_limit,
           limited, volume_scale, held, area, out, part):
    """Remove the exact volume change (the reference's _exact) between the goal patch q and
    the deformed one; a, u_ref and out (R, 3) updated in place. Returns (<a, a>,
    <a, u_ref>). Each Newton step is a pass over the deformed patch (p), one over its faces
    (its volume and area vectors, and at the first step the goal's volume), one over the
    region for the gradient and its sums, one for the correction."""
    n = u.shape[0]
    full = n == q.shape[0]
    aa = a_ref = vol_q = 0.0
    for it in range(3):
        _deformed(p, q, in_patch, weights, u, full)
        vol_p, vq = _six_volume(p, q if it == 0 else q[:0], faces, area, part)
        vol_q = vq if it == 0 else vol_q
        dv = (vol_p - vol_q) / 6.0
        _gradient(a, area, ring_start, ring, weights, u, u_limit, limited, held, part)
        sums = _sums(part, _blocks(n), 4)
        aa = sums[0]
        some = sums[3] > 0
        dd = sums[1] if some else aa
        step = _capped(dv / dd, dd, np.sqrt(sums[2])) if dd > 0.0 else 0.0
        last = it == 2 or not abs(dv) > 1e-4 * volume_scale
        _settle(u, du, a, held, some, step, u_limit, limited, last, u_ref, out, part[:, 0])
        if last:
            a_ref = _total(part[:, 0], _blocks(n))
            break
    return aa, a_ref


@njit(cache=True, error_model="numpy", parallel=True)
def _emit(u, out):
    """out (R, 3) float32 <- u."""
    n = u.shape[0]
    for b in numba.prange(_blocks(n)):
        for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            for k in range(3):
                out[i, k] = u[i, k]


@njit(cache=True, error_model="numpy", nogil=True)
def advance(u, du, u_ref, a, g_prev, s_prev, flags, goal, take, patch, faces, ring_start,
            ring, in_patch, phi, substeps, weights, u_limit, sag, fps, volume_scale, out):
    """Advance the jiggle over a chunk of frames, in place on the state (u, du, u_ref, a,
    g_prev, s_prev: (R, 3) float64; flags (2,): [start frame seen, goal velocity known]).

    goal (C, V, 3) float32 or float64: the mesh's goal points per frame; take (R,): the
    region's vertices in the mesh; patch (P,): the volume patch's vertices in the mesh
    (empty: no volume preservation), faces (Fp, 3) into the patch, ring_start (R+1,) and
    ring: each region vertex's faces (ascending), in_patch (R,): the region's rows in the
    patch; phi (4,): the transition matrix, row-major; out (C, R, 3) float32 receives u.
    Without the GIL: the simulation cache writes the previous chunk meanwhile.
    """
    n = u.shape[0]
    volume = patch.shape[0] > 0
    limited = False
    for i in range(n):
        limited = limited or np.isfinite(u_limit[i])
    has_sag = sag[0] != 0.0 or sag[1] != 0.0 or sag[2] != 0.0
    q = np.empty((patch.shape[0], 3))
    p = np.empty((patch.shape[0], 3))
    area = np.empty((faces.shape[0], 3))
    held = np.zeros(n, dtype=np.bool_)
    part = np.zeros((max(_blocks(n), _blocks(faces.shape[0]), 1), 5))
    aa, a_ref = _dot(a, a, part[:, 0]), _dot(a, u_ref, part[:, 0])
    started, have_s = flags[0] != 0.0, flags[1] != 0.0
    for f in range(goal.shape[0]):
        _start_frame(goal[f], take, patch, q, g_prev, s_prev, du, fps, started, have_s)
        if started:
            have_s = True
            for _ in range(substeps):
                _substep(u, du, a, u_ref, phi, sag, has_sag, u_limit, limited, volume, aa,
                         a_ref, held, part)
        started = True
        if volume:
            aa, a_ref = _exact(u, du, a, u_ref, q, p, faces, ring_start, ring, in_patch,
                               weights, u_limit, limited, volume_scale, held, area, out[f],
                               part)
        else:
            _emit(u, out[f])
    flags[0] = 1.0 if started else 0.0
    flags[1] = 1.0 if have_s else 0.0
