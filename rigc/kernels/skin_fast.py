"""Fast linear blend skinning: a compiled (numba) kernel; rigc.kernels.skin is the reference.

Why: the reference is one scipy sparse product, but scipy's CSR kernel is
single-threaded and float64, and its (V, F·3) result is a transposed view:
making it the contiguous (F, V, 3) layout a bake writes costs more than the
product. This kernel writes (F, V, 3) directly, over both cores.

Layout (frames innermost, so the inner loop is a contiguous FMA stream the
compiler vectorises): frames are cut into blocks of `per` frames whose
skinning matrices, table[b, j, a, 3f + c] = M[b·per + f, j, c, a]
(J·48·per bytes in float32), stay in the L2 cache; per vertex and influence
k the block's per·3 outputs accumulate Σ_a q_ka · table[j_k, a, :], with
q_k = w_k·[p, 1] precomputed (the reference's sparse operator, as tables),
and are stored as out[f, v, :]. Threads (the kernels release the GIL)
take ranges of vertices. Neighbouring vertices sharing joints, as in real
meshes, keep those joints' rows in L1; a shuffled vertex order is slower
(benchmarks/bench_skin.py measures both).

Precision: float32 inside (matrices, w·[p, 1], accumulation); results are
written as `dtype` (float64 by default, as the reference). The difference to
the float64 reference is a few float32 rounding steps of the largest term,
about 2e-7 × (|M|·|p| + |t|): measured ≤ 6e-5 for points within ±100 and
translations within ±50, 4 or 8 influences (tests/test_skin_fast.py asserts
1e-4 there).

When: numba is a dependency of rigc but slow to start: importing it and
loading the cached kernels (without numba's registries: rigc.kernels.
numba_start) costs ≈ 0.2-0.3 s once per process (compiling them the first
time ever, cache=True, a few seconds more), while the numpy path
(rigc.kernels.skin_csr32) is only ≈ 2x slower per frame. A bake decides
once, end to end, with rigc.io.kernel_cost (≈ 67 M vertex-frames of LBS
break even, ≈ 0.14 M of DQ), and passes `fast=True/False` in its evaluation
(EvalContext.fast, from Program.evaluate(fast=...)); the CLI reads the
user's RIGC_FAST=1/0 once and passes it the same way. There is no
process-wide setting. Without a decision (fast None) the per-call rule
(use_fast) takes the fast path for calls of ≥ MIN_FRAMES frames and
≥ MIN_WORK vertex-frames. Single-frame calls (`rigc pose`) and small meshes
never import numba unless asked to.
"""

from __future__ import annotations

import importlib.util
from functools import cache

import numpy as np
from numpy.typing import ArrayLike

from rigc.kernels import skin_csr32
from rigc.kernels.skin_threads import run_parts, threads

MIN_FRAMES = 8
MIN_WORK = 1 << 24  # vertex-frames per call (≈ 0.3 s of reference LBS: pays for the start-up)
VERTEX_BLOCK = 256  # vertices per pass over a frame block
L2_BUDGET = 256 * 1024  # bytes of matrix table per frame block


@cache
def numba_available() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def frames_per_block(frames: int, values: int, itemsize: int = 4) -> int:
    """Frames per block: blocks of about equal length (a multiple of 8) whose table
    (`values` per frame) fits L2_BUDGET, so no block is much shorter than the rest."""
    fit = max(8, L2_BUDGET // (values * itemsize) // 8 * 8)
    blocks = -(-frames // fit)  # ceiling divisions throughout
    per = -(-frames // blocks)
    return int(-(-per // 8) * 8)


def frame_table(skin_matrices: np.ndarray, per: int, dtype=np.float32) -> np.ndarray:
    """(F, J, 4, 4) -> (blocks, J, 4, per·3): table[b, j, a, 3f + c] = M[b·per + f, j, c, a].

    Frames past F (the last block's padding) are zero.
    """
    f, j = skin_matrices.shape[:2]
    n = -(-f // per)
    padded = np.zeros((n * per, j, 3, 4), dtype)
    padded[:f] = skin_matrices[:, :, :3, :]
    return np.ascontiguousarray(padded.reshape(n, per, j, 3, 4).transpose(0, 2, 4, 1, 3)
                                ).reshape(n, j, 4, per * 3)


def evaluation_choice(fast: bool | None) -> bool | None:
    """An evaluation's kernel option as the kernels take it: None decides per call by its
    size; True uses the compiled kernels where numba is installed (the reference where
    not: an option, not a requirement); False always the reference."""
    return None if fast is None else bool(fast) and numba_available()


def use_fast(vertices: int, frames: int, fast: bool | None = None,
             min_work: int = MIN_WORK) -> bool:
    """The rule: an explicit `fast` wins (True needs numba), else the call's size decides."""
    if fast is not None:
        return fast
    return frames >= MIN_FRAMES and vertices * frames >= min_work and numba_available()


class LinearSkinner:
    """LBS of a fixed weight table: index, weight (V, K), joints J; bind points (V, 3).

    `skin(skin_matrices (F|1, J, 4, 4))` -> (F, V, 3) in `dtype`, contiguous, with
    the semantics of skin.skin_static (weights used as given, not normalised).
    `skin(m, points)` takes other bind-space points: (V, 3) or (1, V, 3), whose
    tables are cached until different points arrive, or per-frame (F, V, 3),
    as skin.skin_dynamic. `points` may be None at construction if every call
    passes them. `fast`: None chooses by the call's size (use_fast), True needs
    numba, False is the numpy path; skin(fast=) overrides it for one call. `dtype` None means
    "as computed": float32 from the compiled kernels and, for meshes of at least
    skin_csr32.FLOAT32_VERTICES vertices, from every call on the numpy path (skin_csr32,
    whose arithmetic is float32, so float64 would only double the bytes a bake moves; the
    same bits whatever the call's size, so a pose is its bake's frame); float64 on the
    numpy path for smaller meshes (skin.skin_static, skin_dynamic: exact).
    `dtype` float64 keeps the float64 reference for every mesh.
    """

    def __init__(self, index: ArrayLike, weight: ArrayLike, points: ArrayLike | None,
                 joints: int, dtype=np.float64, fast: bool | None = None):
        self.index = np.ascontiguousarray(index, dtype=np.int32)
        self.weight = np.ascontiguousarray(weight, dtype=np.float64)
        if self.index.ndim != 2 or self.index.shape != self.weight.shape:
            raise ValueError(f"index {self.index.shape} and weight {self.weight.shape} must be "
                             "the same (V, K)")
        if self.index.size and (self.index.min() < 0 or self.index.max() >= joints):
            raise ValueError(f"influence index out of range [0, {joints})")
        self.joints, self.fast = int(joints), fast
        self.dtype = None if dtype is None else np.dtype(dtype)
        self._weight32 = self.weight.astype(np.float32)
        self.points = None
        self._bound = self._operator = self._csr = self._blocked = None
        self._blocked_weights = None
        if points is not None:
            self._set_points(np.asarray(points, dtype=np.float64).reshape(-1, 3))

    @property
    def vertices(self) -> int:
        return len(self.index)

    def _set_points(self, points: np.ndarray) -> None:
        if points.shape != (self.vertices, 3):
            raise ValueError(f"points {points.shape} do not match {self.vertices} vertices")
        self.points = points.copy()
        self._bound = self._operator = self._blocked = None

    def skin(self, skin_matrices: ArrayLike, points: ArrayLike | None = None,
             out: np.ndarray | None = None, fast: bool | None = None,
             per_frame: bool = False) -> np.ndarray:
        """Skinned points (F, V, 3); `out` (F, V, 3) C-contiguous of `dtype` to reuse a buffer;
        `fast` (not None): this call's kernel choice instead of the skinner's; `per_frame`:
        (F|1, V, 3) points are the frames' own (a deformer's output), skinned as per-frame
        points even when there is one (the same bits as that frame in a longer call)."""
        fast = self.fast if fast is None else fast
        mats = np.asarray(skin_matrices, dtype=np.float64)
        if mats.ndim != 4 or mats.shape[1:] != (self.joints, 4, 4):
            raise ValueError(f"skin matrices {mats.shape}, expected (F, {self.joints}, 4, 4)")
        if points is not None:
            points = np.asarray(points)
            if points.dtype != np.float32:  # float32 (a fast blend-shape stage) stays so
                points = points.astype(np.float64, copy=False)
            if points.ndim == 3 and (points.shape[0] > 1 or per_frame):
                return self._dynamic(mats, points, out, fast)
            flat = points.reshape(-1, 3).astype(np.float64, copy=False)
            if self.points is None or not np.array_equal(self.points, flat):
                self._set_points(flat)
        if self.points is None:
            raise ValueError("no bind-space points: pass them to the constructor or to skin()")
        frames = mats.shape[0]
        if not use_fast(self.vertices, frames, fast):
            from rigc.kernels import skin

            if self._single():  # skin_csr32's float32 sums, in every call
                if self._blocked is None:
                    self._blocked = skin_csr32.BlockedOperator(self.index, self.weight,
                                                               self.joints, self.points)
                return self._blocked.skin(mats, self._output(frames, out))
            if self._operator is None:
                self._operator = skin.lbs_operator(self.index, self.weight, self.joints,
                                                   self.points)
            return self._deliver(skin.skin_static(self._operator, mats), out)
        out = self._output(frames, out)
        if self._bound is None:
            hom = np.concatenate([self.points, np.ones((self.vertices, 1))], axis=1)
            self._bound = np.ascontiguousarray(self.weight[:, :, None] * hom[:, None, :],
                                               dtype=np.float32)
        table = frame_table(mats, frames_per_block(frames, self.joints * 12))
        run_split(_kernels().lbs_static, self.vertices, self.index, self._bound, table, out)
        return out

    def _dynamic(self, mats: np.ndarray, points: np.ndarray, out, fast: bool | None) -> np.ndarray:
        frames = max(mats.shape[0], points.shape[0])
        if points.shape[0] == 1:  # per-frame points that are the same at every frame
            points = np.broadcast_to(points, (frames,) + points.shape[1:])
        if points.shape[1:] != (self.vertices, 3) or points.shape[0] != frames \
                or mats.shape[0] not in (1, frames):
            raise ValueError(f"points {points.shape} and skin matrices {mats.shape} do not "
                             f"broadcast over frames for {self.vertices} vertices")
        if not use_fast(self.vertices, frames, fast):
            from rigc.kernels import skin

            if self._single():  # skin_csr32's float32 sums, in every call
                if self._blocked_weights is None:
                    self._blocked_weights = skin_csr32.BlockedWeights(self.index, self.weight,
                                                                      self.joints)
                return self._blocked_weights.skin(mats, points, self._output(frames, out))
            if self._csr is None:
                self._csr = skin.sparse_weights(self.index, self.weight, self.joints)
            return self._deliver(skin.skin_dynamic(self._csr, mats, points), out)
        out = self._output(frames, out)
        mats = np.broadcast_to(mats, (frames,) + mats.shape[1:])
        table = frame_table(mats, frames_per_block(frames, self.joints * 12))
        run_split(_kernels().lbs_dynamic, self.vertices, self.index, self._weight32,
                  np.ascontiguousarray(points), table, out)
        return out

    def _single(self) -> bool:
        """Whether the numpy path computes in float32 (skin_csr32) for this skinner: meshes
        of at least skin_csr32.FLOAT32_VERTICES vertices with a float32 (or computed) dtype,
        in every call, so a pose and any chunk of a bake give the same bits; smaller meshes
        keep the exact float64 sums (skin.skin_static, skin_dynamic)."""
        return (_or(self.dtype, np.float32) == np.float32
                and self.vertices >= skin_csr32.FLOAT32_VERTICES)

    def _deliver(self, result: np.ndarray, out: np.ndarray | None) -> np.ndarray:
        """A numpy-path result as the fast path's: contiguous `dtype` (None: as computed), in
        `out` if given."""
        if out is None:
            return np.ascontiguousarray(result, dtype=_or(self.dtype, result.dtype))
        self._output(len(result), out, result.dtype)[...] = result
        return out

    def _output(self, frames: int, out: np.ndarray | None, computed=np.float32) -> np.ndarray:
        shape, dtype = (frames, self.vertices, 3), _or(self.dtype, computed)
        if out is None:
            return np.empty(shape, dtype)
        if out.shape != shape or out.dtype != dtype or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous {shape} {dtype}")
        return out


def _or(dtype: np.dtype | None, default) -> np.dtype:
    """`dtype`, or `default` if None (a dtype's truth value is its field count: never `or`)."""
    return np.dtype(default) if dtype is None else dtype


def run_split(kernel, count: int, *args) -> None:
    """kernel(*args, start, stop) over ranges of [0, count) vertices, on all cores (kernels
    release the GIL): ranges of at least VERTEX_BLOCK vertices."""
    run_parts(kernel, count, *args, parts=1 if count < 2 * VERTEX_BLOCK
              else min(4 * threads(), count // VERTEX_BLOCK))


@cache
def _kernels():
    """Compile (or load from numba's cache) the kernels: imports numba on first use only."""
    from types import SimpleNamespace

    from rigc.kernels.numba_start import njit

    @njit(nogil=True, cache=True, fastmath={"contract"})
    def lbs_static(index, bound, table, out, start, stop):
        """out[f, v] = Σ_k Σ_a bound[v, k, a] · M[f, j_k, :3, a] for v in [start, stop)."""
        n_influences = index.shape[1]
        n_frames = out.shape[0]
        n_blocks, _, _, width = table.shape
        per = width // 3
        acc = np.empty(width, table.dtype)
        for b in range(start, stop, VERTEX_BLOCK):
            for fb in range(n_blocks):
                m = table[fb]
                f0 = fb * per
                nf = min(per, n_frames - f0)  # the last block may be short: no padding computed
                for v in range(b, min(stop, b + VERTEX_BLOCK)):
                    acc[:] = 0.0
                    for k in range(n_influences):
                        j = index[v, k]
                        x, y, z, h = bound[v, k, 0], bound[v, k, 1], bound[v, k, 2], bound[v, k, 3]
                        for i in range(3 * nf):
                            acc[i] += (x * m[j, 0, i] + y * m[j, 1, i] + z * m[j, 2, i]
                                       + h * m[j, 3, i])
                    for f in range(nf):
                        o = out[f0 + f, v]
                        o[0], o[1], o[2] = acc[3 * f], acc[3 * f + 1], acc[3 * f + 2]

    @njit(nogil=True, cache=True, fastmath={"contract"})
    def lbs_dynamic(index, weight, points, table, out, start, stop):
        """As lbs_static with per-frame points (F, V, 3): Σ_k w_k · M[f, j_k] · [p_fv, 1]."""
        n_influences = index.shape[1]
        n_frames = out.shape[0]
        n_blocks, _, _, width = table.shape
        per = width // 3
        acc = np.empty(width, table.dtype)
        p = np.zeros((3, width), table.dtype)  # p[a, 3f + c] = points[f, v, a]
        for b in range(start, stop, VERTEX_BLOCK):
            for fb in range(n_blocks):
                m = table[fb]
                f0 = fb * per
                nf = min(per, n_frames - f0)
                for v in range(b, min(stop, b + VERTEX_BLOCK)):
                    for f in range(nf):
                        for a in range(3):
                            x = points[f0 + f, v, a]
                            p[a, 3 * f], p[a, 3 * f + 1], p[a, 3 * f + 2] = x, x, x
                    acc[:] = 0.0
                    for k in range(n_influences):
                        j = index[v, k]
                        w = weight[v, k]
                        for i in range(3 * nf):
                            acc[i] += w * (p[0, i] * m[j, 0, i] + p[1, i] * m[j, 1, i]
                                           + p[2, i] * m[j, 2, i] + m[j, 3, i])
                    for f in range(nf):
                        o = out[f0 + f, v]
                        o[0], o[1], o[2] = acc[3 * f], acc[3 * f + 1], acc[3 * f + 2]

    return SimpleNamespace(lbs_static=lbs_static, lbs_dynamic=lbs_dynamic)
