"""Linear blend skinning against closed forms."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import spec
from rigc.kernels.procedural import grid


def test_single_influence_is_the_rigid_transform(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a, translate: [1, 2, 3], rotate: [10, 20, 30]}
        meshes:
          - {name: m, grid: {size: [4, 2], divisions: [3, 2], center: [1, 2, 3]}}
        deformers:
          - {type: skinCluster, mesh: m, influences: [a], weights: {a: 1.0}}
        """)
    rest = grid((4, 2), (3, 2), "xz", (1, 2, 3)).vertices
    out = p.evaluate([1], {"a.rotateY": 75, "a.translateX": -2}).meshes["m"][0]
    bind = np.eye(4)
    bind[:3, :3] = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    bind[:3, 3] = [1, 2, 3]
    pose = bind.copy()
    pose[:3, :3] = Rotation.from_euler("xyz", [10, 75, 30], degrees=True).as_matrix()
    pose[:3, 3] = [-2, 2, 3]
    hom = np.c_[rest, np.ones(len(rest))]
    expected = (pose @ np.linalg.inv(bind) @ hom.T).T[:, :3]
    np.testing.assert_allclose(out, expected, atol=1e-10)


@pytest.mark.parametrize("theta", [10.0, 45.0, 90.0, 135.0])
def test_half_half_between_opposite_rolls_shrinks_by_cos(tmp_path, theta):
    """R(+θ)p/2 + R(−θ)p/2 about X = (x, r cos θ, 0) for p = (x, r, 0)."""
    p = spec(tmp_path, """
        joints:
          - {name: a}
          - {name: b}
        meshes:
          - {name: m, grid: {size: [2, 2], divisions: [1, 1], plane: xy, center: [3, 1, 0]}}
        deformers:
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {a: 0.5, b: 0.5}}
        """)
    rest = grid((2, 2), (1, 1), "xy", (3, 1, 0)).vertices
    out = p.evaluate([1], {"a.rotateX": theta, "b.rotateX": -theta}).meshes["m"][0]
    c = np.cos(np.radians(theta))
    np.testing.assert_allclose(out[:, 0], rest[:, 0], atol=1e-12)
    np.testing.assert_allclose(out[:, 1], rest[:, 1] * c, atol=1e-12)
    np.testing.assert_allclose(out[:, 2], 0.0, atol=1e-12)


def test_bind_pose_reproduces_rest_mesh_exactly():
    from rigc.api import load
    from rigc.kernels.procedural import tube

    p = load("specs/arm_fk.yaml")
    out = p.evaluate([1]).meshes["arm_skin"][0]  # every curve is 0 at frame 1
    pts = np.array([[0, 140, 0], [30, 140, 0], [56, 140, 0], [64, 140, 0]], dtype=float)
    rest = tube(pts, [5, 4, 3, 2.5], 6, 12).vertices
    np.testing.assert_allclose(out, rest, atol=1e-12)


def test_weights_are_normalised_and_limited(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a}
          - {name: b, parent: a, translate: [10, 0, 0]}
          - {name: c, parent: b, translate: [10, 0, 0]}
          - {name: d, parent: c, translate: [10, 0, 0]}
        meshes:
          - {name: m, tube: {along: [a, b, c, d], radius: 2}}
        deformers:
          - {type: skinCluster, mesh: m, influences: [a, b, c, d], maxInfluences: 2,
             weights: {a: [[0, 3.0], [1, 1.0]], b: [[0, 1.0], [1, 1.0]], c: 1.0, d: [[0, 4.0]]}}
        """)
    op = next(o for o in p.ops if o.OPCODE == "skinCluster")
    np.testing.assert_allclose(op.weight.sum(axis=1), 1.0)
    assert op.weight.shape[1] == 2
    # vertex 0: a=3, b=1, c=1, d=4 -> keep d and a -> 4/7, 3/7
    np.testing.assert_allclose(sorted(op.weight[0]), [3 / 7, 4 / 7])


def test_envelope_zero_gives_rest_and_half_is_halfway(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a}
        meshes:
          - {name: m, grid: {size: [2, 2], divisions: [2, 2]}}
        deformers:
          - {type: skinCluster, name: sc, mesh: m, influences: [a], weights: {a: 1.0}}
        """)
    rest = p.evaluate([1]).meshes["m"][0]
    full = p.evaluate([1], {"a.translateY": 4}).meshes["m"][0]
    half = p.evaluate([1], {"a.translateY": 4, "sc.envelope": 0.5}).meshes["m"][0]
    off = p.evaluate([1], {"a.translateY": 4, "sc.envelope": 0}).meshes["m"][0]
    np.testing.assert_allclose(full - rest, [[0, 4, 0]] * len(rest), atol=1e-12)
    np.testing.assert_allclose(half - rest, [[0, 2, 0]] * len(rest), atol=1e-12)
    np.testing.assert_allclose(off, rest, atol=1e-12)


def test_explicit_bind_pose(tmp_path):
    """Bound with the joint at x=5: at rest (x=0) the skin sits 5 units back."""
    p = spec(tmp_path, """
        joints:
          - {name: a}
        meshes:
          - {name: m, grid: {size: [2, 2], divisions: [1, 1]}}
        deformers:
          - {type: skinCluster, mesh: m, influences: [a], weights: {a: 1.0},
             bindPose: {a: [[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}
        """)
    rest = grid((2, 2), (1, 1), "xz").vertices
    out = p.evaluate([1]).meshes["m"][0]
    np.testing.assert_allclose(out, rest - [5, 0, 0], atol=1e-12)


def test_chain_weights_linear_between_joints(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a}
          - {name: b, parent: a, translate: [10, 0, 0]}
        meshes:
          - {name: m, tube: {along: [a, b], radius: 1, ringsPerSegment: 4, sides: 4}}
        deformers:
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {along: [a, b]}}
        """)
    # translate b only: a vertex at x has moved by (x/10) * 3 in Y
    rest = p.evaluate([1]).meshes["m"][0]
    out = p.evaluate([1], {"b.translateY": 3}).meshes["m"][0]
    np.testing.assert_allclose(out[:, 1] - rest[:, 1], rest[:, 0] / 10 * 3, atol=1e-12)
