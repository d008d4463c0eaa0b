"""Skin-weight construction: sparse top-K tables from rules or dense maps.

A weight table is (index (V,K) int64, weight (V,K) float64): for each vertex
its K strongest influences (index into the influence list), rows summing to 1.
"""

from __future__ import annotations

import numpy as np


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point (V,3) to segment a-b; a point if a == b."""
    ab = b - a
    denom = float(ab @ ab)
    if denom == 0.0:
        return np.linalg.norm(points - a, axis=1)
    t = np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def auto_weights(points: np.ndarray, segments: list[tuple[np.ndarray, np.ndarray]],
                 power: float = 4.0) -> np.ndarray:
    """Dense (V,J) inverse-distance weights to each influence's bone segment.

    w = 1 / d^power, normalised: smooth between neighbouring bones and
    nearly rigid close to a single bone. d is floored at 1e-9 of the mesh's
    size so a vertex on a bone gets (almost) all of its weight.
    """
    size = float(np.ptp(points, axis=0).max()) or 1.0
    dist = np.stack([point_segment_distance(points, a, b) for a, b in segments], axis=1)
    dist = np.maximum(dist, 1e-9 * size)
    # scale before the power so large scenes don't underflow
    w = (dist.min(axis=1, keepdims=True) / dist) ** power
    return w / w.sum(axis=1, keepdims=True)


def chain_weights(points: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """Dense (V,N) weights falling off linearly between consecutive chain joints.

    Each point is projected onto the nearest segment of the rest polyline
    `chain` (N,3); on segment i at fraction t it gets (1-t) on joint i and t
    on joint i+1: two influences per point, the classic twist-chain weighting.
    Points beyond the ends go fully to the end joint.
    """
    n = len(chain)
    best_d = np.full(len(points), np.inf)
    out = np.zeros((len(points), n))
    for i in range(n - 1):
        a, b = chain[i], chain[i + 1]
        ab = b - a
        t = np.clip((points - a) @ ab / float(ab @ ab), 0.0, 1.0)
        d = np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
        closer = d < best_d - 1e-12
        best_d = np.where(closer, d, best_d)
        out[closer] = 0.0
        out[closer, i] = 1.0 - t[closer]
        out[closer, i + 1] = t[closer]
    return out


def chain_weights_columns(points: np.ndarray, chain: np.ndarray, columns: list[int],
                          count: int) -> np.ndarray:
    """chain_weights as dense (V, count) influence columns: chain joint i -> columns[i]."""
    dense = np.zeros((len(points), count))
    dense[:, columns] = chain_weights(points, chain)
    return dense


def top_k(dense: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep each row's k largest weights and renormalise (rows must have weight)."""
    k = min(k, dense.shape[1])
    idx = np.argsort(-dense, axis=1, kind="stable")[:, :k]
    w = np.take_along_axis(dense, idx, axis=1)
    total = w.sum(axis=1, keepdims=True)
    w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
    return idx.astype(np.int64), w
