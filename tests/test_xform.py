"""Joint matrices against independent constructions (scipy, closed forms)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import spec

ORDERS = ["xyz", "yzx", "zxy", "xzy", "yxz", "zyx"]


@pytest.mark.parametrize("order", ORDERS)
def test_rotate_order_matches_scipy(tmp_path, order):
    angles = {"x": 31.0, "y": -47.0, "z": 113.0}
    p = spec(tmp_path, f"""
        joints:
          - {{name: j, translate: [1, 2, 3], rotate: [{angles['x']}, {angles['y']}, {angles['z']}],
              rotateOrder: {order}}}
        """)
    world = p.evaluate([1]).matrices["j"][0]
    # rotateOrder 'xyz' = rotate about X first: scipy's extrinsic sequence in that order
    expected = Rotation.from_euler(order, [angles[a] for a in order], degrees=True).as_matrix()
    np.testing.assert_allclose(world[:3, :3], expected, atol=1e-12)
    np.testing.assert_allclose(world[:3, 3], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(world[3], [0, 0, 0, 1])


def test_joint_orient_then_rotate_then_scale(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: j, jointOrient: [0, 0, 90], rotate: [30, 0, 0], scale: [2, 3, 4]}
        """)
    world = p.evaluate([1]).matrices["j"][0]
    jo = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    r = Rotation.from_euler("x", 30, degrees=True).as_matrix()
    np.testing.assert_allclose(world[:3, :3], jo @ r @ np.diag([2, 3, 4]), atol=1e-12)


def test_segment_scale_compensation(tmp_path):
    """The child does not inherit the parent's scale, but sits in its scaled space."""
    p = spec(tmp_path, """
        joints:
          - {name: a, scale: [2, 2, 2]}
          - {name: b, parent: a, translate: [5, 0, 0], rotate: [0, 0, 90]}
          - {name: c, parent: a, translate: [5, 0, 0], segmentScaleCompensate: false}
        """)
    m = p.evaluate([1]).matrices
    np.testing.assert_allclose(m["b"][0][:3, 3], [10, 0, 0], atol=1e-12)
    rz = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(m["b"][0][:3, :3], rz, atol=1e-12)
    np.testing.assert_allclose(m["c"][0][:3, :3], 2 * np.eye(3), atol=1e-12)


def test_segment_scale_compensation_under_an_animated_parent_scale(tmp_path):
    """The parent's scale animated, the child's channels static: the child's local matrix
    takes its frame count from the parent's scale alone (this raised a broadcast
    ValueError, exit 3, for any bake). a.scaleX runs 1 -> 3 linearly over frames 1..3."""
    p = spec(tmp_path, """
        frames: "1:3"
        joints:
          - {name: a}
          - {name: b, parent: a, translate: [5, 0, 0]}
        animation:
          a.scaleX: {keys: [[1, 1], [3, 3]], tangents: linear}
        """)
    m = p.evaluate([1, 2, 3]).matrices["b"]
    for f, sx in enumerate([1.0, 2.0, 3.0]):
        np.testing.assert_allclose(m[f][:3, 3], [5 * sx, 0, 0], atol=1e-12)
        np.testing.assert_allclose(m[f][:3, :3], np.eye(3), atol=1e-12)  # compensated


def test_chain_world_positions_by_hand(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a, translate: [0, 10, 0], rotate: [0, 0, 90]}
          - {name: b, parent: a, translate: [4, 0, 0], rotate: [0, 0, -90]}
          - {name: c, parent: b, translate: [3, 0, 0]}
        """)
    m = p.evaluate([1]).matrices
    np.testing.assert_allclose(m["b"][0][:3, 3], [0, 14, 0], atol=1e-12)
    np.testing.assert_allclose(m["c"][0][:3, 3], [3, 14, 0], atol=1e-12)


def test_animation_batch_equals_single_frames(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a}
          - {name: b, parent: a, translate: [4, 0, 0]}
        animation:
          a.rotateZ: {keys: [[1, 0], [10, 90]], tangents: linear}
        """)
    batch = p.evaluate(np.arange(1, 11)).matrices["b"]
    for i, f in enumerate(range(1, 11)):
        np.testing.assert_array_equal(batch[i], p.evaluate([f]).matrices["b"][0])
    # linear: at frame 5.5 the angle is 45 degrees
    b = p.evaluate([5.5]).matrices["b"][0][:3, 3]
    np.testing.assert_allclose(b, [4 * np.cos(np.pi / 4), 4 * np.sin(np.pi / 4), 0], atol=1e-12)


def test_custom_attribute_animatable_and_settable(tmp_path):
    p = spec(tmp_path, """
        joints:
          - name: a
            attributes: [{name: fkIk, default: 0.25, min: 0, max: 1}]
        animation:
          a.fkIk: {keys: [[1, 0], [3, 1]], tangents: linear}
        """)
    assert "a.fkIk" in p.attributes
    assert p.resolve_override("a.fkIk") == "a.fkIk"
    assert p.resolve_override("a.rx") == "a.rotateX"  # short alias
