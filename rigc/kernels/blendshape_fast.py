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
        coeffs_t = np.ascontiguousarray(np.asarray(coeffs, dtype=np.float64).T)  # (S, F|1)
        frames = max(len(points), coeffs_t.shape[1])
        out = np.empty((frames, self.vertices, 3), np.float32)
        run_split(_kernel(), self.vertices, np.ascontiguousarray(points), coeffs_t, self.vptr,
                  self.shape, self.delta, out)
        return out


@cache
def _kernel():
    from rigc.kernels.numba_start import load_numba

    nb = load_numba()  # numba without its BLAS probe's scipy import

    @nb.njit(nogil=True, cache=True)
    def blend(points, coeffs_t, vptr, shape, delta, out, start, stop):
        """out[f, v] = points[f or 0, v] + Σ over v's shapes s of coeffs[f or 0, s] · δ.

        Per vertex the frame sums run innermost over contiguous coefficient rows
        (vectorised); each output value is stored once."""
        n_frames = out.shape[0]
        many_points, many_coeffs = points.shape[0] > 1, coeffs_t.shape[1] > 1
        ax, ay, az = np.empty(n_frames), np.empty(n_frames), np.empty(n_frames)
        for v in range(start, stop):
            ax[:] = 0.0
            ay[:] = 0.0
            az[:] = 0.0
            for r in range(vptr[v], vptr[v + 1]):
                c = coeffs_t[shape[r]]
                dx, dy, dz = delta[r, 0], delta[r, 1], delta[r, 2]
                if many_coeffs:
                    for f in range(n_frames):
                        ax[f] += c[f] * dx
                        ay[f] += c[f] * dy
                        az[f] += c[f] * dz
                else:
                    ax += c[0] * dx
                    ay += c[0] * dy
                    az += c[0] * dz
            for f in range(n_frames):
                pf = f if many_points else 0
                out[f, v, 0] = points[pf, v, 0] + ax[f]
                out[f, v, 1] = points[pf, v, 1] + ay[f]
                out[f, v, 2] = points[pf, v, 2] + az[f]

    return blend
