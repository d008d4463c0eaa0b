"""Fast blend shapes: a compiled (numba) kernel; rigc.kernels.blendshape is the reference.

Why: the reference is one sparse product, (3V × S) deltas times (S × F)
coefficients, whose (3V, F) result must then be transposed into the (F, V, 3)
layout and added to the points: three passes over a mesh-sized array, the
transposing one strided. Here each output value is written once: per vertex,
the shapes that move it (the deltas regrouped by vertex, CSR-like) are summed
with their per-frame coefficients onto the input point.

Precision: sums in float64, output float32 (the skinning kernel that reads
it computes in float32; tests compare to the reference at 1e-4). Used when
skin_fast's rule says so (bakes), never for a pose.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from rigc.kernels.skin_fast import VERTEX_BLOCK, run_split

FRAME_BLOCK = 16  # frames per pass over a vertex block


class ShapeBlender:
    """S sparse shapes of a V-vertex mesh: shape s moves vertices index[ptr[s]:ptr[s+1]]
    by delta[...] (K, 3). `apply(points (F|1,V,3), coeffs (F,S))` -> (F,V,3) float32."""

    def __init__(self, index: np.ndarray, delta: np.ndarray, ptr: np.ndarray, vertices: int):
        shape_of = np.repeat(np.arange(len(ptr) - 1), np.diff(ptr))
        order = np.argsort(np.asarray(index), kind="stable")  # by vertex, shapes in order
        self.vertices = int(vertices)
        self.shape = np.ascontiguousarray(shape_of[order], dtype=np.int32)
        self.delta = np.ascontiguousarray(np.asarray(delta, dtype=np.float64)[order])
        counts = np.bincount(np.asarray(index)[order], minlength=vertices)
        self.vptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def apply(self, points: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
        frames = max(len(points), len(coeffs))
        coeffs = np.asarray(coeffs, dtype=np.float64)
        coeffs_t = np.ascontiguousarray(np.broadcast_to(coeffs, (frames, coeffs.shape[1])).T)
        out = np.empty((frames, self.vertices, 3), np.float32)
        run_split(_kernel(), self.vertices, np.ascontiguousarray(points), coeffs_t, self.vptr,
                  self.shape, self.delta, out)
        return out


@cache
def _kernel():
    from rigc.kernels.numba_start import njit

    @njit(nogil=True, cache=True)
    def blend(points, coeffs_t, vptr, shape, delta, out, start, stop):
        """out[f, v] = points[f or 0, v] + Σ over v's shapes s of coeffs_t[s, f] · δ.

        Vertices in blocks of VERTEX_BLOCK, frames in blocks of FRAME_BLOCK within them:
        per vertex the block's frame sums run innermost over a contiguous coefficient row
        (vectorised), and the rows of `points` and `out` a block touches stay few enough
        for the cache (all frames at once, the rows of a long chunk evicted each other).
        Per value the sum runs over the vertex's shapes in order from zero, then adds the
        point: the same bits whatever the batch."""
        n_frames = out.shape[0]
        many_points = points.shape[0] > 1
        acc = np.empty((3, FRAME_BLOCK))
        for b in range(start, stop, VERTEX_BLOCK):
            e = min(stop, b + VERTEX_BLOCK)
            for f0 in range(0, n_frames, FRAME_BLOCK):
                nf = min(FRAME_BLOCK, n_frames - f0)
                for v in range(b, e):
                    acc[:] = 0.0
                    for r in range(vptr[v], vptr[v + 1]):
                        c = coeffs_t[shape[r]]
                        dx, dy, dz = delta[r, 0], delta[r, 1], delta[r, 2]
                        for i in range(nf):
                            acc[0, i] += c[f0 + i] * dx
                            acc[1, i] += c[f0 + i] * dy
                            acc[2, i] += c[f0 + i] * dz
                    for i in range(nf):
                        pf = f0 + i if many_points else 0
                        out[f0 + i, v, 0] = points[pf, v, 0] + acc[0, i]
                        out[f0 + i, v, 1] = points[pf, v, 1] + acc[1, i]
                        out[f0 + i, v, 2] = points[pf, v, 2] + acc[2, i]

    return blend
