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

from rigc.kernels.skin_fast import run_split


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
        coeffs = np.ascontiguousarray(coeffs, dtype=np.float64)
        frames = max(len(points), len(coeffs))
        out = np.empty((frames, self.vertices, 3), np.float32)
        run_split(_kernel(), self.vertices, np.ascontiguousarray(points), coeffs, self.vptr,
                  self.shape, self.delta, out)
        return out


@cache
def _kernel():
    import numba as nb

    @nb.njit(nogil=True, cache=True)
    def blend(points, coeffs, vptr, shape, delta, out, start, stop):
        """out[f, v] = points[f or 0, v] + Σ over v's shapes s of coeffs[f or 0, s] · δ."""
        n_frames = out.shape[0]
        many_points, many_coeffs = points.shape[0] > 1, coeffs.shape[0] > 1
        for v in range(start, stop):
            r0, r1 = vptr[v], vptr[v + 1]
            for f in range(n_frames):
                pf = f if many_points else 0
                cf = f if many_coeffs else 0
                x, y, z = points[pf, v, 0], points[pf, v, 1], points[pf, v, 2]
                for r in range(r0, r1):
                    c = coeffs[cf, shape[r]]
                    x += c * delta[r, 0]
                    y += c * delta[r, 1]
                    z += c * delta[r, 2]
                o = out[f, v]
                o[0], o[1], o[2] = x, y, z

    return blend
