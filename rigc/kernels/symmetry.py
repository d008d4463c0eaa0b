"""Vertex symmetry maps: which vertex of one mesh is the mirror image of which of another.

Mirroring per-vertex data (skin weights, blend-shape deltas, corrective sculpts)
from a mesh S to its mirror image T (or to the other side of one symmetric mesh,
S = T) needs, for every vertex j of T, the vertex i of S whose reflection M·s_i
is at t_j. rigc's procedural meshes in a mirrored component are rebuilt from the
mirrored joints, in their own vertex order, so the partners are found by rest
position: the nearest reflected source vertex (a k-d tree), accepted within an
absolute tolerance. Data then moves as  d_T[j] = M·d_S[partner[j]]  for
positions and directions (the plane passes through the origin, so M is linear)
and  w_T[j] = w_S[partner[j]]  for scalars.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AXIS = {"yz": 0, "xz": 1, "xy": 2}  # the coordinate a plane through the origin negates


@dataclass(frozen=True)
class Unpartnered(Exception):
    """Vertices of T with no reflected S vertex within the tolerance."""

    count: int  # how many of T's vertices have none
    total: int  # T's vertex count
    worst: float  # the largest distance from a T vertex to its nearest reflected S vertex
    vertex: int  # the T vertex at that distance


def reflect(points: np.ndarray, plane: str) -> np.ndarray:
    """(..., 3) positions or directions reflected across `plane` (through the origin)."""
    out = np.array(points, dtype=np.float64, copy=True)
    out[..., AXIS[plane]] *= -1.0
    return out


def symmetry_map(source: np.ndarray, target: np.ndarray, plane: str,
                 tolerance: float) -> np.ndarray:
    """partner (W,) int64: for each target vertex (W, 3), the source vertex (V, 3) whose
    reflection is nearest it. Raises Unpartnered when any is farther than `tolerance`,
    or when two target vertices share a partner (the map must be one to one)."""
    from scipy.spatial import cKDTree

    distance, partner = cKDTree(reflect(source, plane)).query(np.asarray(target, np.float64))
    far = distance > tolerance
    worst = int(np.argmax(distance))
    if far.any():
        raise Unpartnered(int(far.sum()), len(target), float(distance[worst]), worst)
    if len(np.unique(partner)) != len(partner):  # a shared partner leaves a vertex without one
        raise Unpartnered(len(partner) - len(np.unique(partner)), len(target),
                          float(distance[worst]), worst)
    return partner.astype(np.int64)
