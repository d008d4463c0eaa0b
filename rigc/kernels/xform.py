"""Joint and transform matrices (Maya's convention, column vectors).

    local = T · IS · JO · R(rotateOrder) · RA · S

T translate, IS the inverse of the parent's scale (segment scale
compensation), JO joint orient (always xyz order), R the rotate channels in
the node's rotate order, RA the rotate axis (xyz order), S scale. Angles come
in degrees (spec units) and are converted here.
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.rotation import euler_to_matrix


def local_matrix(translate, rotate_deg, scale, order: str = "xyz", joint_orient_deg=None,
                 rotate_axis_deg=None, inverse_parent_scale=None) -> np.ndarray:
    """(F,3) channel arrays (F may be 1, each its own) -> (F,4,4) local matrices."""
    translate, rotate_deg, scale = np.broadcast_arrays(translate, rotate_deg, scale)
    rot = euler_to_matrix(np.radians(rotate_deg), order)
    if rotate_axis_deg is not None and np.any(rotate_axis_deg):
        rot = rot @ euler_to_matrix(np.radians(rotate_axis_deg), "xyz")
    if joint_orient_deg is not None and np.any(joint_orient_deg):
        rot = euler_to_matrix(np.radians(joint_orient_deg), "xyz") @ rot
    lin = rot * scale[..., None, :]  # R · S: scale the columns
    if inverse_parent_scale is not None:
        lin = lin / inverse_parent_scale[..., :, None]  # IS · (JO R RA S): scale the rows
    out = np.zeros(lin.shape[:-2] + (4, 4))  # a per-frame parent scale alone can set F
    out[..., :3, :3] = lin
    out[..., :3, 3] = translate
    out[..., 3, 3] = 1.0
    return out


def compose(parent_world: np.ndarray | None, local: np.ndarray) -> np.ndarray:
    """World = parentWorld · local, broadcasting the frame axis."""
    if parent_world is None:
        return local
    return np.matmul(parent_world, local)


def invert_affine(m: np.ndarray) -> np.ndarray:
    """Inverse of affine 4x4 matrices (general 3x3 part)."""
    out = np.zeros_like(m)
    lin_inv = np.linalg.inv(m[..., :3, :3])
    out[..., :3, :3] = lin_inv
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", lin_inv, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out
