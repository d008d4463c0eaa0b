"""Blend shapes: weighted sums of sparse bind-space deltas, one sparse product per batch.

A *shape* is one sparse delta field (a target, or one inbetween of a
target). A target with shapes at weights w_1 < ... < w_n (one of them is
usually 1.0) contributes, at weight w, the piecewise-linear interpolation
through (0, 0) and (w_i, shape_i), extrapolated past both ends by the end
segments, as Maya does; a plain target (one shape at 1.0) contributes w·delta
for any w. So every frame's deltas are coeffs (F, S) @ deltas (S, 3V): one
sparse (3V × S) product for the whole batch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy import sparse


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


def delta_matrix(index: np.ndarray, delta: np.ndarray, ptr: np.ndarray,
                 vertices: int) -> sparse.csr_matrix:
    """Sparse (3V × S) matrix of S shapes stored CSR-like: shape s owns
    index[ptr[s]:ptr[s+1]] (vertex numbers) and delta[...] (their (3,) deltas)."""
    shapes = len(ptr) - 1
    cols = np.repeat(np.arange(shapes), np.diff(ptr))
    rows = (np.asarray(index, dtype=np.int64)[:, None] * 3 + np.arange(3)).reshape(-1)
    from scipy import sparse  # lazily: ~0.2 s to import, more than a pose's evaluation

    m = sparse.coo_matrix((np.asarray(delta, dtype=np.float64).reshape(-1),
                           (rows, np.repeat(cols, 3))), shape=(3 * vertices, shapes))
    return m.tocsr()


def apply_shapes(points: np.ndarray, coeffs: np.ndarray, matrix) -> np.ndarray:
    """points (F|1, V, 3) + coeffs (F, S) @ shapes -> (F, V, 3); shapes whose
    coefficient is zero on every frame of the batch are skipped."""
    active = np.flatnonzero(np.any(coeffs != 0.0, axis=0))
    if len(active) == 0:
        return points
    if len(active) < coeffs.shape[1]:
        matrix, coeffs = matrix[:, active], coeffs[:, active]
    moved = matrix @ np.ascontiguousarray(coeffs.T)  # (3V, F)
    f = coeffs.shape[0]
    return points + moved.T.reshape(f, -1, 3)
