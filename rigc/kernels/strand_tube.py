"""Tube meshes around strands (polylines), for export, render and the viewer.

Layout: strand s, point i, side j is vertex (s * N + i) * sides + j, at
    x_i + radius * (cos(phi_j) n_i + sin(phi_j) (t_i x n_i)),  phi_j = 2 pi j / sides,
with t_i the strand's tangent at point i (central differences, one-sided at the
ends) and n_i the ring normal. The first ring's normal is the rest one carried by
the smallest rotation from the rest first tangent to the current one (so the tube
does not spin as the strand swings); each next normal is the previous one made
perpendicular to the next tangent (parallel transport, to first order in the
turn between two points). Open ends: the faces are the side quads only, two
triangles each, counter-clockwise seen from outside.
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.strands import rotation_between


def tangents(curves: np.ndarray) -> np.ndarray:
    """Unit tangents (..., N, 3) of polylines (..., N, 3)."""
    d = np.empty_like(curves)
    d[..., 1:-1, :] = curves[..., 2:, :] - curves[..., :-2, :]
    d[..., 0, :] = curves[..., 1, :] - curves[..., 0, :]
    d[..., -1, :] = curves[..., -1, :] - curves[..., -2, :]
    return _unit(d, np.array([0.0, 1.0, 0.0]))


def first_frames(rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(tangent, normal) (S, 3) of each rest strand (S, N, 3) at its first point: the
    normal is world +Z made perpendicular to the tangent (+X for a tangent along Z)."""
    t = tangents(rest)[:, 0]
    ref = np.where((np.abs(t[:, 2]) > 0.9)[:, None], np.array([1.0, 0.0, 0.0]),
                   np.array([0.0, 0.0, 1.0]))
    n = ref - np.einsum("si,si->s", ref, t)[:, None] * t
    return t, _unit(n, np.array([1.0, 0.0, 0.0]))


def carried_first_frames(curves: np.ndarray, rest_tangent: np.ndarray,
                         rest_normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first tangents (F, S, 3), normals (F, S, 3)) of strands (F, S, N, 3): the rest
    normal turned with the first tangent."""
    t = tangents(curves)[:, :, 0]
    rest_t = np.broadcast_to(rest_tangent, t.shape)
    turn = rotation_between(rest_t, t, np.broadcast_to(rest_normal, t.shape))
    return t, np.einsum("fsij,sj->fsi", turn, rest_normal)


def rings(curves: np.ndarray, first_tangent: np.ndarray, first_normal: np.ndarray,
          radius: float, sides: int) -> np.ndarray:
    """Tube vertices (F, S * N * sides, 3) of strands (F, S, N, 3); first_normal
    (F, S, 3) or (S, 3) is the ring normal at each strand's first point."""
    t = tangents(curves)
    f, s, n = curves.shape[:3]
    normals = np.empty_like(curves)
    normals[:, :, 0] = first_normal
    for i in range(1, n):
        prev = normals[:, :, i - 1]
        made = prev - np.einsum("fsi,fsi->fs", prev, t[:, :, i])[..., None] * t[:, :, i]
        normals[:, :, i] = _unit(made, prev)
    binormals = np.cross(t, normals)
    phi = 2.0 * np.pi * np.arange(sides) / sides
    offset = (np.cos(phi)[:, None] * normals[..., None, :]
              + np.sin(phi)[:, None] * binormals[..., None, :])  # (F, S, N, sides, 3)
    return (curves[..., None, :] + radius * offset).reshape(f, s * n * sides, 3)


def faces(strands: int, points: int, sides: int) -> np.ndarray:
    """(strands * (points - 1) * sides * 2, 3) int64 side triangles."""
    s, i, j = np.meshgrid(np.arange(strands), np.arange(points - 1), np.arange(sides),
                          indexing="ij")
    base = (s * points + i) * sides
    a, b = base + j, base + (j + 1) % sides
    c, d = a + sides, b + sides
    quads = np.stack([np.stack([a, b, d], -1), np.stack([a, d, c], -1)], -2)
    return quads.reshape(-1, 3).astype(np.int64)


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(length > 1e-300, v / np.maximum(length, 1e-300),
                    np.broadcast_to(fallback, v.shape))
