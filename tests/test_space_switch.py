"""spaceSwitch: the enum's spaces against closed-form world matrices (composed here with
scipy's rotations, not rigc's), no pop at bind, fractional values blending the two
neighbouring spaces linearly, and `rigc match --space` making a switch seamless (the
jump measured with and without its keys); located errors."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from helpers import ROOT, rigc_result, spec
from rigc.api import load
from rigc.errors import SpecError

RIG = """\
frames: "1:20"
transforms:
  - {name: chest, translate: [0, 100, 0]}
  - {name: head, parent: chest, translate: [0, 30, 5], rotate: [10, 0, 0]}
  - {name: root, translate: [1, 2, 3], rotate: [0, 20, 0]}
  - {name: hand_ctrl, parent: root, translate: [40, 90, 10], rotate: [0, 0, 30]}
spaceSwitch:
  - {node: hand_ctrl, spaces: [world, chest, head], attribute: space}
animation:
  chest.rotateY: {keys: [[1, 0], [20, 90]], tangents: linear}
  chest.translateX: {keys: [[1, 0], [20, 38]], tangents: linear}
  head.rotateX: {keys: [[1, 10], [20, -40]], tangents: linear}
  hand_ctrl.translateY: {keys: [[1, 90], [20, 71]], tangents: linear}
"""
FRAMES = np.array([1.0, 7.5, 13.0, 20.0])


def trs(t, euler_xyz_deg) -> np.ndarray:
    """T · R with R the xyz rotate order (X first: column vectors Rz Ry Rx)."""
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", euler_xyz_deg, degrees=True).as_matrix()
    m[:3, 3] = t
    return m


def closed_form(frame: float) -> dict[str, np.ndarray]:
    """World matrices of the spaces (now and at rest), the hand's parent and local."""
    s = (frame - 1.0) / 19.0  # the linear curves' parameter
    chest = trs([38 * s, 100, 0], [0, 90 * s, 0])
    head = chest @ trs([0, 30, 5], [10 - 50 * s, 0, 0])
    chest_rest = trs([0, 100, 0], [0, 0, 0])
    head_rest = chest_rest @ trs([0, 30, 5], [10, 0, 0])
    root = trs([1, 2, 3], [0, 20, 0])
    local = trs([40, 90 - 19 * s, 10], [0, 0, 30])
    return {"spaces": [np.eye(4), chest, head], "rest": [np.eye(4), chest_rest, head_rest],
            "root": root, "local": local}


def expected_hand(frame: float, space: int) -> np.ndarray:
    c = closed_form(frame)
    group = c["spaces"][space] @ np.linalg.inv(c["rest"][space]) @ c["root"]
    return group @ c["local"]


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("space")
    return spec(folder, RIG), folder / "t.yaml"


@pytest.mark.parametrize("space", [0, 1, 2])
def test_each_space_is_its_closed_form(rig, space):
    program, _ = rig
    hand = program.evaluate(FRAMES, {"hand_ctrl.space": space}, meshes=False).matrices
    for k, frame in enumerate(FRAMES):
        np.testing.assert_allclose(hand["hand_ctrl"][k], expected_hand(frame, space),
                                   atol=1e-9)


def test_no_pop_at_bind(rig):
    """At the rest pose every space puts the hand where its rest world matrix is."""
    program, _ = rig
    rest = {"chest.rotateY": 0, "chest.translateX": 0, "head.rotateX": 10,
            "hand_ctrl.translateY": 90}
    c = closed_form(1.0)
    for space in (0, 1, 2):
        world = program.evaluate([5], {**rest, "hand_ctrl.space": space},
                                 meshes=False).matrices["hand_ctrl"][0]
        np.testing.assert_allclose(world, c["root"] @ c["local"], atol=1e-9)


@pytest.mark.parametrize("value,pair", [(0.25, (0, 1)), (1.6, (1, 2))])
def test_fractional_value_blends_the_neighbours(rig, value, pair):
    """space = i + f: the group's position is (1 - f) p_i + f p_(i+1), its rotation the
    normalised (1 - f) q_i + f q_(i+1) (sign-aligned to the heavier one)."""
    program, _ = rig
    i, j = pair
    f = value - i
    frame = 13.0
    hand = program.evaluate([frame], {"hand_ctrl.space": value},
                            meshes=False).matrices["hand_ctrl"][0]
    c = closed_form(frame)
    groups = [c["spaces"][k] @ np.linalg.inv(c["rest"][k]) @ c["root"] for k in (i, j)]
    q = Rotation.from_matrix([g[:3, :3] for g in groups]).as_quat()
    heavy, light = (0, 1) if f <= 0.5 else (1, 0)
    if q[heavy] @ q[light] < 0:
        q[light] = -q[light]
    mixed = (1 - f) * q[0] + f * q[1]
    group = np.eye(4)
    group[:3, :3] = Rotation.from_quat(mixed / np.linalg.norm(mixed)).as_matrix()
    group[:3, 3] = (1 - f) * groups[0][:3, 3] + f * groups[1][:3, 3]
    np.testing.assert_allclose(hand, group @ c["local"], atol=1e-9)


def switched(tmp_path, path, layer: dict, name: str):
    out = tmp_path / name
    out.write_text(yaml.safe_dump({"rigc": 1, "animation": layer}))
    return load(path, anim=out)


def test_switch_with_and_without_the_match_layer(rig, tmp_path):
    """Switching world -> head at frame 10: the bare enum key makes the hand jump; with
    the keys `rigc match` writes its world matrix at 10 (and 9) is unchanged to 1e-9, and
    from 10 on it follows the head."""
    program, path = rig
    before = program.evaluate([9.0, 10.0], meshes=False).matrices["hand_ctrl"]
    bare = switched(tmp_path, path, {"hand_ctrl.space": {
        "keys": [[9, 0, "step"], [10, 2, "step"]]}}, "bare.yaml")
    jump = np.abs(bare.evaluate([10.0], meshes=False).matrices["hand_ctrl"][0] - before[1])
    assert jump[:3, 3].max() > 1.0  # centimetres: the pop the match removes
    out = tmp_path / "match.yaml"
    result = rigc_result("match", path, "--frame", "10", "--space", "hand_ctrl", "--to", "head",
                         "-o", out)
    assert result.exit_code == 0, result.stderr
    matched = load(path, anim=out)
    after = matched.evaluate([9.0, 10.0], meshes=False).matrices["hand_ctrl"]
    assert np.abs(after - before).max() <= 1e-9 * np.abs(before).max()
    assert f"would move hand_ctrl by {jump[:3, :].max():.3g}" in result.stdout
    # the hand is in the head's space from 10 on: turning the head at 10 carries it rigidly
    heads = [matched.evaluate([10.0], {"head.rotateX": a}, meshes=False).matrices
             for a in (-20.0, 35.0)]
    carried = heads[1]["head"][0] @ np.linalg.inv(heads[0]["head"][0]) @ \
        heads[0]["hand_ctrl"][0]
    np.testing.assert_allclose(heads[1]["hand_ctrl"][0], carried, atol=1e-9)
    keys = yaml.safe_load(out.read_text())["animation"]["hand_ctrl.space"]["keys"]
    assert keys == [[9.0, 0.0, "step"], [10.0, 2.0, "step"]]


def test_range_keeps_the_hand_where_it_was(rig, tmp_path):
    program, path = rig
    frames = np.arange(5.0, 12.0)
    before = program.evaluate(frames, meshes=False).matrices["hand_ctrl"]
    out = tmp_path / "range.yaml"
    result = rigc_result("match", path, "--frames", "5:11", "--space", "hand_ctrl", "--to",
                         "chest", "-o", out)
    assert result.exit_code == 0, result.stderr
    after = load(path, anim=out).evaluate(frames, meshes=False).matrices["hand_ctrl"]
    assert np.abs(after - before).max() <= 1e-9 * np.abs(before).max()


def test_shipped_spec_switches_without_a_pop():
    """specs/space_switch.yaml steps chest -> head at 30 with keys rigc match wrote: the hand's
    world matrix at 30 equals the one the chest space gives it there."""
    program = load(ROOT / "specs" / "space_switch.yaml")
    at_30 = program.evaluate([30.0], meshes=False).matrices["hand_ctrl"][0]
    hold = {f"hand_ctrl.{c}": v for c, v in zip(
        ("translateX", "translateY", "translateZ", "rotateX", "rotateY", "rotateZ"),
        (28, 118, 22, 0, 0, -20))}
    in_chest = program.evaluate([30.0], {**hold, "hand_ctrl.space": 1},
                                meshes=False).matrices["hand_ctrl"][0]
    assert np.abs(at_30 - in_chest).max() <= 1e-9 * np.abs(at_30).max()


@pytest.mark.parametrize("switch,message", [
    ("{node: hand_ctrl, spaces: [world, chst]}", "unknown space node 'chst' (did you mean 'chest'?)"),
    ("{node: hand, spaces: [world, chest]}", "unknown node to space-switch 'hand'"),
    ("{node: chest, spaces: [world, head]}", "space 'head' is 'chest' or below it"),
    ("{node: hand_ctrl, spaces: [world, chest], attribute: translateX}",
     "'hand_ctrl' already has an attribute 'translateX'"),
    ("{node: hand_ctrl, spaces: [chest, chest]}", "space 'chest' is listed twice"),
    ("{node: hand_ctrl, spaces: [world, chest], default: head}", "default 'head' is not one"),
])
def test_spec_errors_are_located(tmp_path, switch, message):
    body = RIG.replace("  - {node: hand_ctrl, spaces: [world, chest, head], attribute: space}",
                       f"  - {switch}")
    with pytest.raises(SpecError) as err:
        spec(tmp_path, body)
    assert message in err.value.message
    assert err.value.mark.line == 10  # the spaceSwitch item's line (after the 2-line header)


def test_match_to_an_unknown_space_is_refused(rig, tmp_path):
    _, path = rig
    result = rigc_result("match", path, "--frame", "10", "--space", "hand_ctrl", "--to", "neck",
                         "-o", tmp_path / "o.yaml")
    assert result.exit_code == 2
    assert ("--to: error: 'neck' is not a space of 'hand_ctrl' (its spaces: world, chest, "
            "head)") in result.stderr
    assert not (tmp_path / "o.yaml").exists()
