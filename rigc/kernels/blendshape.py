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
    shape in order (so a frame's result does not depend on the batch it came in: a pose
    equals the bake's frame); shapes whose coefficient is zero on every frame of the batch
    are skipped. Plain numpy: no scipy.sparse, whose import (~0.2 s) cost more than a
    pose's evaluation. The price is speed on long batches (~64 ns per delta and frame
    against a sparse product's ~4 ns), so rigc.io.kernel_cost sends long bakes with many
    shapes to the compiled kernel (rigc.kernels.blendshape_fast)."""
    frames = coeffs.shape[0]
    out = np.array(np.broadcast_to(points, (frames,) + points.shape[1:]), dtype=np.float64)
    for s in np.flatnonzero(np.any(coeffs != 0.0, axis=0)):
        vertices, delta = shapes[s]
        out[:, vertices] += coeffs[:, s, None, None] * delta
    return out
