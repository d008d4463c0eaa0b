"""Rotation keys for the animation importers (BVH, glTF clips): a file's local
rotations -> a node's rotate channels, in the node's rotate order.

Shared by rigc.io.bvh and rigc.io.gltf_import, so neither imports the other.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi

from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler


def euler_keys(mats: np.ndarray, order: str) -> np.ndarray:
    """(K,3,3) rotations -> (K,3) degrees, each key's solution nearest the previous key's
    (the first key's nearest zero), as matrix_to_euler(m, order, hint=previous) key by key.

    Vectorised (a 10,000-frame clip on 200 joints is 2,000,000 keys; key by key took
    220 µs each): each key has two Euler solutions, equal modulo 2π to (a, b, c) and
    (a + π, π - b, c + π), and which is nearer the previous key depends only on which
    of the previous key's two was taken, so the choice is a two-state chain resolved
    in one pass over small integers; the 2π multiples then follow by a cumulative sum
    of whole turns (exact integers, so no rounding drifts along the clip). Near gimbal
    lock, where the solutions are a continuous family, the keys are taken one by one.
    """
    if len(mats) == 0:
        return np.zeros((0, 3))
    base = matrix_to_euler(mats, order)  # (K, 3) radians
    middle = "xyz".index(order[1])
    if np.any(np.abs(np.cos(base[:, middle])) < 1e-6):
        return _euler_keys_one_by_one(mats, order)
    other = base + np.pi
    other[:, middle] = np.pi - base[:, middle]
    sols = np.stack([base, other])  # (2, K, 3): the two solutions of each key

    def turns(x: np.ndarray) -> np.ndarray:  # the whole turns unwrap_near adds to x
        return np.round(-x / TWO_PI)

    def dist(x: np.ndarray) -> np.ndarray:  # squared distance after unwrapping
        return np.sum((x + TWO_PI * turns(x)) ** 2, axis=-1)

    first = int(dist(sols[1, 0]) < dist(sols[0, 0]))
    delta = sols[None, :, 1:] - sols[:, None, :-1]  # (previous branch, branch, K-1, 3)
    take = (dist(delta[:, 1]) < dist(delta[:, 0])).astype(np.int64).tolist()  # (2, K-1)
    branch = [first]
    for k in range(len(mats) - 1):
        branch.append(take[branch[-1]][k])
    chosen = sols[branch, np.arange(len(mats))]  # (K, 3)
    steps = turns(np.diff(chosen, axis=0, prepend=0.0))  # previous key (zero for the first)
    return np.degrees(chosen + TWO_PI * np.cumsum(steps, axis=0))


def _euler_keys_one_by_one(mats: np.ndarray, order: str) -> np.ndarray:
    """euler_keys key by key, each hinted by the previous key's angles."""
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
