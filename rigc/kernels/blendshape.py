"""Blend shapes: weighted sums of sparse bind-space deltas, shape by shape over a batch.

A *shape* is one sparse delta field (a target, or one inbetween of a
target). A target with shapes at weights w_1 < ... < w_n (one of them is
usually 1.0) contributes, at weight w, the piecewise-linear interpolation
through (0, 0) and (w_i, shape_i), extrapolated past both ends by the end
segments, as Maya does; a plain target (one shape at 1.0) contributes w·delta
for any w. So every frame's deltas are coeffs (F, S) @ deltas (S, 3V): a
sum of S scaled sparse fields, added shape by shape for the whole batch.
"""

from __future__ import annotations

import numpy as np


def inbetween_coefficients(weight: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Coefficients (F, n) of n shapes at increasing, non-zero `knots` for
    weights (F,): hat functions on the knots plus 0 (the base), linear beyond."""
    weight = np.asarray(weight, dtype=np.float64)
    zero = int(np.searchsorted(knots, 0.0))
    xs = np.insert(np.asarray(knots, dtype=np.float64), zero, 0.0)
    seg = np.clip(np.searchsorted(xs, weight, side="right") - 1, 0, len(xs) - 2)
    t = (weight - xs[seg]) / (xs[seg + 1] - xs[seg])
    basis = np.zeros(weight.shape + (len(xs),))
    rows = np.arange(len(weight))
    basis[rows, seg] = 1.0 - t
    basis[rows, seg + 1] += t
    return np.delete(basis, zero, axis=1)


def merged_shapes(index: np.ndarray, delta: np.ndarray,
                  ptr: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per shape, (vertices (n,), deltas (n, 3) float64) with repeated vertices of a shape
    summed into one entry, from shapes stored CSR-like: shape s owns index[ptr[s]:ptr[s+1]]
    (vertex numbers) and delta[...] (their (3,) deltas)."""
    index = np.asarray(index, dtype=np.int64)
    delta = np.asarray(delta, dtype=np.float64)
    shapes = []
    for a, b in zip(ptr[:-1], ptr[1:]):
        vertices, slot = np.unique(index[a:b], return_inverse=True)
        summed = np.zeros((len(vertices), 3))
        np.add.at(summed, slot, delta[a:b])
        shapes.append((vertices, summed))
    return shapes


def apply_shapes(points: np.ndarray, coeffs: np.ndarray,
                 shapes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """points (F|1, V, 3) + sum_s coeffs[:, s] * shape_s -> (F, V, 3) float64, shape by
    shape in order; shapes whose coefficient is zero on every frame of the batch are
    skipped. The written-out reference of ShapeSums (which the numpy path runs): ≈ 7 ns per
    delta and frame (bench_shapes, December 24th)."""
    frames = coeffs.shape[0]
    out = np.array(np.broadcast_to(points, (frames,) + points.shape[1:]), dtype=np.float64)
    for s in np.flatnonzero(np.any(coeffs != 0.0, axis=0)):
        vertices, delta = shapes[s]
        out[:, vertices] += coeffs[:, s, None, None] * delta
    return out


class ShapeSums:
    """The numpy path's blend shapes: apply_shapes's sums as one sparse product, bit for bit.

    Why: shape by shape, each shape's vertices are gathered, added to and scattered back
    for the whole batch (apply_shapes). Here the deltas are one CSR matrix D
    (rigc.kernels.csr: scipy's product, without importing scipy.sparse) whose rows are the
    coordinates v·3 + c that some shape moves and whose columns are the shapes, a row's
    entries in shape order; `apply` starts each moved coordinate's sums from its point, as
    apply_shapes does, and scipy's loop adds coefficient × delta shape after shape, one
    rounding per product and per sum: the same operations in the same order (a shape off
    on every frame of a batch adds 0 · delta, which changes nothing but the sign of a zero
    coordinate). ≈ 2.5 ns per delta and frame against ≈ 7 (bench_shapes: 1,160 frames/s
    against 394; 50 shapes × 2,600 deltas × 55 frames: 20 ms against 170), and a frame's
    result never depends on the batch it came in, so a pose is its bake's frame.
    """

    def __init__(self, shapes: list[tuple[np.ndarray, np.ndarray]]):
        """`shapes`: merged_shapes's (vertices (n,), deltas (n, 3)) per shape."""
        from rigc.kernels.csr import Csr

        rows = np.concatenate([np.zeros(0, np.int64)] + [
            (np.asarray(v, np.int64)[:, None] * 3 + np.arange(3)).ravel() for v, _ in shapes])
        cols = np.concatenate([np.zeros(0, np.int64)] + [
            np.full(3 * len(v), s) for s, (v, _) in enumerate(shapes)])
        vals = np.concatenate([np.zeros(0)] + [np.asarray(d, np.float64).ravel()
                                               for _, d in shapes])
        order = np.lexsort((cols, rows))  # by coordinate, then shape
        self.rows, counts = np.unique(rows[order], return_counts=True)
        indptr = np.zeros(len(self.rows) + 1, dtype=np.int32)
        np.cumsum(counts, out=indptr[1:])
        self.matrix = Csr(indptr, cols[order].astype(np.int32), vals[order],
                          (len(self.rows), len(shapes)))

    def apply(self, points: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
        """points (F|1, V, 3) and coeffs (F, S) -> (F, V, 3) float64, as apply_shapes."""
        frames = coeffs.shape[0]
        out = np.array(np.broadcast_to(points, (frames,) + points.shape[1:]), dtype=np.float64)
        if len(self.rows) == 0:
            return out
        flat = out.reshape(frames, -1)
        sums = np.ascontiguousarray(flat[:, self.rows].T)  # (R, F): each starts at its point
        self.matrix.accumulate(np.ascontiguousarray(coeffs.T, dtype=np.float64), sums)
        flat[:, self.rows] = sums.T
        return out
