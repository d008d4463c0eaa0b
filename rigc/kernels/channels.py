"""Desired world placements -> a node's own channel values (constraints, IK).

A node's world matrix is parentWorld · T · IS · JO · R(rotateOrder) · RA · S
(rigc.kernels.xform). Drivers that know where a node should be in the world
must write channels, so they invert that chain here:

* rotation: local = P^T · world with P the parent's world 3x3 orthonormalised
  (its scale dropped; exact when the parent frame is rotation · diagonal
  scale, e.g. under segment scale compensation; with a sheared parent frame
  the nearest rotation is used), then R = JO^T · local · RA^T, decomposed in
  the rotate order on the Euler branch nearest a hint (the node's own
  channel values), so a channel that is at 400° stays near 400° (no flips);
* translation: T = inverse(parentWorld) · p (translate lives in parent space).

Angles in and out are degrees (spec units), as channels are.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler, orthonormalize
from rigc.kernels.xform import invert_affine

Array = NDArray[np.float64]


def _swap(m: Array) -> Array:
    return np.swapaxes(m, -1, -2)


def world_rotation_to_rotate_matrix(world_rot: ArrayLike, parent_world: ArrayLike | None,
                                    joint_orient_deg: ArrayLike | None = None,
                                    rotate_axis_deg: ArrayLike | None = None) -> Array:
    """(F,3,3) world rotation -> (F,3,3) matrix R(rotate channels) = JO^T · P^T · W · RA^T."""
    local = np.asarray(world_rot, dtype=np.float64)
    if parent_world is not None:
        p = orthonormalize(np.asarray(parent_world, dtype=np.float64)[..., :3, :3])
        local = _swap(p) @ local
    if joint_orient_deg is not None and np.any(joint_orient_deg):
        local = _swap(euler_to_matrix(np.radians(joint_orient_deg), "xyz")) @ local
    if rotate_axis_deg is not None and np.any(rotate_axis_deg):
        local = local @ _swap(euler_to_matrix(np.radians(rotate_axis_deg), "xyz"))
    return local


def world_rotation_to_channels(world_rot: ArrayLike, parent_world: ArrayLike | None,
                               joint_orient_deg: ArrayLike | None, rotate_order: str,
                               rotate_axis_deg: ArrayLike | None = None,
                               hint_deg: ArrayLike | None = None) -> Array:
    """Rotate channels (F,3) in degrees that give the node the world rotation `world_rot`.

    world_rot (F,3,3) is a rotation; parent_world (F,4,4) or None (a root);
    joint_orient_deg / rotate_axis_deg (3,) or (F,3) or None; hint_deg (F,3)
    selects the Euler branch (see rotation.matrix_to_euler; gimbal lock splits
    the free angle nearest the hint). Any F may be 1 and broadcasts.
    """
    r = world_rotation_to_rotate_matrix(world_rot, parent_world, joint_orient_deg, rotate_axis_deg)
    hint = None if hint_deg is None else np.radians(np.asarray(hint_deg, dtype=np.float64))
    return np.degrees(matrix_to_euler(r, rotate_order, hint=hint))


def world_translation_to_channels(world_pos: ArrayLike, parent_world: ArrayLike | None) -> Array:
    """Translate channels (F,3) that put the node's origin at world_pos (F,3): inverse(parent) · p.

    A (near-)singular parent matrix (a zero scale: |det| < 1e-12 · |A|^3) has
    no usable inverse; then only its translation is removed, so the result
    stays finite.
    """
    p = np.asarray(world_pos, dtype=np.float64)
    if parent_world is None:
        return p.copy()
    parent = np.asarray(parent_world, dtype=np.float64)
    linear = parent[..., :3, :3]
    size = np.max(np.abs(linear), axis=(-2, -1))
    ok = np.abs(np.linalg.det(linear)) > 1e-12 * size ** 3
    safe = np.where(ok[..., None, None], parent, np.eye(4))
    inv = invert_affine(safe)
    local = np.einsum("...ij,...j->...i", inv[..., :3, :3], p) + inv[..., :3, 3]
    return np.where(ok[..., None], local, p - parent[..., :3, 3])
