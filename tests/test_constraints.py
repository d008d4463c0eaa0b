"""Constraints against closed forms and scipy (world matrices of the compiled rig)."""

import textwrap

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from helpers import spec
from rigc.errors import SpecError


def euler(angles, order="xyz"):
    """Maya channels (rx, ry, rz), first axis of `order` applied first -> matrix (scipy)."""
    angles = np.atleast_2d(angles)
    ordered = np.stack([angles[:, "xyz".index(c)] for c in order], axis=1)
    return Rotation.from_euler(order, ordered, degrees=True).as_matrix()


def linear(frames, k0, k1):
    """Values of a two-key linear curve (k = (frame, value)) at frames."""
    (f0, v0), (f1, v1) = k0, k1
    return v0 + (np.asarray(frames, float) - f0) * (v1 - v0) / (f1 - f0)


FRAMES = np.arange(1.0, 12.0)


def test_orient_one_target_is_the_targets_world_orientation(tmp_path):
    """Driven under a non-uniformly scaled parent, with jointOrient, rotateAxis, zxy order."""
    p = spec(tmp_path, """
        frames: "1:11"
        joints:
          - {name: root, rotate: [10, -20, 35], scale: [2, 3, 0.5]}
          - {name: driven, parent: root, translate: [1, 2, 3], jointOrient: [15, 25, -40],
             rotateAxis: [5, 10, 0], rotateOrder: zxy}
        transforms:
          - {name: tgt}
        constraints:
          - {type: orient, driven: driven, targets: [tgt]}
        animation:
          tgt.rotateX: {keys: [[1, -170], [11, 250]], tangents: linear}
          tgt.rotateY: {keys: [[1, 80], [11, -95]], tangents: linear}
          tgt.rotateZ: {keys: [[1, 0], [11, 400]], tangents: linear}
        """)
    world = p.evaluate(FRAMES).matrices["driven"][:, :3, :3]
    expected = euler(np.stack([linear(FRAMES, (1, -170), (11, 250)),
                               linear(FRAMES, (1, 80), (11, -95)),
                               linear(FRAMES, (1, 0), (11, 400))], axis=1))
    np.testing.assert_allclose(world, expected, atol=1e-9)


def test_two_targets_half_half_is_the_slerp_midpoint(tmp_path):
    a, b = [30, -60, 100], [-45, 20, -150]
    p = spec(tmp_path, f"""
        transforms:
          - {{name: a, rotate: {a}}}
          - {{name: b, rotate: {b}}}
          - {{name: d, rotate: [5, 5, 5]}}
          - {{name: e}}
        constraints:
          - {{type: orient, driven: d, targets: [a, b]}}
          - {{type: orient, name: shortest, driven: e, targets: [{{node: a, weight: 1}},
              {{node: b, weight: 3}}], interpType: shortest}}
        """)
    res = p.evaluate([1])
    ends = Rotation.from_euler("xyz", [a, b], degrees=True)
    slerp = Slerp([0, 1], ends)
    np.testing.assert_allclose(res.matrices["d"][0, :3, :3], slerp(0.5).as_matrix(), atol=1e-9)
    np.testing.assert_allclose(res.matrices["e"][0, :3, :3], slerp(0.75).as_matrix(), atol=1e-9)


def test_x_only_mask_keeps_the_other_channels(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: parent, rotate: [0, 0, 30], translate: [1, 1, 1]}
          - {name: d, parent: parent, rotate: [0, 20, 30]}
          - {name: tgt, parent: parent, rotate: [50, 15, 25]}
        constraints:
          - {type: orient, driven: d, targets: [tgt], axes: [x]}
        """)
    res = p.evaluate([1])
    parent = res.matrices["parent"][0, :3, :3]
    local = parent.T @ res.matrices["d"][0, :3, :3]
    np.testing.assert_allclose(Rotation.from_matrix(local).as_euler("xyz", degrees=True),
                               [50, 20, 30], atol=1e-9)


def test_animated_weights_through_the_alias(tmp_path):
    """Maya 'average' of Rx(0) and Rx(90): angle 2·atan2(w1 sin45°, w0 + w1 cos45°)."""
    p = spec(tmp_path, """
        frames: "1:11"
        transforms:
          - {name: a}
          - {name: b, rotate: [90, 0, 0]}
          - {name: d}
        constraints:
          - {type: orient, name: c, driven: d, targets: [a, b]}
        animation:
          c.bW1: {keys: [[1, 0], [11, 1]], tangents: linear}
          c.w0: {keys: [[1, 1], [11, 0.5]], tangents: linear}
        """)
    m = p.evaluate(FRAMES).matrices["d"][:, :3, :3]
    w1, w0 = linear(FRAMES, (1, 0), (11, 1)), linear(FRAMES, (1, 1), (11, 0.5))
    s = np.sin(np.pi / 4)
    angle = 2 * np.arctan2(w1 * s, w0 + w1 * s)
    np.testing.assert_allclose(Rotation.from_matrix(m).as_rotvec()[:, 0], angle, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_matrix(m).as_rotvec()[:, 1:], 0, atol=1e-12)


def test_all_zero_weights_keep_own_values(tmp_path):
    p = spec(tmp_path, """
        frames: "1:11"
        transforms:
          - {name: a, rotate: [10, 70, 3], translate: [4, 5, 6]}
          - {name: d, rotate: [0, 10, 20], translate: [1, 2, 3]}
        constraints:
          - {type: orient, name: c, driven: d, targets: [{node: a, weight: 0}]}
          - {type: point, name: pc, driven: d, targets: [a]}
        animation:
          d.rotateX: {keys: [[1, 0], [11, 400]], tangents: linear}
          pc.w0: {keys: [[1, 0], [11, 0]]}
        """)
    m = p.evaluate(FRAMES).matrices["d"]
    own = np.stack([linear(FRAMES, (1, 0), (11, 400)), np.full(11, 10.0), np.full(11, 20.0)], 1)
    np.testing.assert_allclose(m[:, :3, :3], euler(own), atol=1e-12)
    np.testing.assert_allclose(m[:, :3, 3], np.tile([1, 2, 3], (11, 1)), atol=1e-12)


def test_branch_nearest_the_own_channel_no_flip(tmp_path):
    """Own rotateX 400, target Rx(50): the written channel is 410 (seen through a twist probe)."""
    p = spec(tmp_path, """
        transforms:
          - {name: tgt, rotate: [50, 0, 0]}
          - {name: d, rotate: [400, 0, 0]}
          - {name: probe}
        constraints:
          - {type: orient, driven: d, targets: [tgt]}
        twist:
          - {name: tw, driver: d, joints: [probe], multipliers: [0.5]}
        """)
    m = p.evaluate([1]).matrices["probe"][0, :3, :3]
    np.testing.assert_allclose(m, euler([205, 0, 0])[0], atol=1e-12)


def test_blend_slerps_from_own_orientation(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: tgt, rotate: [0, 0, 120]}
          - {name: d, rotate: [40, 0, 0]}
        constraints:
          - {type: orient, driven: d, targets: [tgt], blend: 0.25}
        """)
    m = p.evaluate([1]).matrices["d"][0, :3, :3]
    ends = Rotation.from_euler("xyz", [[40, 0, 0], [0, 0, 120]], degrees=True)
    np.testing.assert_allclose(m, Slerp([0, 1], ends)(0.25).as_matrix(), atol=1e-9)


def test_orient_maintain_offset_keeps_rest_and_follows(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: root, rotate: [0, 30, 0]}
          - {name: d, parent: root, translate: [2, 0, 0], rotate: [10, 20, 30], jointOrient: [0, 0, 45]}
        transforms:
          - {name: tgt, rotate: [-20, 5, 60]}
        constraints:
          - {type: orient, driven: d, targets: [tgt], maintainOffset: true}
        """)
    rest_t, rest_d = euler([-20, 5, 60])[0], euler([0, 30, 0])[0] @ euler([0, 0, 45])[0] @ euler([10, 20, 30])[0]
    res = p.evaluate([1])
    np.testing.assert_allclose(res.matrices["d"][0, :3, :3], rest_d, atol=1e-12)
    moved = p.evaluate([1], {"tgt.rotateY": 75}).matrices["d"][0, :3, :3]
    np.testing.assert_allclose(moved, euler([-20, 75, 60])[0] @ rest_t.T @ rest_d, atol=1e-12)


def test_point_is_the_weighted_average_of_positions(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: parent, rotate: [20, 30, 40], scale: [2, 0.5, 3], translate: [1, -1, 2]}
          - {name: d, parent: parent, translate: [1, 1, 1]}
          - {name: a, translate: [1, 2, 3]}
          - {name: b, translate: [5, -1, 0]}
          - {name: m}
        constraints:
          - type: point
            driven: d
            targets: [{node: a, weight: 1}, {node: b, weight: 3}]
          - {type: point, driven: m, targets: [a, b], maintainOffset: true}
        """)
    res = p.evaluate([1])
    np.testing.assert_allclose(res.matrices["d"][0, :3, 3], ([1, 2, 3] + 3 * np.array([5, -1, 0])) / 4,
                               atol=1e-12)
    np.testing.assert_allclose(res.matrices["m"][0, :3, 3], 0, atol=1e-12)
    moved = p.evaluate([1], {"a.translateY": 6}).matrices["m"][0, :3, 3]
    np.testing.assert_allclose(moved, [0, 2, 0], atol=1e-12)


def test_point_mask_and_blend(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: a, translate: [10, 20, 30]}
          - {name: d, translate: [1, 2, 3]}
        constraints:
          - {type: point, driven: d, targets: [a], axes: [x, z], blend: 0.5}
        """)
    np.testing.assert_allclose(p.evaluate([1]).matrices["d"][0, :3, 3], [5.5, 2, 16.5], atol=1e-12)


def test_parent_with_offset_moves_rigidly_with_the_target(tmp_path):
    p = spec(tmp_path, """
        frames: "1:11"
        joints:
          - {name: root, rotate: [0, 0, 25], translate: [0, 3, 0]}
          - {name: d, parent: root, translate: [4, 1, -2], rotate: [10, 0, 30], jointOrient: [0, 90, 0]}
        transforms:
          - {name: tgt, translate: [-3, 2, 5], rotate: [15, 25, 35]}
        constraints:
          - {type: parent, driven: d, targets: [tgt], maintainOffset: true}
        animation:
          tgt.rotateY: {keys: [[1, 25], [11, 300]], tangents: linear}
          tgt.translateX: {keys: [[1, -3], [11, 7]], tangents: linear}
        """)
    res = p.evaluate(FRAMES)
    rest_d = res.matrices["d"][0]  # frame 1 is the rest pose
    tgt = res.matrices["tgt"]
    world = np.eye(4)
    world[:3, :3] = euler([15, 25, 35])[0]
    world[:3, 3] = [-3, 2, 5]
    expected = tgt @ np.linalg.inv(world) @ rest_d
    np.testing.assert_allclose(res.matrices["d"], expected, atol=1e-9)
    root = np.eye(4)
    root[:3, :3], root[:3, 3] = euler([0, 0, 25])[0], [0, 3, 0]
    local = np.eye(4)
    local[:3, :3] = euler([0, 90, 0])[0] @ euler([10, 0, 30])[0]
    local[:3, 3] = [4, 1, -2]
    np.testing.assert_allclose(rest_d, root @ local, atol=1e-12)


def _aim_frame(aim, up):
    x = aim / np.linalg.norm(aim, axis=-1, keepdims=True)
    z = np.cross(x, up)
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=-1)


def test_aim_points_x_at_the_target_with_up_towards_world_up(tmp_path):
    p = spec(tmp_path, """
        frames: "1:11"
        transforms:
          - {name: parent, rotate: [30, 40, 50], translate: [1, 2, 3]}
          - {name: d, parent: parent, translate: [1, 0, 0]}
          - {name: tgt}
          - {name: e, translate: [3, 3, 3]}
          - {name: upobj, translate: [0, 0, 10]}
        constraints:
          - {type: aim, driven: d, targets: [tgt], worldUpType: vector, worldUpVector: [0, 0.2, 1]}
          - {type: aim, driven: e, targets: [tgt], aimVector: [0, 0, -1], upVector: [1, 0, 0],
             worldUpType: object, worldUpObject: upobj}
        animation:
          tgt.translateX: {keys: [[1, -10], [11, 10]], tangents: linear}
          tgt.translateY: {keys: [[1, 5], [11, -5]], tangents: linear}
        """)
    res = p.evaluate(FRAMES)
    origin = res.matrices["d"][:, :3, 3]
    target = np.stack([linear(FRAMES, (1, -10), (11, 10)), linear(FRAMES, (1, 5), (11, -5)),
                       np.zeros(11)], 1)
    np.testing.assert_allclose(res.matrices["d"][:, :3, :3],
                               _aim_frame(target - origin, [0, 0.2, 1]), atol=1e-9)
    # e: its -Z axis aims, its X axis goes towards upobj
    e = res.matrices["e"][:, :3, :3]
    frame = _aim_frame(target - [3, 3, 3], np.array([0, 0, 10]) - [3, 3, 3])  # (aim, up, side)
    np.testing.assert_allclose(-e[:, :, 2], frame[:, :, 0], atol=1e-9)
    np.testing.assert_allclose(e[:, :, 0], frame[:, :, 1], atol=1e-9)


def test_aim_degenerate_cases_are_finite(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: up_target, translate: [0, 5, 0]}
          - {name: d}
          - {name: same, translate: [2, 2, 2]}
          - {name: e, translate: [2, 2, 2], rotate: [0, 0, 30]}
        constraints:
          - {type: aim, driven: d, targets: [up_target]}
          - {type: aim, driven: e, targets: [same]}
        """)
    res = p.evaluate([1])
    d = res.matrices["d"][0, :3, :3]
    assert np.isfinite(d).all()
    np.testing.assert_allclose(d.T @ d, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(d), 1.0, atol=1e-12)
    np.testing.assert_allclose(d[:, 0], [0, 1, 0], atol=1e-12)  # still aims at the target
    # aim target at the node's own position: the node keeps its own orientation
    np.testing.assert_allclose(res.matrices["e"][0, :3, :3], euler([0, 0, 30])[0], atol=1e-12)


def test_aim_parallel_up_falls_back_to_own_up(tmp_path):
    """Aim +Y with world up +Y: the node's own up (its base Y axis, here tilted) is used."""
    p = spec(tmp_path, """
        transforms:
          - {name: t, translate: [0, 5, 0]}
          - {name: d}
        constraints:
          - {type: aim, driven: d, targets: [t], upVector: [0, 0, 1]}
        """)
    m = p.evaluate([1], {"d.rotateY": 40}).matrices["d"][0, :3, :3]
    own_up = euler([0, 40, 0])[0] @ [0, 0, 1]  # the node's base Z axis (its upVector)
    np.testing.assert_allclose(m[:, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(m[:, 2], own_up, atol=1e-12)
    np.testing.assert_allclose(m[:, 1], np.cross(own_up, [0, 1, 0]), atol=1e-12)


def test_scale_constraint(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: parent, scale: [2, 2, 2], rotate: [0, 45, 0]}
          - {name: d, parent: parent}
          - {name: a, scale: [2, 3, 4], rotate: [10, 20, 30]}
          - {name: b, scale: [4, 1, 2]}
        constraints:
          - {type: scale, driven: d, targets: [a, b]}
        """)
    m = p.evaluate([1]).matrices["d"][0, :3, :3]
    np.testing.assert_allclose(np.linalg.norm(m, axis=0), [3, 2, 3], atol=1e-12)


def test_program_round_trip(tmp_path):
    from rigc.api import load

    p = spec(tmp_path, """
        frames: "1:5"
        transforms:
          - {name: a, rotate: [10, 20, 30], translate: [1, 2, 3]}
          - {name: d}
          - {name: e}
          - {name: probe}
        constraints:
          - {type: parent, driven: d, targets: [a]}
          - {type: aim, driven: e, targets: [a]}
        twist:
          - {name: tw, driver: d, joints: [probe]}
        animation:
          a.rotateX: {keys: [[1, 0], [5, 300]]}
        """)
    p.save(tmp_path / "t.rigc")
    q = load(tmp_path / "t.rigc")
    for name in ("d", "e", "probe"):
        np.testing.assert_array_equal(q.evaluate([1, 3, 5]).matrices[name],
                                      p.evaluate([1, 3, 5]).matrices[name])


# -- compile errors -------------------------------------------------------------

def test_second_driver_names_both(tmp_path):
    with pytest.raises(SpecError) as err:
        spec(tmp_path, """
            transforms:
              - {name: a}
              - {name: b}
              - {name: d}
            constraints:
              - {type: orient, driven: d, targets: [a], axes: [x, y]}
              - {type: orient, name: second, driven: d, targets: [b], axes: [y]}
            """)
    text = str(err.value)
    assert "d.rotateY" in text and "d_orientConstraint" in text and "second" in text
    assert "(line 9)" in text and err.value.mark.line == 10  # 2 header lines, then a blank


def test_unknown_target_did_you_mean(tmp_path):
    with pytest.raises(SpecError, match="unknown target 'wirst' \\(did you mean 'wrist'\\?\\)"):
        spec(tmp_path, """
            joints:
              - {name: wrist}
              - {name: d}
            constraints:
              - {type: point, driven: d, targets: [wirst]}
            """)


@pytest.mark.parametrize("body, message", [
    ("{type: orient, driven: d, targets: [d]}", "cannot constrain itself"),
    ("{type: orient, driven: d, targets: [a, a]}", "listed twice"),
    ("{type: orient, driven: d, targets: [a], axes: [x, x]}", "name an axis twice"),
    ("{type: aim, driven: d, targets: [a], aimVector: [1, 0, 0], upVector: [2, 0, 0]}",
     "must not be parallel"),
    ("{type: aim, driven: d, targets: [a], worldUpType: object}", "needs worldUpObject"),
    ("{type: orient, driven: d, targets: [a], blend: 2}", "less than or equal to 1"),
    ("{type: twirl, driven: d, targets: [a]}", "twirl"),
])
def test_bad_constraints(tmp_path, body, message):
    with pytest.raises(SpecError, match=message):
        spec(tmp_path, f"""
            transforms:
              - {{name: a}}
              - {{name: d}}
            constraints:
              - {body}
            """)


@pytest.mark.parametrize("kind", ["parent", "scale"])
def test_maintain_offset_on_a_zero_scale_target_is_a_spec_error(tmp_path, kind):
    with pytest.raises(SpecError, match="target 'z' has a zero scale at the rest pose") as err:
        spec(tmp_path, f"""
            transforms:
              - {{name: a}}
              - {{name: z, scale: [1, 0, 1]}}
              - {{name: d}}
            constraints:
              - {{type: {kind}, driven: d, targets: [a, z], maintainOffset: true}}
            """)
    mark = err.value.mark
    assert mark.line == 9  # 2 header lines, then a blank
    assert (tmp_path / "t.yaml").read_text().splitlines()[8][mark.col - 1] == "z"


def test_constrained_channel_is_base_settable(tmp_path):
    """--set on a constrained channel changes its base value (seen when the weights are 0)."""
    p = spec(tmp_path, """
        transforms:
          - {name: a, translate: [5, 5, 5]}
          - {name: d}
        constraints:
          - {type: point, name: c, driven: d, targets: [a]}
        """)
    m = p.evaluate([1], {"d.translateX": 2, "c.w0": 0}).matrices["d"][0, :3, 3]
    np.testing.assert_allclose(m, [2, 0, 0])


def test_aim_maintain_offset_keeps_rest(tmp_path):
    p = spec(tmp_path, """
        transforms:
          - {name: t, translate: [5, 1, 2]}
          - {name: d, translate: [1, 1, 1], rotate: [10, 20, 30]}
        constraints:
          - {type: aim, driven: d, targets: [t], maintainOffset: true}
        """)
    np.testing.assert_allclose(p.evaluate([1]).matrices["d"][0, :3, :3], euler([10, 20, 30])[0],
                               atol=1e-12)
    moved = p.evaluate([1], {"t.translateY": 30}).matrices["d"][0, :3, :3]
    aim = _aim_frame(np.array([4.0, 29, 1]), [0, 1, 0]) @ _aim_frame(np.array([4.0, 0, 1]),
                                                                     [0, 1, 0]).T
    np.testing.assert_allclose(moved, aim @ euler([10, 20, 30])[0], atol=1e-12)


@pytest.mark.parametrize("order", ["xyz", "yzx", "zxy", "xzy", "yxz", "zyx"])
def test_channel_kernels_invert_the_joint_matrix(order):
    """Compose with scipy (parent · T · JO · R · RA), invert with the kernels, get the channels."""
    from rigc.kernels.channels import world_rotation_to_channels, world_translation_to_channels

    rng = np.random.default_rng(3)
    f = 50
    channels = rng.uniform(-170, 170, (f, 3))
    channels[:, "xyz".index(order[1])] = rng.uniform(-80, 80, f)  # away from gimbal lock
    channels[:7, 0] += 360  # a wound-up channel: the hint keeps it there
    jo, ra, t = rng.uniform(-90, 90, (f, 3)), rng.uniform(-30, 30, 3), rng.normal(size=(f, 3))
    parent = np.zeros((f, 4, 4))
    parent[:, :3, :3] = Rotation.random(f, random_state=4).as_matrix() * [2.0, 3.0, 0.5]
    parent[:, :3, 3], parent[:, 3, 3] = rng.normal(size=(f, 3)), 1.0
    rot = euler(jo) @ euler(channels, order) @ euler(ra)
    rot = Rotation.from_matrix(parent[:, :3, :3] / [2.0, 3.0, 0.5]).as_matrix() @ rot
    pos = np.einsum("fij,fj->fi", parent[:, :3, :3], t) + parent[:, :3, 3]
    hint = channels + rng.uniform(-20, 20, (f, 3))
    got = world_rotation_to_channels(rot, parent, jo, order, ra, hint)
    np.testing.assert_allclose(got, channels, atol=1e-8)
    np.testing.assert_allclose(world_translation_to_channels(pos, parent), t, atol=1e-12)


# -- maintainOffset: the rest pose is a no-op ------------------------------------

_PARENTS = {
    "uniform": """
        transforms:
          <targets>
          - {name: grp, translate: [3, -4, 5], rotate: [20, -35, 50], scale: [1.5, 1.5, 1.5]}
          - {name: d, parent: grp, translate: [1, 2, -3], rotate: [10, 40, -25],
             scale: [1.2, 0.7, 2], rotateAxis: [5, -10, 15], rotateOrder: zxy}
        """,
    "non_uniform": """
        transforms:
          <targets>
          - {name: grp, translate: [0, 100, 0], rotate: [-30, 15, 70], scale: [2, 0.5, 3]}
          - {name: d, parent: grp, translate: [0, -2, 5], rotate: [25, -50, 35],
             scale: [0.5, 1, 1.5], rotateAxis: [0, 20, 0], rotateOrder: yxz}
        """,
    "zero_scale": """
        transforms:
          <targets>
          - {name: grp, translate: [0, 100, 0], rotate: [10, 20, 30], scale: [0, 1, 1]}
          - {name: d, parent: grp, translate: [1, 2, 3], rotate: [5, 60, 7], scale: [2, 1, 1]}
        """,
    "joint_chain": """
        joints:
          - {name: top, translate: [2, 3, 4], rotate: [0, 45, 10], scale: [2, 3, 0.5]}
          - {name: grp, parent: top, translate: [5, 0, 1], rotate: [15, 0, -60],
             scale: [1.5, 0.8, 1.2]}
          - {name: d, parent: grp, translate: [4, 1, -2], rotate: [10, 20, 30],
             jointOrient: [0, 90, 45], scale: [1.1, 0.9, 1.3]}
        transforms:
          <targets>
        """,
}
_TARGETS = """- {name: tgrp, translate: [-7, 2, 1], rotate: [60, 10, -20], scale: [0.5, 2, 1]}
          - {name: ta, parent: tgrp, translate: [3, 9, -4], rotate: [-15, 30, 80], scale: [2, 1, 3]}
          - {name: tb, translate: [12, -5, 20], rotate: [5, -70, 40], scale: [1, 1.5, 0.5]}
          - {name: up, translate: [-3, 30, 8], rotate: [0, 30, 90]}"""  # fills <targets>
_TWO = "targets: [ta, {node: tb, weight: 2}]"
_KINDS = {  # each: {type: ..., driven: d, maintainOffset: true, <this>}
    "orient": f"type: orient, {_TWO}",
    "orient_x": "type: orient, targets: [ta], axes: [x]",
    "point": f"type: point, {_TWO}",
    "parent": f"type: parent, {_TWO}",
    "aim": f"type: aim, {_TWO}",
    "aim_object": "type: aim, targets: [tb], worldUpType: object, worldUpObject: up, "
                  "aimVector: [0, 0, 1], upVector: [1, 0, 0]",
    "aim_object_rotation": "type: aim, targets: [ta], worldUpType: objectRotation, "
                           "worldUpObject: up, worldUpVector: [0, 0, 1]",
    "scale": f"type: scale, {_TWO}",
}


@pytest.mark.parametrize("parent", sorted(_PARENTS))
@pytest.mark.parametrize("kind", sorted(_KINDS))
def test_maintain_offset_is_a_no_op_at_rest(tmp_path, parent, kind):
    """Under a translated, rotated and scaled parent the driven stays at its rest world matrix.

    The reference is the same rig without the constraint (no constraint code involved).
    """
    rig = textwrap.dedent(_PARENTS[parent].replace("<targets>", _TARGETS))
    free = spec(tmp_path, rig, "free.yaml").evaluate([1]).matrices
    item = f"{{driven: d, maintainOffset: true, {_KINDS[kind]}}}"
    constrained = spec(tmp_path, rig + f"constraints:\n  - {item}\n", "c.yaml")
    np.testing.assert_allclose(constrained.evaluate([1]).matrices["d"], free["d"], atol=1e-9)


def test_point_maintain_offset_under_a_translated_parent(tmp_path):
    """Repro: grp at y=100, c at grp-local (0, -2, 5); targets move, c follows their mean.

    At rest c stays at (0, 98, 5). Moving a by (10, 0, 0) and b by (0, 4, -2) with weights
    1 and 3 moves c by (10 + 3·(0, 4, -2))/4 = (2.5, 3, -1.5) in the world, whatever the
    parent's rotation and scale (the offset is constant in the parent's space).
    """
    for grp in ("translate: [0, 100, 0]", "translate: [0, 100, 0], rotate: [30, 0, 45], "
                "scale: [2, 1, 0.5]"):
        p = spec(tmp_path, f"""
            transforms:
              - {{name: grp, type: locator, {grp}}}
              - {{name: a, type: locator, translate: [0, 90, -30]}}
              - {{name: b, type: locator, translate: [0, 110, 40]}}
              - {{name: c, type: locator, parent: grp, translate: [0, -2, 5]}}
            constraints:
              - {{type: point, name: c_pc, driven: c, targets: [a, {{node: b, weight: 3}}],
                 maintainOffset: true}}
            """)
        rest = p.evaluate([1]).matrices
        np.testing.assert_allclose(rest["c"][0], rest["grp"][0] @ _translation([0, -2, 5]),
                                   atol=1e-9)
        if grp == "translate: [0, 100, 0]":
            np.testing.assert_allclose(rest["c"][0, :3, 3], [0, 98, 5], atol=1e-12)
        moved = p.evaluate([1], {"a.translateX": 10, "b.translateY": 114,
                                 "b.translateZ": 38}).matrices["c"][0, :3, 3]
        np.testing.assert_allclose(moved, rest["c"][0, :3, 3] + [2.5, 3, -1.5], atol=1e-9)


def test_parent_maintain_offset_under_a_scaled_parent_follows_rigidly(tmp_path):
    """Uniformly scaled, rotated, translated parent: world(d) = tgt · tgt_rest⁻¹ · rest(d)."""
    p = spec(tmp_path, """
        transforms:
          - {name: grp, translate: [3, -4, 5], rotate: [20, -35, 50], scale: [2, 2, 2]}
          - {name: d, parent: grp, translate: [1, 2, -3], rotate: [10, 40, -25], scale: [1, 3, 1]}
          - {name: tgt, translate: [-3, 2, 5], rotate: [15, 25, 35]}
        constraints:
          - {type: parent, driven: d, targets: [tgt], maintainOffset: true}
        """)
    grp = _translation([3, -4, 5])
    grp[:3, :3] = euler([20, -35, 50])[0] * 2
    local = _translation([1, 2, -3])
    local[:3, :3] = euler([10, 40, -25])[0] * [1, 3, 1]
    rest_d = grp @ local
    tgt_rest, tgt = _translation([-3, 2, 5]), _translation([4, 0, -1])
    tgt_rest[:3, :3], tgt[:3, :3] = euler([15, 25, 35])[0], euler([-40, 5, 110])[0]
    np.testing.assert_allclose(p.evaluate([1]).matrices["d"][0], rest_d, atol=1e-9)
    moved = p.evaluate([1], {"tgt.tx": 4, "tgt.ty": 0, "tgt.tz": -1, "tgt.rx": -40,
                             "tgt.ry": 5, "tgt.rz": 110}).matrices["d"][0]
    np.testing.assert_allclose(moved, tgt @ np.linalg.inv(tgt_rest) @ rest_d, atol=1e-9)


def _translation(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m
