"""The compiled (numba) dynamic-curves solver, imported only by rigc.kernels.strands_fast
when it runs; the kernels are built by _kernels() on first use, which imports numba (so a
process that never simulates strands never imports it, and rigc's modules import numba
only inside functions, as rigc.kernels.skin_dq_fast does).
Semantics, layout and the order of arithmetic: rigc.kernels.strands (the reference)."""

from __future__ import annotations

from functools import cache
from types import SimpleNamespace

import numpy as np


def advance(*args) -> None:
    """The compiled rigc.kernels.strands advance (arguments: see _kernels' advance)."""
    _kernels().advance(*args)


@cache
def _kernels() -> SimpleNamespace:
    """Compile (or load from numba's cache) the solver's kernels."""
    import numba

    @numba.njit(cache=True, error_model="numpy")
    def lengths_step(p, rest_len, w, n, c, d, inv):
        """One Newton step of the lengths (the reference's _lengths and thomas), in one
        forward pass (directions, the system's rows and the elimination, each row's
        off-diagonal formed as soon as the next direction is known) and one backward pass
        (back-substitution and the position updates, in the reference's order: a point's
        update from its own segment, then from the one before)."""
        m = len(rest_len)
        for i in range(m):
            dx = p[i + 1, 0] - p[i, 0]
            dy = p[i + 1, 1] - p[i, 1]
            dz = p[i + 1, 2] - p[i, 2]
            ln = np.sqrt(dx * dx + dy * dy + dz * dz)
            s = 1.0 / max(ln, 1e-300)
            n[i, 0], n[i, 1], n[i, 2] = dx * s, dy * s, dz * s
            diag = w[i] + w[i + 1]
            rhs = rest_len[i] - ln
            if diag == 0.0:
                diag, rhs = 1.0, 0.0
            if i > 0:
                off = -w[i] * (n[i - 1, 0] * n[i, 0] + n[i - 1, 1] * n[i, 1]
                               + n[i - 1, 2] * n[i, 2])
                c[i - 1] = off * inv[i - 1]
                inv[i] = 1.0 / (diag - off * c[i - 1])
                d[i] = (rhs - off * d[i - 1]) * inv[i]
            else:
                inv[0] = 1.0 / diag
                d[0] = rhs * inv[0]
        for i in range(m - 1, -1, -1):
            if i < m - 1:
                d[i] -= c[i] * d[i + 1]
            lam = d[i]
            for k in range(3):
                p[i, k] -= w[i] * (lam * n[i, k])
                p[i + 1, k] += w[i + 1] * (lam * n[i, k])


    @numba.njit(cache=True, error_model="numpy")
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


    @numba.njit(cache=True, error_model="numpy")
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


    @numba.njit(cache=True, error_model="numpy")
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


    @numba.njit(cache=True, error_model="numpy")
    def strand_frame(x, v, r0, r1, g, stiffness, a_h, keep_rel, keep_abs, substeps, iterations,
                     h, s0, s1, sphere_r, c0, c1, capsule_r, w, rest_len, scratch, vectors,
                     centres, caps):
        npts = len(x)
        p, r, lam_b, n, rest_bend = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
        c, d, inv, inv_den = scratch[0], scratch[1], scratch[2], scratch[3]
        alpha = 1.0 / (stiffness * h * h) if stiffness > 0 else 0.0
        bending = stiffness > 0 and npts > 2
        if bending:
            for i in range(1, npts - 1):
                inv_den[i] = 1.0 / (w[i - 1] + 4.0 * w[i] + w[i + 1] + alpha)
        inv_h = 1.0 / h
        for j in range(1, substeps + 1):
            t0, t1 = (j - 1) / substeps, j / substeps
            for i in range(npts):
                for k in range(3):
                    rp = r0[i, k] + t0 * (r1[i, k] - r0[i, k])
                    r[i, k] = r0[i, k] + t1 * (r1[i, k] - r0[i, k])
                    gv = (r[i, k] - rp) * inv_h
                    vi = v[i, k] + h * g[k]
                    vi = gv + keep_rel * (vi - gv)
                    vi *= keep_abs
                    pi = x[i, k] + h * vi
                    if a_h > 0.0:
                        pi += a_h * (r[i, k] - pi)
                    if w[i] == 0.0:
                        pi = r[i, k]
                    p[i, k] = pi
            if bending:
                lam_b[:] = 0.0
                for i in range(1, npts - 1):
                    for k in range(3):
                        rest_bend[i, k] = r[i - 1, k] - 2.0 * r[i, k] + r[i + 1, k]
            for _ in range(iterations):
                if bending:
                    bend(p, rest_bend, inv_den, w, alpha, lam_b)
                lengths_step(p, rest_len, w, n, c, d, inv)
            for kk in range(s0.shape[0]):
                for q in range(3):
                    centres[kk, q] = s0[kk, q] + t1 * (s1[kk, q] - s0[kk, q])
            for kk in range(c0.shape[0]):
                for e in range(2):
                    for q in range(3):
                        caps[kk, e, q] = c0[kk, e, q] + t1 * (c1[kk, e, q] - c0[kk, e, q])
            collide(p, w, centres, sphere_r, caps, capsule_r)
            for i in range(npts):
                for k in range(3):
                    v[i, k] = (p[i, k] - x[i, k]) * inv_h
                    x[i, k] = p[i, k]


    @numba.njit(cache=True, error_model="numpy", parallel=True)
    def advance(x, v, r_prev, s_all, c_all, rest, g, stiffness, a_h, keep_rel, keep_abs,
                substeps, iterations, h, sphere_r, capsule_r, w, lengths, started, out):
        """Threads take blocks of strands, each strand through all the chunk's frames: one
        parallel region per chunk. (A region per frame instead, so the rest shapes stream in
        order, measured 10x slower for one 8-joint tail on a busy machine: every region's
        start waits for both threads.)"""
        count, frames, npts = x.shape[0], rest.shape[0], x.shape[1]
        blocks = min(count, 64)
        for b in numba.prange(blocks):
            scratch = np.empty((4, npts))  # per-segment / per-point work rows, reused
            vectors = np.empty((5, npts, 3))  # p, r, bending multipliers, directions, rest bend
            centres = np.empty(s_all.shape[1:])
            caps = np.empty(c_all.shape[1:])
            for s in range(b * count // blocks, (b + 1) * count // blocks):
                r0 = r_prev[s].copy()
                going = started
                for f in range(frames):
                    if going:
                        strand_frame(x[s], v[s], r0, rest[f, s], g[f], stiffness[f], a_h[f],
                                     keep_rel[f], keep_abs[f], substeps[f], iterations[f], h[f],
                                     s_all[f], s_all[f + 1], sphere_r, c_all[f], c_all[f + 1],
                                     capsule_r, w, lengths[s], scratch, vectors, centres, caps)
                    going = True
                    out[f, s] = x[s]
                    r0[:] = rest[f, s]
                r_prev[s] = r0

    return SimpleNamespace(advance=advance)
