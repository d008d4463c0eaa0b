"""Rotation keys for the animation importers (BVH, glTF clips): a file's local
rotations -> a node's rotate channels, in the node's rotate order.

Shared by rigc.io.bvh and rigc.io.gltf_import, so neither imports the other.
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler


def euler_keys(mats: np.ndarray, order: str) -> np.ndarray:
    """(K,3,3) rotations -> (K,3) degrees, each key's solution nearest the previous key's.

    Sequential by nature (a key's choice depends on the one before), over
    keys only: this is file conversion, not evaluation.
    """
    out = np.zeros((len(mats), 3))
    hint = np.zeros(3)
    for k, m in enumerate(mats):
        hint = matrix_to_euler(m, order, hint=hint)
        out[k] = hint
    return np.degrees(out)


def node_rotation(node, vec: str) -> np.ndarray:
    """(3,3) rotation of a declared node's static jointOrient or rotateAxis (identity if
    the node has no such channels): what an importer divides out of a file's local
    rotation to get the node's own rotate channels."""
    names = {"jointOrient": ("jointOrientX", "jointOrientY", "jointOrientZ"),
             "rotateAxis": ("rotateAxisX", "rotateAxisY", "rotateAxisZ")}[vec]
    if names[0] not in node.attrs:
        return np.eye(3)
    return euler_to_matrix(np.radians([node.attrs[a].default for a in names]), "xyz")
