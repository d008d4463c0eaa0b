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
- the signs (pair_signs): DQS flips an influence whose real part points
  away from the pivot's (the highest weight's). That depends only on the
  two joints and the frame, so it is decided once per (pivot, joint) pair
  of the mesh (a few hundred) and frame, from the float64 rows, as the
  reference decides it, instead of per vertex.
- the blend (dq_static): frames innermost, table[block, joint, component,
  frame], so a vertex's loop over a block's frames is one contiguous stream
  the compiler vectorises; vertex ranges on all cores (skin_fast.run_split).
  A vertex's influences are stored pivot first with weights divided by the
  pivot's (DQS does not depend on the blend's scale), padded with zero
  weights to a multiple of 4; slots past the fourth are summed into the
  pivot's row first, scale/shear (Σ w·S·p) into point rows. Per
  vertex-frame the loop blends 4 dual quaternions (r, d) and moves the
  point with one division and no square root:
      p' = p + 2/|r|² · (r_w·e + r⃗×e − d_w·r⃗),  e = r⃗×p + d⃗,
  which is the reference's normalise, rotate and add 2·vec(d ⊗ r*).

Cost (50k vertices × 4 influences, 100 rigid joints, 200-frame calls, 2
cores): ≈ 0.4 ms of CPU per frame with float32 output (≈ 0.25 ms wall when
both cores are free), 0.5 ms with float64; of that, the kernel's
arithmetic is ≈ 0.17 ms, storing (F, V, 3) ≈ 0.1 ms and the fresh output
array's page faults ≈ 0.1 ms (0.2 for float64; `out=` avoids them).

Precision: `precision` is the float type of the tables and of all the
blend's arithmetic; results are written as `dtype` (float64 by default;
float32 halves the bytes written). float32 errs by a few roundings of the
largest term, 2|p| + |t|: measured ≤ 7.4e-5 from the reference for the
benchmark's rig (points within ±100, translations within ±50; LBS's
float32 kernel: 6e-5), ≤ 8.3e-5 in a ±100 cube (tests assert 1.5e-4);
about 5e-7 of the largest coordinate where negative weights extrapolate.
float64: ≤ 1e-12 (tests assert 1e-9). Signs are float64 decisions either
way. fastmath is only "contract" (fused multiply-adds): reassociation
measured no faster and less precise, and without nnan/ninf the degenerate
test below stays exact.

Degenerate vertices keep their rest point, as in the reference: weights
summing to zero, or a blended real part shorter than 1e-12 × the pivot's
weight (the reference: 1e-12 with weights summing to 1). With non-negative
weights the blend is never shorter than the pivot's weight (every term is
aligned with it), so only cancelling negative weights get there. Nothing
divides by zero: finite input never gives NaN.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import ArrayLike

from rigc.kernels import skin_fast
from rigc.kernels import skin_dq

MIN_WORK = 1 << 19  # vertex-frames per call (the reference costs ≈ 1-1.5 µs each)
MAX_PER = 256  # frames per block: longer loops amortise a vertex's set-up (measured best)
GROUP = 4  # influences blended per pass: a vertex's slots are padded to a multiple
_TINY2 = 1e-24  # squared: a blended real part shorter than 1e-12 keeps the rest point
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


def frames_per_block(frames: int) -> int:
    """Frames per block: ≤ MAX_PER, blocks of about equal length (a multiple of 8)."""
    blocks = -(-frames // MAX_PER)  # ceiling divisions throughout
    per = -(-frames // blocks)
    return int(-(-per // 8) * 8)


def dq_table(rows: np.ndarray, per: int, dtype=np.float32) -> np.ndarray:
    """(F, N, C) -> (blocks, N, C, per), frames last; frames past F are zero."""
    f, n, c = rows.shape
    blocks = -(-f // per)
    padded = np.zeros((blocks * per, n, c), dtype)
    padded[:f] = rows
    return np.ascontiguousarray(padded.reshape(blocks, per, n, c).transpose(0, 2, 3, 1))


def pair_signs(rows: np.ndarray, pairs: np.ndarray, per: int, dtype=np.float32) -> np.ndarray:
    """(F, J, ≥4) rows, pairs (P, 2) joints -> (blocks, P, per): -1 where the two joints'
    real parts have a negative dot product (the reference's test), else 1; 0 past F."""
    blocks = -(-len(rows) // per)
    signs = np.zeros((blocks, len(pairs), per), dtype)
    _kernels().pair_signs(np.ascontiguousarray(rows), pairs, signs)
    return signs


def pivot_first(index: np.ndarray, weight: np.ndarray, joints: int):
    """Influence slots reordered pivot (highest weight) first, the rest in order, padded
    to a multiple of GROUP with the pivot's joint at weight 0.

    Returns index (V, S) int32, weight (V, S), pair (V, S) int32: per slot
    the row of its (pivot, joint) in pairs (P, 2), the distinct pairs.
    """
    v, k = index.shape
    pick = np.argmax(weight, axis=1) if k else np.zeros(v, np.intp)
    pivot = index[np.arange(v), pick] if k else np.zeros(v, np.int32)
    order = np.argsort(np.arange(k) != pick[:, None], axis=1, kind="stable")
    slots = -(-max(k, 1) // GROUP) * GROUP
    slot_index = np.repeat(pivot[:, None], slots, axis=1).astype(np.int32)
    slot_index[:, :k] = np.take_along_axis(index, order, axis=1)
    slot_weight = np.zeros((v, slots))
    slot_weight[:, :k] = np.take_along_axis(weight, order, axis=1)
    n = max(joints, 1)
    keys, pair = np.unique(slot_index[:, :1].astype(np.int64) * n + slot_index,
                           return_inverse=True)
    pairs = np.stack([keys // n, keys % n], axis=1)
    return slot_index, slot_weight, pair.reshape(v, slots).astype(np.int32), pairs


class DualQuaternionSkinner:
    """DQS of a fixed weight table index, weight (V, K) over J joints; rest points (V, 3).

    `skin(skin_matrices (F|1, J, 4, 4))` -> (F, V, 3) in `dtype`, contiguous,
    as skin_dq.skin_dual_quaternion (weights normalised per vertex; a vertex
    whose weights sum to zero, or whose blended real part vanishes, keeps its
    rest point). `skin(m, points)` takes other rest points: (V, 3) or
    (1, V, 3), cached until different points arrive, or per-frame (F, V, 3),
    which the reference skins. `points` may be None at construction if
    every call passes them. `fast`: None chooses (skin_fast.use_fast with
    this module's MIN_WORK), True needs numba, False is the reference; skin(fast=)
    overrides it for one call.
    `precision`: the blend's float type on the fast path (float32: ≤ 1e-4
    at coordinates of 100, float64: ≤ 1e-12).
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
        dead = total == 0.0
        normal = self.weight / np.where(dead, 1.0, total)[:, None]
        normal[dead] = 0.0  # kept at rest: nothing blended
        self._dead = np.flatnonzero(dead)
        self._slots, self._normal, self._pair, self._pairs = pivot_first(self.index, normal,
                                                                         self.joints)
        # the pivot's weight is the largest of weights summing to 1: > 0 unless dead
        self._scaled = np.ascontiguousarray(
            self._normal / np.where(dead, 1.0, self._normal[:, 0])[:, None], self.precision)
        self.points = self._rest = self._moved = None
        if points is not None:
            self._set_points(np.asarray(points, dtype=np.float64).reshape(-1, 3))

    def _set_points(self, points: np.ndarray) -> None:
        if points.shape != (len(self.index), 3):
            raise ValueError(f"points {points.shape} do not match {len(self.index)} vertices")
        self.points = points.copy()
        self._rest = points.astype(self.precision)
        self._moved = None  # w·p per slot, made when a scale/shear joint needs it

    def skin(self, skin_matrices: ArrayLike, points: ArrayLike | None = None,
             out: np.ndarray | None = None, fast: bool | None = None,
             per_frame: bool = False) -> np.ndarray:
        """Skinned points (F, V, 3); `out` (F, V, 3) C-contiguous of `dtype` to reuse a buffer;
        `fast` (not None): this call's kernel choice instead of the skinner's; `per_frame`:
        (F|1, V, 3) points are the frames' own (a deformer's output), taken by the per-frame
        path even when there is one (the same bits as that frame in a longer call)."""
        fast = self.fast if fast is None else fast
        mats = np.asarray(skin_matrices, dtype=np.float64)
        if mats.ndim != 4 or mats.shape[1:] != (self.joints, 4, 4):
            raise ValueError(f"skin matrices {mats.shape}, expected (F, {self.joints}, 4, 4)")
        per_frame = points is not None and np.ndim(points) == 3 and (len(points) > 1
                                                                     or per_frame)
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
        if per_frame or not skin_fast.use_fast(vertices, frames, fast, MIN_WORK):
            result = skin_dq.skin_dual_quaternion(mats, rest, self.index, self.weight)
            if out is None:
                return np.ascontiguousarray(result, dtype=self.dtype)
            out[...] = result
            return out
        out = np.empty(shape, self.dtype) if out is None else out
        if len(self._dead) < vertices:
            self._blend(mats, out)
        out[:, self._dead] = self.points[self._dead]
        return out

    def _blend(self, mats: np.ndarray, out: np.ndarray) -> None:
        rows = dq_rows(mats)
        rigid = bool(np.abs(rows[..., 8:] - np.eye(3).ravel()).max(initial=0.0) <= _RIGID)
        per = frames_per_block(len(rows))
        table = dq_table(rows[..., :8] if rigid else rows, per, self.precision)
        signs = pair_signs(rows, self._pairs, per, self.precision)
        if rigid:
            moved = np.empty((0, 0, 3), self.precision)  # not read
        else:
            if self._moved is None:
                self._moved = np.ascontiguousarray(
                    self._normal[:, :, None] * self.points[:, None, :], self.precision)
            moved = self._moved
        skin_fast.run_split(_kernels().dq_static, len(self.index), self._slots, self._pair,
                            self._scaled, moved, self._rest, table, signs, rigid, out)


@cache
def _kernels():
    """Compile (or load from numba's cache) the kernels: imports numba on first use only."""
    from types import SimpleNamespace

    from rigc.kernels.numba_start import njit

    @njit(nogil=True, cache=True, fastmath={"contract"})
    def dq_static(index, pair, weight, moved, rest, table, signs, rigid, out, start, stop):
        """Skin vertices [start, stop) of every frame: see the module docstring.

        index, pair, weight (V, S): pivot-first slots (weights over the
        pivot's); moved (V, S, 3) w·p, read only if not `rigid`; table
        (blocks, J, 8|17, per); signs (blocks, P, per). Only loops that store
        few rows vectorise, hence base and point are summed apart.
        """
        n_slots = index.shape[1]
        n_frames = out.shape[0]
        n_blocks, _, _, per = table.shape
        tiny2 = np.float32(_TINY2)
        one, two = np.float32(1.0), np.float32(2.0)
        base = np.empty((8, per), table.dtype)  # the pivot's row plus slots past GROUP
        signed = np.empty((GROUP, per), table.dtype)  # their weights × signs
        point = np.empty((3, per), table.dtype)  # Σ w·S·p (not rigid)
        res = np.empty((3, per), table.dtype)
        for b in range(start, stop, skin_fast.VERTEX_BLOCK):
            for fb in range(n_blocks):
                t, sg = table[fb], signs[fb]
                f0 = fb * per
                nf = min(per, n_frames - f0)  # the last block may be short: no padding computed
                for v in range(b, min(stop, b + skin_fast.VERTEX_BLOCK)):
                    q0 = t[index[v, 0]]
                    if n_slots > GROUP:
                        for c in range(8):  # row by row: a 2-d slice copy is slow
                            a, src = base[c], q0[c]
                            for f in range(nf):
                                a[f] = src[f]
                        for k in range(GROUP, n_slots, GROUP):
                            h0, h1, h2, h3 = t[index[v, k]], t[index[v, k + 1]], \
                                t[index[v, k + 2]], t[index[v, k + 3]]
                            for i in range(GROUP):
                                e, w, sw = sg[pair[v, k + i]], weight[v, k + i], signed[i]
                                for f in range(nf):
                                    sw[f] = w * e[f]
                            for c in range(8):
                                a, a0, a1, a2, a3 = base[c], h0[c], h1[c], h2[c], h3[c]
                                for f in range(nf):
                                    a[f] += signed[0, f] * a0[f] + signed[1, f] * a1[f] \
                                        + signed[2, f] * a2[f] + signed[3, f] * a3[f]
                        q0 = base
                    if not rigid:
                        for c in range(3):
                            point[c, :nf] = 0.0
                        for k in range(n_slots):
                            q = t[index[v, k]]
                            mx, my, mz = moved[v, k, 0], moved[v, k, 1], moved[v, k, 2]
                            for c in range(3):
                                a, s0, s1, s2 = point[c], q[8 + 3 * c], q[9 + 3 * c], q[10 + 3 * c]
                                for f in range(nf):
                                    a[f] += s0[f] * mx + s1[f] * my + s2[f] * mz
                    q1, q2, q3 = t[index[v, 1]], t[index[v, 2]], t[index[v, 3]]
                    g1, g2, g3 = sg[pair[v, 1]], sg[pair[v, 2]], sg[pair[v, 3]]
                    w1, w2, w3 = weight[v, 1], weight[v, 2], weight[v, 3]
                    px, py, pz = rest[v, 0], rest[v, 1], rest[v, 2]
                    for f in range(nf):
                        s1, s2, s3 = w1 * g1[f], w2 * g2[f], w3 * g3[f]
                        rx = q0[0, f] + s1 * q1[0, f] + s2 * q2[0, f] + s3 * q3[0, f]
                        ry = q0[1, f] + s1 * q1[1, f] + s2 * q2[1, f] + s3 * q3[1, f]
                        rz = q0[2, f] + s1 * q1[2, f] + s2 * q2[2, f] + s3 * q3[2, f]
                        rw = q0[3, f] + s1 * q1[3, f] + s2 * q2[3, f] + s3 * q3[3, f]
                        dx = q0[4, f] + s1 * q1[4, f] + s2 * q2[4, f] + s3 * q3[4, f]
                        dy = q0[5, f] + s1 * q1[5, f] + s2 * q2[5, f] + s3 * q3[5, f]
                        dz = q0[6, f] + s1 * q1[6, f] + s2 * q2[6, f] + s3 * q3[6, f]
                        dw = q0[7, f] + s1 * q1[7, f] + s2 * q2[7, f] + s3 * q3[7, f]
                        sx = px if rigid else point[0, f]
                        sy = py if rigid else point[1, f]
                        sz = pz if rigid else point[2, f]
                        n2 = rx * rx + ry * ry + rz * rz + rw * rw
                        keep = n2 < tiny2
                        k = two / (one if keep else n2)
                        ex = ry * sz - rz * sy + dx
                        ey = rz * sx - rx * sz + dy
                        ez = rx * sy - ry * sx + dz
                        mx = sx + k * (rw * ex + (ry * ez - rz * ey) - dw * rx)
                        my = sy + k * (rw * ey + (rz * ex - rx * ez) - dw * ry)
                        mz = sz + k * (rw * ez + (rx * ey - ry * ex) - dw * rz)
                        res[0, f], res[1, f], res[2, f] = (px, py, pz) if keep else (mx, my, mz)
                    for f in range(nf):
                        o = out[f0 + f, v]
                        o[0], o[1], o[2] = res[0, f], res[1, f], res[2, f]

    @njit(nogil=True, cache=True)
    def pair_signs(rows, pairs, signs):
        """signs[f // per, p, f % per] = ±1 by the sign of real[f, a_p] · real[f, b_p]."""
        per = signs.shape[2]
        for p in range(len(pairs)):
            a, b = pairs[p, 0], pairs[p, 1]
            for f in range(len(rows)):
                x, y = rows[f, a], rows[f, b]
                d = x[0] * y[0] + x[1] * y[1] + x[2] * y[2] + x[3] * y[3]
                signs[f // per, p, f % per] = -1.0 if d < 0.0 else 1.0

    @njit(nogil=True, cache=True)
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

    return SimpleNamespace(dq_static=dq_static, dq_rows=dq_rows, pair_signs=pair_signs)
