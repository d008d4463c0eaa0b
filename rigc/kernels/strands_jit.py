"""The compiled (numba) dynamic-curves solver, imported only by rigc.kernels.strands_fast
when it runs (so numba loads only then). Module-level functions: numba's cache
(cache=True) keeps them across processes, which it does not reliably for closures.
Semantics, layout and the order of arithmetic: rigc.kernels.strands (the reference)."""

from __future__ import annotations

import numpy as np

from rigc.kernels.numba_start import load_numba, njit

numba = load_numba()  # numba without its BLAS probe's scipy import

LOCKSTEP = 16  # strands a thread advances together (their constraint solves overlap)


@njit(cache=True, error_model="numpy")
def lengths_step(p, rest_len, w, n, c, d, inv):
    """One Newton step of the lengths (the reference's _lengths and thomas) for a block of
    strands p (B, N, 3) in lock-step, in one forward pass (directions, the system's rows
    and the elimination, each row's off-diagonal formed as soon as the next direction is
    known) and one backward pass (back-substitution and the position updates, in the
    reference's order: a point's update from its own segment, then from the one before).
    Each strand's arithmetic is its own (the same bits as alone); the lock-step lets the
    strands' independent chains of divisions overlap, where one strand waits on each.
    rest_len (B, M); n (B, M, 3), c, d, inv (B, M): work arrays."""
    count, m = rest_len.shape[0], rest_len.shape[1]
    for i in range(m):
        for b in range(count):
            dx = p[b, i + 1, 0] - p[b, i, 0]
            dy = p[b, i + 1, 1] - p[b, i, 1]
            dz = p[b, i + 1, 2] - p[b, i, 2]
            ln = np.sqrt(dx * dx + dy * dy + dz * dz)
            s = 1.0 / max(ln, 1e-300)
            n[b, i, 0], n[b, i, 1], n[b, i, 2] = dx * s, dy * s, dz * s
            diag = w[i] + w[i + 1]
            rhs = rest_len[b, i] - ln
            if diag == 0.0:
                diag, rhs = 1.0, 0.0
            if i > 0:
                off = -w[i] * (n[b, i - 1, 0] * n[b, i, 0] + n[b, i - 1, 1] * n[b, i, 1]
                               + n[b, i - 1, 2] * n[b, i, 2])
                c[b, i - 1] = off * inv[b, i - 1]
                inv[b, i] = 1.0 / (diag - off * c[b, i - 1])
                d[b, i] = (rhs - off * d[b, i - 1]) * inv[b, i]
            else:
                inv[b, 0] = 1.0 / diag
                d[b, 0] = rhs * inv[b, 0]
    for i in range(m - 1, -1, -1):
        for b in range(count):
            if i < m - 1:
                d[b, i] -= c[b, i] * d[b, i + 1]
            lam = d[b, i]
            for k in range(3):
                p[b, i, k] -= w[i] * (lam * n[b, i, k])
                p[b, i + 1, k] += w[i + 1] * (lam * n[b, i, k])


@njit(cache=True, error_model="numpy")
def bend(p, rest_bend, inv_den, w, alpha, lam):
    """One XPBD Gauss-Seidel pass of the reference's _bend; rest_bend (N, 3) holds the rest
    shape's second differences and inv_den (N,) each constraint's 1 / denominator."""
    npts = len(p)
    for colour in range(3):
        for i in range(1 + colour, npts - 1, 3):
            for k in range(3):
                cc = (p[i - 1, k] - 2.0 * p[i, k] + p[i + 1, k]) - rest_bend[i, k]
                dl = (-cc - alpha * lam[i, k]) * inv_den[i]
                lam[i, k] += dl
                p[i - 1, k] += w[i - 1] * dl
                p[i, k] -= 2.0 * w[i] * dl
                p[i + 1, k] += w[i + 1] * dl


@njit(cache=True, error_model="numpy")
def push_out(p, w, cx, cy, cz, radius, i):
    dx, dy, dz = p[i, 0] - cx, p[i, 1] - cy, p[i, 2] - cz
    dist2 = dx * dx + dy * dy + dz * dz
    if dist2 >= radius * radius:  # outside (the common case): no square root
        return
    dist = np.sqrt(dist2)
    if dist < radius:
        if dist > 0:
            inv = 1.0 / max(dist, 1e-300)
            p[i, 0], p[i, 1], p[i, 2] = cx + radius * (dx * inv), cy + radius * (dy * inv), \
                cz + radius * (dz * inv)
        else:
            p[i, 0], p[i, 1], p[i, 2] = cx + radius * 0.0, cy + radius * 1.0, cz + radius * 0.0


@njit(cache=True, error_model="numpy")
def collide(p, w, centres, sphere_r, caps, capsule_r):
    for k in range(len(sphere_r)):
        for i in range(len(p)):
            if w[i] != 0.0:
                push_out(p, w, centres[k, 0], centres[k, 1], centres[k, 2], sphere_r[k], i)
    for k in range(len(capsule_r)):
        ax, ay, az = caps[k, 0, 0], caps[k, 0, 1], caps[k, 0, 2]
        bx, by, bz = caps[k, 1, 0] - ax, caps[k, 1, 1] - ay, caps[k, 1, 2] - az
        length2 = bx * bx + by * by + bz * bz
        for i in range(len(p)):
            if w[i] == 0.0:
                continue
            t = 0.0
            if length2 > 0:
                t = ((p[i, 0] - ax) * bx + (p[i, 1] - ay) * by + (p[i, 2] - az) * bz) / length2
                t = min(max(t, 0.0), 1.0)
            push_out(p, w, ax + t * bx, ay + t * by, az + t * bz, capsule_r[k], i)


@njit(cache=True, error_model="numpy")
def strand_frame(x, v, r0, r1, g, stiffness, a_h, keep_rel, keep_abs, substeps, iterations,
                 h, s0, s1, sphere_r, c0, c1, capsule_r, w, rest_len, scratch, vectors,
                 inv_den, centres, caps):
    """One frame of a block of strands (x, v, r0, r1: (B, N, 3); rest_len (B, M)), each
    through the reference's steps in its order; vectors (5, B, N, 3) and scratch (3, B, N):
    work arrays; inv_den (N,): the bending constraints' 1 / denominator."""
    count, npts = x.shape[0], x.shape[1]
    p, r, lam_b, n, rest_bend = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    c, d, inv = scratch[0], scratch[1], scratch[2]
    alpha = 1.0 / (stiffness * h * h) if stiffness > 0 else 0.0
    bending = stiffness > 0 and npts > 2
    if bending:
        for i in range(1, npts - 1):
            inv_den[i] = 1.0 / (w[i - 1] + 4.0 * w[i] + w[i + 1] + alpha)
    inv_h = 1.0 / h
    for j in range(1, substeps + 1):
        t0, t1 = (j - 1) / substeps, j / substeps
        for b in range(count):
            for i in range(npts):
                for k in range(3):
                    rp = r0[b, i, k] + t0 * (r1[b, i, k] - r0[b, i, k])
                    r[b, i, k] = r0[b, i, k] + t1 * (r1[b, i, k] - r0[b, i, k])
                    gv = (r[b, i, k] - rp) * inv_h
                    vi = v[b, i, k] + h * g[k]
                    vi = gv + keep_rel * (vi - gv)
                    vi *= keep_abs
                    pi = x[b, i, k] + h * vi
                    if a_h > 0.0:
                        pi += a_h * (r[b, i, k] - pi)
                    if w[i] == 0.0:
                        pi = r[b, i, k]
                    p[b, i, k] = pi
        if bending:
            for b in range(count):
                for i in range(npts):
                    for k in range(3):
                        lam_b[b, i, k] = 0.0
                for i in range(1, npts - 1):
                    for k in range(3):
                        rest_bend[b, i, k] = r[b, i - 1, k] - 2.0 * r[b, i, k] + r[b, i + 1, k]
        for _ in range(iterations):
            if bending:
                for b in range(count):
                    bend(p[b], rest_bend[b], inv_den, w, alpha, lam_b[b])
            lengths_step(p, rest_len, w, n, c, d, inv)
        for kk in range(s0.shape[0]):
            for q in range(3):
                centres[kk, q] = s0[kk, q] + t1 * (s1[kk, q] - s0[kk, q])
        for kk in range(c0.shape[0]):
            for e in range(2):
                for q in range(3):
                    caps[kk, e, q] = c0[kk, e, q] + t1 * (c1[kk, e, q] - c0[kk, e, q])
        for b in range(count):
            collide(p[b], w, centres, sphere_r, caps, capsule_r)
        for b in range(count):
            for i in range(npts):
                for k in range(3):
                    v[b, i, k] = (p[b, i, k] - x[b, i, k]) * inv_h
                    x[b, i, k] = p[b, i, k]


@njit(cache=True, error_model="numpy", parallel=True)
def advance(x, v, r_prev, s_all, c_all, rest, g, stiffness, a_h, keep_rel, keep_abs,
            substeps, iterations, h, sphere_r, capsule_r, w, lengths, started, out):
    """Threads take blocks of strands, each through all the chunk's frames, LOCKSTEP
    strands at a time (strand_frame): one parallel region per chunk. (A region per frame
    instead, so the rest shapes stream in order, measured 10x slower for one 8-joint tail
    on a busy machine: every region's start waits for both threads.)"""
    count, frames, npts = x.shape[0], rest.shape[0], x.shape[1]
    blocks = min(count, 64)
    for b in numba.prange(blocks):
        inv_den = np.empty(npts)
        centres = np.empty(s_all.shape[1:])
        caps = np.empty(c_all.shape[1:])
        stop = (b + 1) * count // blocks
        for lo in range(b * count // blocks, stop, LOCKSTEP):
            hi = min(lo + LOCKSTEP, stop)
            # the block's state and work rows in contiguous arrays of its own (numba
            # compiles faster code for them than for slices)
            xb, vb, r0 = x[lo:hi].copy(), v[lo:hi].copy(), r_prev[lo:hi].copy()
            r1, lb = np.empty_like(r0), lengths[lo:hi].copy()
            scratch = np.empty((3, hi - lo, npts))
            vectors = np.empty((5, hi - lo, npts, 3))
            going = started
            for f in range(frames):
                r1[:] = rest[f, lo:hi]
                if going:
                    strand_frame(xb, vb, r0, r1, g[f], stiffness[f], a_h[f], keep_rel[f],
                                 keep_abs[f], substeps[f], iterations[f], h[f], s_all[f],
                                 s_all[f + 1], sphere_r, c_all[f], c_all[f + 1], capsule_r, w,
                                 lb, scratch, vectors, inv_den, centres, caps)
                going = True
                out[f, lo:hi] = xb
                r0[:] = r1
            x[lo:hi], v[lo:hi], r_prev[lo:hi] = xb, vb, r0
