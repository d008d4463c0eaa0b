"""Fast dual-quaternion skinning; rigc.kernels.skin_dq is the reference (same semantics).

Two costs dominate the reference: the SVD polar decomposition of every
(frame, joint) matrix (≈ 1 ms per frame for 100 joints) and the per-vertex
blend in numpy temporaries (≈ 60-100 ms per frame for 50k × 4). Here:

- the conversion (dq_rows): a compiled loop per matrix runs Newton's
  iteration X ← (γX + X^-T/γ)/2 with Higham's scaling γ (a rotation
  converges in one step, a scaled or sheared matrix in a few), then
  quat_from_matrix's formulas, the dual part and the stretch Rᵀ·A.
  Matrices with det ≤ 0, nearly singular ones or any that do not converge
  (where the polar factor is no rotation) take the reference's SVD.
- the blend (dq_static): frames innermost, blocks of frames in L2, vertex
  ranges on all cores (rigc.kernels.skin_fast's machinery); it aligns signs
  to the pivot influence, blends real, dual and the stretched point
  Σ w·S·p (skipped when every stretch is the identity: Σ w·p = p),
  normalises and moves, writing (F, V, 3) directly.

Precision: conversion and the final normalise-rotate-translate in float64;
the blend sums in float32 by default (`precision`): measured ≤ 5e-5 from
the reference for points within ±100 and translations within ±50, sheared
joints included (tests assert 1e-4), or in float64 (≤ 1e-12, ≈ 1.4× the
time). Where an influence's real part is nearly orthogonal to the
pivot's (a relative roll near 180°, where DQS itself jumps) float32 may
pick the other sign than float64; precision=np.float64 avoids that.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import ArrayLike

from rigc.kernels import skin_fast
from rigc.kernels import skin_dq

MIN_WORK = 1 << 19  # vertex-frames per call (the reference costs ≈ 1-1.5 µs each)
_TINY = 1e-12  # as skin_dq: a blended real part shorter than this keeps the rest point
_ITERATIONS = 30  # Newton steps before a matrix is left to the SVD
_RIGID = 1e-12  # stretch this close to the identity is skipped (moves points by ≤ 3e-12·|p|)


def dq_rows(skin_matrices: np.ndarray) -> np.ndarray:
    """(F, J, 4, 4) -> (F, J, 17): real xyzw, dual xyzw, stretch row-major (float64).

    The compiled kernel converts the matrices it can (det > 0, converged);
    the rest take the reference, skin_dq.dual_quaternion_from_matrix (SVD).
    """
    flat = np.ascontiguousarray(skin_matrices, dtype=np.float64).reshape(-1, 4, 4)
    rows = np.empty((len(flat), 17))
    ok = np.empty(len(flat), np.bool_)
    skin_fast.run_split(_kernels().dq_rows, len(flat), flat, rows, ok)
    if not ok.all():
        real, dual, stretch = skin_dq.dual_quaternion_from_matrix(flat[~ok])
        rows[~ok] = np.concatenate([real, dual, stretch.reshape(-1, 9)], axis=1)
    return rows.reshape(skin_matrices.shape[:2] + (17,))


def dq_table(rows: np.ndarray, per: int, dtype=np.float32) -> np.ndarray:
    """(F, J, 17) -> (blocks, J, 17, per), frames last; frames past F are zero."""
    f, j = rows.shape[:2]
    n = -(-f // per)
    padded = np.zeros((n * per, j, 17), dtype)
    padded[:f] = rows
    return np.ascontiguousarray(padded.reshape(n, per, j, 17).transpose(0, 2, 3, 1))


class DualQuaternionSkinner:
    """DQS of a fixed weight table index, weight (V, K) over J joints; rest points (V, 3).

    `skin(skin_matrices (F|1, J, 4, 4))` -> (F, V, 3) in `dtype`, contiguous,
    as skin_dq.skin_dual_quaternion (weights normalised per vertex; a vertex
    whose weights sum to zero, or whose blended real part vanishes, keeps its
    rest point). `skin(m, points)` takes other rest points: (V, 3) or
    (1, V, 3), cached until different points arrive, or per-frame (F, V, 3),
    which the reference skins. `points` may be None at construction if
    every call passes them. `fast`: None chooses (skin_fast.use_fast with
    this module's MIN_WORK), True needs numba, False is the reference.
    `precision`: the blend's float type on the fast path.
    """

    def __init__(self, index: ArrayLike, weight: ArrayLike, points: ArrayLike | None,
                 joints: int, dtype=np.float64, fast: bool | None = None, precision=np.float32):
        self.index = np.ascontiguousarray(index, dtype=np.int32)
        self.weight = np.ascontiguousarray(weight, dtype=np.float64)
        if self.index.ndim != 2 or self.weight.shape != self.index.shape:
            raise ValueError(f"index {self.index.shape} and weight {self.weight.shape} must be "
                             "the same (V, K)")
        if self.index.size and (self.index.min() < 0 or self.index.max() >= joints):
            raise ValueError(f"influence index out of range [0, {joints})")
        self.joints, self.dtype, self.fast = int(joints), np.dtype(dtype), fast
        self.precision = np.dtype(precision)
        total = self.weight.sum(axis=1)
        self._normal = self.weight / np.where(total == 0.0, 1.0, total)[:, None]
        self._normal[total == 0.0] = 0.0  # kept at rest: nothing blended
        pick = np.argmax(self._normal, axis=1) if self.index.size else np.zeros(0, int)
        self._pivot = np.ascontiguousarray(self.index[np.arange(len(self.index)), pick])
        self._weight = self._normal.astype(self.precision)
        self.points = self._moved = None
        if points is not None:
            self._set_points(np.asarray(points, dtype=np.float64).reshape(-1, 3))

    def _set_points(self, points: np.ndarray) -> None:
        if points.shape != (len(self.index), 3):
            raise ValueError(f"points {points.shape} do not match {len(self.index)} vertices")
        self.points = points.copy()
        self._moved = np.ascontiguousarray(self._normal[:, :, None] * points[:, None, :],
                                           dtype=self.precision)

    def skin(self, skin_matrices: ArrayLike, points: ArrayLike | None = None,
             out: np.ndarray | None = None) -> np.ndarray:
        """Skinned points (F, V, 3); `out` (F, V, 3) C-contiguous of `dtype` to reuse a buffer."""
        mats = np.asarray(skin_matrices, dtype=np.float64)
        if mats.ndim != 4 or mats.shape[1:] != (self.joints, 4, 4):
            raise ValueError(f"skin matrices {mats.shape}, expected (F, {self.joints}, 4, 4)")
        per_frame = points is not None and np.ndim(points) == 3 and len(points) > 1
        if not per_frame:
            if points is not None:
                flat = np.asarray(points, dtype=np.float64).reshape(-1, 3)
                if self.points is None or not np.array_equal(self.points, flat):
                    self._set_points(flat)
            if self.points is None:
                raise ValueError("no rest points: pass them to the constructor or to skin()")
        rest = np.asarray(points, dtype=np.float64) if per_frame else self.points
        frames, vertices = max(len(mats), len(rest) if per_frame else 1), len(self.index)
        shape = (frames, vertices, 3)
        if out is not None and (out.shape != shape or out.dtype != self.dtype
                                or not out.flags.c_contiguous):
            raise ValueError(f"out must be C-contiguous {shape} {self.dtype}")
        if per_frame or not skin_fast.use_fast(vertices, frames, self.fast, MIN_WORK):
            result = skin_dq.skin_dual_quaternion(mats, rest, self.index, self.weight)
            if out is None:
                return np.ascontiguousarray(result, dtype=self.dtype)
            out[...] = result
            return out
        out = np.empty(shape, self.dtype) if out is None else out
        per = skin_fast.frames_per_block(frames, self.joints * 17, self.precision.itemsize)
        rows = dq_rows(mats)
        rigid = bool(np.abs(rows[..., 8:] - np.eye(3).ravel()).max(initial=0.0) <= _RIGID)
        table = dq_table(rows, per, self.precision)
        skin_fast.run_split(_kernels().dq_static, vertices, self.index, self._weight,
                            self._pivot, self._moved, self.points, table, rigid, out)
        return out


@cache
def _kernels():
    """Compile (or load from numba's cache) the kernel: imports numba on first use only."""
    from types import SimpleNamespace

    import numba as nb

    @nb.njit(nogil=True, cache=True, fastmath={"contract"})
    def dq_static(index, weight, pivot, moved, rest, table, rigid, out, start, stop):
        """Blend table rows for vertices [start, stop): see skin_dq.skin_from_dual_quaternions.

        Short loops over the frames of a block, each storing one row, so that
        the compiler vectorises them (one loop storing many rows it does not).
        `rigid`: every stretch is the identity, so Σ w·S·p is the rest point.
        """
        n_influences = index.shape[1]
        n_frames = out.shape[0]
        n_blocks, _, _, per = table.shape
        acc = np.empty((11, per), table.dtype)  # real xyzw, dual xyzw, Σ w·S·p
        signed = np.empty(per, table.dtype)
        res = np.empty((3, per))
        for b in range(start, stop, skin_fast.VERTEX_BLOCK):
            for fb in range(n_blocks):
                t = table[fb]
                f0 = fb * per
                nf = min(per, n_frames - f0)  # the last block may be short: no padding computed
                for v in range(b, min(stop, b + skin_fast.VERTEX_BLOCK)):
                    acc[:] = 0.0
                    tp = t[pivot[v]]
                    for k in range(n_influences):
                        tj = t[index[v, k]]
                        w = weight[v, k]
                        for f in range(nf):
                            d = tj[0, f] * tp[0, f] + tj[1, f] * tp[1, f] + tj[2, f] * tp[2, f] \
                                + tj[3, f] * tp[3, f]
                            signed[f] = -w if d < 0.0 else w
                        for r in range(8):
                            a, q = acc[r], tj[r]
                            for f in range(nf):
                                a[f] += signed[f] * q[f]
                        if rigid:
                            continue
                        x, y, z = moved[v, k, 0], moved[v, k, 1], moved[v, k, 2]
                        for c in range(3):
                            a, q0, q1, q2 = acc[8 + c], tj[8 + 3 * c], tj[9 + 3 * c], tj[10 + 3 * c]
                            for f in range(nf):
                                a[f] += q0[f] * x + q1[f] * y + q2[f] * z
                    px, py, pz = rest[v, 0], rest[v, 1], rest[v, 2]
                    for f in range(nf):  # in float64: the large coordinates round least
                        rx, ry = np.float64(acc[0, f]), np.float64(acc[1, f])
                        rz, rw = np.float64(acc[2, f]), np.float64(acc[3, f])
                        norm = np.sqrt(rx * rx + ry * ry + rz * rz + rw * rw)
                        keep = norm < _TINY
                        inv = 1.0 / (1.0 if keep else norm)
                        rx, ry, rz, rw = rx * inv, ry * inv, rz * inv, rw * inv
                        dx, dy = acc[4, f] * inv, acc[5, f] * inv
                        dz, dw = acc[6, f] * inv, acc[7, f] * inv
                        if rigid:
                            sx, sy, sz = px, py, pz
                        else:
                            sx, sy = np.float64(acc[8, f]), np.float64(acc[9, f])
                            sz = np.float64(acc[10, f])
                        # rotate s by r: u = 2 r×s, s + w·u + r×u;
                        # translate by 2·vec(d ⊗ r*) = 2(w_r·d − w_d·r + r×d)
                        ux, uy = 2.0 * (ry * sz - rz * sy), 2.0 * (rz * sx - rx * sz)
                        uz = 2.0 * (rx * sy - ry * sx)
                        mx = sx + rw * ux + (ry * uz - rz * uy) \
                            + 2.0 * (rw * dx - dw * rx + (ry * dz - rz * dy))
                        my = sy + rw * uy + (rz * ux - rx * uz) \
                            + 2.0 * (rw * dy - dw * ry + (rz * dx - rx * dz))
                        mz = sz + rw * uz + (rx * uy - ry * ux) \
                            + 2.0 * (rw * dz - dw * rz + (rx * dy - ry * dx))
                        res[0, f] = px if keep else mx
                        res[1, f] = py if keep else my
                        res[2, f] = pz if keep else mz
                    for f in range(nf):
                        o = out[f0 + f, v]
                        o[0], o[1], o[2] = res[0, f], res[1, f], res[2, f]

    @nb.njit(nogil=True, cache=True)
    def dq_rows(mats, rows, ok, start, stop):
        """Per matrix: polar rotation (scaled Newton), quat_from_matrix, dual, stretch; ok[n]."""
        x = np.empty((3, 3))
        nxt = np.empty((3, 3))
        for n in range(start, stop):
            a = mats[n]
            x[:] = a[:3, :3]
            ok[n] = False
            det = 0.0
            for step in range(_ITERATIONS + 1):
                c00 = x[1, 1] * x[2, 2] - x[1, 2] * x[2, 1]
                c01 = x[1, 2] * x[2, 0] - x[1, 0] * x[2, 2]
                c02 = x[1, 0] * x[2, 1] - x[1, 1] * x[2, 0]
                c10 = x[2, 1] * x[0, 2] - x[2, 2] * x[0, 1]
                c11 = x[2, 2] * x[0, 0] - x[2, 0] * x[0, 2]
                c12 = x[2, 0] * x[0, 1] - x[2, 1] * x[0, 0]
                c20 = x[0, 1] * x[1, 2] - x[0, 2] * x[1, 1]
                c21 = x[0, 2] * x[1, 0] - x[0, 0] * x[1, 2]
                c22 = x[0, 0] * x[1, 1] - x[0, 1] * x[1, 0]
                det = x[0, 0] * c00 + x[0, 1] * c01 + x[0, 2] * c02
                size = 0.0
                for r in range(3):
                    for c in range(3):
                        size += x[r, c] * x[r, c]
                if step == 0 and not det > 1e-9 * (size / 3.0) ** 1.5:
                    break
                if step == _ITERATIONS:
                    break
                cof = (c00, c01, c02, c10, c11, c12, c20, c21, c22)
                inv_size = 0.0
                for i in range(9):
                    inv_size += cof[i] * cof[i]
                gamma = np.sqrt(np.sqrt(inv_size / (det * det) / size))
                change = 0.0
                for i in range(9):
                    r, c = i // 3, i % 3
                    nxt[r, c] = 0.5 * (gamma * x[r, c] + cof[i] / det / gamma)
                    change = max(change, abs(nxt[r, c] - x[r, c]))
                x[:] = nxt
                if change <= 1e-13:
                    ok[n] = True
                    break
            if not ok[n]:
                continue
            m00, m11, m22 = x[0, 0], x[1, 1], x[2, 2]
            trace = m00 + m11 + m22
            sx, sy, sz = x[2, 1] - x[1, 2], x[0, 2] - x[2, 0], x[1, 0] - x[0, 1]
            pxy, pxz, pyz = x[0, 1] + x[1, 0], x[0, 2] + x[2, 0], x[1, 2] + x[2, 1]
            if trace >= m00 and trace >= m11 and trace >= m22:
                q = (sx, sy, sz, 1.0 + trace)
            elif m00 >= m11 and m00 >= m22:
                q = (1.0 + m00 - m11 - m22, pxy, pxz, sx)
            elif m11 >= m22:
                q = (pxy, 1.0 - m00 + m11 - m22, pyz, sy)
            else:
                q = (pxz, pyz, 1.0 - m00 - m11 + m22, sz)
            norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            sign = -1.0 if q[3] < 0.0 else 1.0
            qx, qy = sign * q[0] / norm, sign * q[1] / norm
            qz, qw = sign * q[2] / norm, sign * q[3] / norm
            row = rows[n]
            row[0], row[1], row[2], row[3] = qx, qy, qz, qw
            tx, ty, tz = a[0, 3], a[1, 3], a[2, 3]
            # dual = ½ (t, 0) ⊗ q
            row[4] = 0.5 * (tx * qw + ty * qz - tz * qy)
            row[5] = 0.5 * (ty * qw + tz * qx - tx * qz)
            row[6] = 0.5 * (tz * qw + tx * qy - ty * qx)
            row[7] = -0.5 * (tx * qx + ty * qy + tz * qz)
            for r in range(3):  # stretch = Rᵀ A
                for c in range(3):
                    row[8 + 3 * r + c] = x[0, r] * a[0, c] + x[1, r] * a[1, c] + x[2, r] * a[2, c]

    return SimpleNamespace(dq_static=dq_static, dq_rows=dq_rows)
