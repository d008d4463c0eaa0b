"""Linear blend skinning on the numpy path: the float32 sparse operator, in cache-sized
blocks written straight into the (F, V, 3) output. rigc.kernels.skin is the reference.

Why: the reference's one product S @ M (S: V × 4J, M: 4J × 3F) is float64 and comes out
as (V, 3F), frames inside vertices; the (F, V, 3) array a bake writes is then a strided
copy of the whole result, which cost more than the product (1.6 of 3.3 ms per frame for
50k vertices × 4 influences, float64 → float32). Here:

- S and M are float32 (S ≈ 16 bytes of CSR per weight·coordinate, M the (4J, 3·per)
  table of a frame block: table[(j, a), 3f + c] = M[f, j, c, a]);
- frames are cut into blocks of `per` frames whose table fits TABLE_BYTES (it is read
  once per vertex row, so it must stay in L2), vertices into ROWS-row slices of S;
- each product S[rows] @ table, (ROWS, 3·per) float32 ≈ 100-400 KB, still in cache, is
  stored into out[frames, rows, :] by three 2-D copies, one per coordinate (numpy's copy
  of a (per, ROWS, 3) transposition iterates a 3-long inner axis and is ~2x slower);
- vertex ranges run on all cores (scipy's sparse product and numpy's copies release the
  GIL; skin_threads' pool).

Per-frame bind-space points (blend shapes upstream) take BlockedWeights: the weights W
(V × J) times a (J, 12·per) table gives each slice's blended matrices Σ w·M in cache, which
three multiply-adds per coordinate apply to the points (skin.skin_dynamic forms the whole
(F, V, 3, 4) float64 blend first: 18 ms of CPU per frame for 50k × 4, here 1.7).

Every call, a pose's or a short chunk's included, takes the same sparse product
(rigc.kernels.csr: scipy's C++ loop without importing scipy.sparse, so a pose pays no
0.1-0.2 s import), so how a bake is cut into chunks never shows in its bytes (scipy's
sparse kernel computes row by row, one rounding per product and per sum).

The whole bake is never transposed: every block is written once, from cache, where it
belongs. Cost (50k vertices × 4 influences, 100 joints): ≈ 1.0-1.1x the plain float32
product S @ M over all frames in wall time on 2 free cores, ≈ 1.8x its CPU time
(benchmarks/bench_skin.py, `csr32 blocked` against `csr32`).

Which meshes: LinearSkinner uses this module for meshes of at least FLOAT32_VERTICES
vertices, in every call (a pose, a bake's chunks), so that a pose is bit for bit its bake's
frame; smaller meshes — every shipped spec's — keep the exact float64 reference, where the
layout copy costs little.

Precision: scipy accumulates each output in float32 over a vertex's 4K terms: the
difference to the float64 reference is a few float32 roundings of |M|·|p| + |t|, as the
compiled kernel's (≤ 1e-4 for points within ±100 and translations within ±50; tests
assert it there). Weights are used as given, not normalised (skin.skin_static's
semantics).
"""

from __future__ import annotations

import numpy as np

FLOAT32_VERTICES = 16_384  # meshes from this size take the float32 numpy path (LinearSkinner)
ROWS = 512  # vertices per slice of S
DYNAMIC_ROWS = 256  # vertices per slice of W (per-frame points: 4x the values per vertex)
TABLE_BYTES = 192 * 1024  # float32 matrix table of one frame block (stays in L2)


def frames_per_block(frames: int, joints: int) -> int:
    """Frames per block: blocks of about equal length whose (4J, 3·per) float32 table (or
    (J, 12·per): the same size) fits TABLE_BYTES, at least 8 frames."""
    fit = max(8, TABLE_BYTES // (joints * 4 * 3 * 4))
    blocks = -(-frames // fit)
    return int(-(-frames // blocks))


def matrix_table(skin_matrices: np.ndarray) -> np.ndarray:
    """(F, J, 4, 4) -> (4J, 3F) float32: table[(j, a), 3f + c] = M[f, j, c, a]."""
    f, j = skin_matrices.shape[:2]
    return np.ascontiguousarray(skin_matrices[:, :, :3, :].transpose(1, 3, 0, 2),
                                dtype=np.float32).reshape(j * 4, f * 3)


def blend_table(skin_matrices: np.ndarray) -> np.ndarray:
    """(F, J, 4, 4) -> (J, 12F) float32: table[j, 12f + 4c + a] = M[f, j, c, a]."""
    f, j = skin_matrices.shape[:2]
    return np.ascontiguousarray(skin_matrices[:, :, :3, :].transpose(1, 0, 2, 3),
                                dtype=np.float32).reshape(j, f * 12)


def _check_out(out: np.ndarray, frames: int, vertices: int) -> None:
    if out.shape != (frames, vertices, 3) or out.dtype != np.float32 \
            or not out.flags.c_contiguous:
        raise ValueError(f"out must be C-contiguous ({frames}, {vertices}, 3) float32")


class BlockedOperator:
    """The constant LBS operator S = w·[p, 1] of fixed bind-space points (V, 3), float32, cut
    into ROWS-vertex CSR slices; `skin(skin_matrices (F, J, 4, 4), out (F, V, 3) float32)`
    fills `out` and returns it."""

    def __init__(self, index: np.ndarray, weight: np.ndarray, joints: int, points: np.ndarray):
        from rigc.kernels import skin

        operator = skin.lbs_operator(index, weight, joints, points).astype(np.float32)
        self.joints, self.vertices = int(joints), len(index)
        self.slices = [operator[a:a + ROWS] for a in range(0, self.vertices, ROWS)]

    def skin(self, skin_matrices: np.ndarray, out: np.ndarray) -> np.ndarray:
        from rigc.kernels.skin_threads import run_parts

        frames = len(skin_matrices)
        _check_out(out, frames, self.vertices)
        per = frames_per_block(frames, self.joints)
        tables = [(f0, matrix_table(skin_matrices[f0:f0 + per]))
                  for f0 in range(0, frames, per)]
        run_parts(self._rows, len(self.slices), tables, out)
        return out

    def _rows(self, tables: list[tuple[int, np.ndarray]], out: np.ndarray,
              start: int, stop: int) -> None:
        """Slices [start, stop) of S against every frame block's table."""
        for f0, table in tables:
            per = table.shape[1] // 3
            for s in range(start, stop):
                block = (self.slices[s] @ table).reshape(-1, per, 3)  # (rows, per, 3)
                target = out[f0:f0 + per, s * ROWS:s * ROWS + len(block)]
                for c in range(3):
                    target[:, :, c] = block[:, :, c].T


class BlockedWeights:
    """LBS of per-frame bind-space points: the weights W (V × J), float32, cut into
    DYNAMIC_ROWS-vertex CSR slices. `skin(skin_matrices (F|1, J, 4, 4), points (F, V, 3),
    out (F, V, 3) float32)` fills `out` with Σ_j w_vj · M[f, j] · [p_fv, 1] and returns it
    (skin.skin_dynamic's semantics).

    Per slice and frame block, W[rows] @ table is the (rows, per, 3, 4) blended matrices
    Σ w·M, in cache; each output coordinate is then three multiply-adds of (rows, per)
    planes with the points, stored transposed into out[frames, rows, c].
    """

    def __init__(self, index: np.ndarray, weight: np.ndarray, joints: int):
        from rigc.kernels import skin

        weights = skin.sparse_weights(index, weight, joints).astype(np.float32)
        self.joints, self.vertices = int(joints), len(index)
        self.slices = [weights[a:a + DYNAMIC_ROWS]
                       for a in range(0, self.vertices, DYNAMIC_ROWS)]

    def skin(self, skin_matrices: np.ndarray, points: np.ndarray, out: np.ndarray) -> np.ndarray:
        from rigc.kernels.skin_threads import run_parts

        frames = len(points)
        _check_out(out, frames, self.vertices)
        mats = np.broadcast_to(skin_matrices, (frames,) + skin_matrices.shape[1:])
        per = frames_per_block(frames, self.joints)
        tables = [(f0, blend_table(mats[f0:f0 + per])) for f0 in range(0, frames, per)]
        run_parts(self._rows, len(self.slices), tables, points, out)
        return out

    def _rows(self, tables: list[tuple[int, np.ndarray]], points: np.ndarray, out: np.ndarray,
              start: int, stop: int) -> None:
        for f0, table in tables:
            per = table.shape[1] // 12
            for s in range(start, stop):
                a = s * DYNAMIC_ROWS
                blended = (self.slices[s] @ table).reshape(-1, per, 3, 4)  # (rows, per, c, a)
                rows = len(blended)
                p = np.asarray(points[f0:f0 + per, a:a + rows], np.float32).transpose(1, 0, 2)
                target = out[f0:f0 + per, a:a + rows]
                for c in range(3):
                    m = blended[:, :, c]
                    target[:, :, c] = (m[..., 0] * p[..., 0] + m[..., 1] * p[..., 1]
                                       + m[..., 2] * p[..., 2] + m[..., 3]).T
