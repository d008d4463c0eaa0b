"""rigc match --chain: after matching, flipping ikBlend at the matched frames changes no
world matrix by more than 1e-6 x the chain length, for seeded random poses of every
chain kind, in random rotate orders; the N-bone and spline `--to ik` report their
residual and exit 1; the located errors exit 2."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from helpers import rigc_result
from rigc.api import load

ORDERS = ("xyz", "yzx", "zxy", "xzy", "yxz", "zyx")
FRAMES = range(1, 7)  # one random pose per frame, keyed with linear tangents


def _keys(values) -> dict:
    return {"keys": [[f, round(float(v), 6)] for f, v in zip(FRAMES, values)],
            "tangents": "linear"}


def chain_spec(rng, bones: int, ik: str, pole: str | None = None, soft: float = 0.0,
               twist: bool = True) -> dict:
    """A chain of `bones` random bones, random rotate orders and random FK keys on every
    joint with a bone; an IK handle of kind `ik` with random keys reachable by the chain
    (pole: "node" a locator with random keys, "static" a fixed world position)."""
    lengths = rng.uniform(8.0, 20.0, bones)
    joints = [{"name": "j0", "translate": [0.0, 100.0, 0.0], "rotateOrder": str(rng.choice(ORDERS)),
               "jointOrient": [round(float(a), 3) for a in rng.uniform(-40, 40, 3)]}]
    for i, length in enumerate(lengths, start=1):
        joints.append({"name": f"j{i}", "parent": f"j{i - 1}",
                       "translate": [round(float(length), 4), 0.0, 0.0],
                       "rotate": [0.0, 0.0, 15.0 if i < bones else 0.0],
                       "rotateOrder": str(rng.choice(ORDERS))})
    animation = {}
    for j in joints[:-1]:
        for c in "XYZ":
            animation[f"{j['name']}.rotate{c}"] = _keys(rng.uniform(-50, 50, len(FRAMES)))
    handle = {"type": ik, "name": "h", "startJoint": "j0", "endJoint": f"j{bones}"}
    if ik != "spline":
        reach = lengths.sum()
        direction = rng.normal(size=(len(FRAMES), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        target = np.array([0.0, 100.0, 0.0]) + direction * rng.uniform(0.3, 0.9, (len(FRAMES), 1)) \
            * reach
        for k, c in enumerate("XYZ"):
            animation[f"h.translate{c}"] = _keys(target[:, k])
        if twist:
            animation["h.twist"] = _keys(rng.uniform(-90, 90, len(FRAMES)))
        if soft:
            handle["soft"] = soft
    else:
        handle["curve"] = {"through": "chain"}
        animation["h.roll"] = _keys(rng.uniform(-60, 60, len(FRAMES)))
        animation["h.twist"] = _keys(rng.uniform(-60, 60, len(FRAMES)))
    transforms = []
    if pole == "node":
        transforms.append({"name": "pole", "type": "locator", "translate": [0.0, 100.0, 50.0]})
        handle["poleVector"] = "pole"
        for c in "XYZ":
            animation[f"pole.translate{c}"] = _keys(rng.uniform(-60, 60, len(FRAMES)))
    elif pole == "static":
        handle["poleVector"] = [float(v) for v in rng.uniform(-50, 50, 3)]
    spec = {"rigc": 1, "name": "m", "frames": "1:6", "joints": joints, "ik": [handle],
            "animation": animation}
    if transforms:
        spec["transforms"] = transforms
    return spec


def write(tmp_path, spec: dict, name: str = "m.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def flip_change(program, frames, length: float) -> float:
    """max over every transform of |translation change| and length x |3x3 entry change|
    between h.ikBlend 1 and 0 at `frames`."""
    on = program.evaluate(frames, {"h.ikBlend": 1.0}, meshes=False).matrices
    off = program.evaluate(frames, {"h.ikBlend": 0.0}, meshes=False).matrices
    worst = 0.0
    for name in on:
        d = np.abs(on[name] - off[name])
        worst = max(worst, d[..., :3, 3].max(), length * d[..., :3, :3].max())
    return float(worst)


def chain_length(program, bones: int) -> float:
    worlds = program.evaluate([1], {"h.ikBlend": 0.0}, meshes=False).matrices
    P = np.array([worlds[f"j{i}"][0, :3, 3] for i in range(bones + 1)])
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


def match(tmp_path, path, to: str, *extra):
    out = tmp_path / f"{to}.yaml"
    result = rigc_result("match", path, "--frames", "1:6", "--chain", "h", "--to", to,
                         "-o", out, *extra)
    return result, out


CASES_FK = [  # (bones, kind, pole)
    (1, "rotatePlane", None), (2, "rotatePlane", "node"), (2, "rotatePlane", "static"),
    (2, "singleChain", None), (4, "rotatePlane", "node"), (4, "spline", None),
]


@pytest.mark.parametrize("bones,kind,pole", CASES_FK)
def test_to_fk_makes_the_flip_seamless(tmp_path, bones, kind, pole):
    rng = np.random.default_rng(100 + 10 * bones + len(kind) + len(pole or ""))
    path = write(tmp_path, chain_spec(rng, bones, kind, pole))
    before = load(path)
    length = chain_length(before, bones)
    frames = np.arange(1.0, 7.0)
    assert flip_change(before, frames, length) > 1e-2 * length  # the poses really differ
    result, out = match(tmp_path, path, "fk")
    assert result.exit_code == 0, result.stderr
    after = load(path, anim=out)
    assert flip_change(after, frames, length) <= 1e-6 * length
    # the IK side did not move: the matched rig at ikBlend 1 is the original IK pose
    ik_before = before.evaluate(frames, {"h.ikBlend": 1.0}, meshes=False).matrices
    ik_after = after.evaluate(frames, {"h.ikBlend": 1.0}, meshes=False).matrices
    for name in ik_before:
        np.testing.assert_allclose(ik_after[name], ik_before[name], atol=1e-6 * length)
    assert "flipping h.ikBlend changes a world matrix by" in result.stdout


CASES_IK = [  # (bones, kind, pole, soft)
    (1, "rotatePlane", "node", 0.0), (1, "rotatePlane", "static", 0.0),
    (1, "singleChain", None, 0.0), (2, "rotatePlane", "node", 0.0),
    (2, "rotatePlane", "static", 0.0), (2, "rotatePlane", None, 0.0),
    (2, "singleChain", None, 0.0), (2, "rotatePlane", "node", 6.0),
]


@pytest.mark.parametrize("bones,kind,pole,soft", CASES_IK)
def test_to_ik_makes_the_flip_seamless(tmp_path, bones, kind, pole, soft):
    rng = np.random.default_rng(200 + 10 * bones + len(kind) + len(pole or "") + int(soft))
    path = write(tmp_path, chain_spec(rng, bones, kind, pole, soft=soft))
    before = load(path)
    length = chain_length(before, bones)
    frames = np.arange(1.0, 7.0)
    assert flip_change(before, frames, length) > 1e-2 * length
    result, out = match(tmp_path, path, "ik")
    assert result.exit_code == 0, result.stderr
    after = load(path, anim=out)
    assert flip_change(after, frames, length) <= 1e-6 * length
    # the FK side did not move (the handle and pole did)
    fk_before = before.evaluate(frames, {"h.ikBlend": 0.0}, meshes=False).matrices
    fk_after = after.evaluate(frames, {"h.ikBlend": 0.0}, meshes=False).matrices
    for name in (f"j{i}" for i in range(bones + 1)):
        np.testing.assert_array_equal(fk_after[name], fk_before[name])


def test_soft_handle_is_placed_beyond_the_end_joint(tmp_path):
    """A soft two-bone chain whose FK end lies in the soft zone: the keyed handle is on
    start -> end at the distance D with da + ds (1 - exp(-(D - da) / ds)) = |end - start|
    (Andersson's soft IK, inverted by hand here)."""
    rng = np.random.default_rng(7)
    spec = chain_spec(rng, 2, "rotatePlane", "node", soft=6.0)
    for c in "XYZ":  # a nearly straight FK chain: its end is in the soft zone
        spec["animation"][f"j1.rotate{c}"] = _keys(np.full(len(FRAMES), 0.0))
    spec["joints"][2]["rotate"] = [0.0, 0.0, 0.0]
    spec["animation"]["j1.rotateZ"] = _keys(np.full(len(FRAMES), -12.0))
    path = write(tmp_path, spec)
    result, out = match(tmp_path, path, "ik")
    assert result.exit_code == 0, result.stderr
    worlds = load(path).evaluate([1], {"h.ikBlend": 0.0}, meshes=False).matrices
    P = np.array([worlds[f"j{i}"][0, :3, 3] for i in range(3)])
    reach = np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
    d = np.linalg.norm(P[2] - P[0])
    da = reach - 6.0
    assert d > da  # the case under test
    layer = yaml.safe_load(out.read_text())["animation"]
    handle = np.array([next(k[1] for k in layer[f"h.translate{c}"]["keys"] if k[0] == 1.0)
                       for c in "XYZ"])
    D = np.linalg.norm(handle - P[0])
    assert da + 6.0 * (1.0 - np.exp(-(D - da) / 6.0)) == pytest.approx(d, abs=1e-9)
    np.testing.assert_allclose(np.cross(handle - P[0], P[2] - P[0]), 0.0, atol=1e-9)


@pytest.mark.parametrize("bones,kind", [(4, "rotatePlane"), (4, "spline")])
def test_to_ik_of_longer_chains_reports_the_residual(tmp_path, bones, kind):
    rng = np.random.default_rng(300 + len(kind))
    path = write(tmp_path, chain_spec(rng, bones, kind, "node" if kind != "spline" else None))
    result, out = match(tmp_path, path, "ik")
    length = chain_length(load(path), bones)
    # random non-planar FK poses: neither solver can reproduce them
    assert result.exit_code == 1, result.stdout + result.stderr
    residual = float(result.stdout.split("changes a world matrix by ")[1].split()[0])
    assert residual > 1e-3 * length
    assert "above its tolerance" in result.stderr and out.exists()
    frames = np.arange(1.0, 7.0)
    assert flip_change(load(path, anim=out), frames, length) == pytest.approx(residual,
                                                                             rel=5e-3)


def test_one_frame_keys_only_that_frame_and_keeps_the_curves(tmp_path):
    rng = np.random.default_rng(11)
    spec = chain_spec(rng, 2, "rotatePlane", "node")
    path = write(tmp_path, spec)
    out = tmp_path / "one.yaml"
    result = rigc_result("match", path, "--frame", "3.5", "--chain", "h", "--to", "fk",
                         "-o", out)
    assert result.exit_code == 0, result.stderr
    layer = yaml.safe_load(out.read_text())["animation"]
    old = spec["animation"]["j0.rotateX"]["keys"]
    new = layer["j0.rotateX"]["keys"]
    assert [k for k in new if k[0] != 3.5] == old  # every old key kept, one inserted
    assert [k[0] for k in new] == sorted(k[0] for k in new) and len(new) == len(old) + 1
    assert layer["j0.rotateX"]["tangents"] == "linear"
    # a curve the match does not touch is carried (here from the spec) only if keyed
    assert "pole.translateX" not in layer
    after = load(path, anim=out)
    length = chain_length(after, 2)
    assert flip_change(after, np.array([3.5]), length) <= 1e-6 * length


def test_anim_layer_is_carried_and_matched_on(tmp_path):
    rng = np.random.default_rng(12)
    spec = chain_spec(rng, 2, "rotatePlane", "node")
    moved = spec["animation"].pop("pole.translateX")
    path = write(tmp_path, spec)
    anim = tmp_path / "in.yaml"
    other = {"keys": [[1, 5.0], [6, -5.0]]}
    anim.write_text(yaml.safe_dump({"rigc": 1, "animation": {"pole.translateX": moved,
                                                             "j2.rotateY": other}}))
    result, out = match(tmp_path, path, "ik", "--anim", anim)
    assert result.exit_code == 0, result.stderr
    layer = yaml.safe_load(out.read_text())["animation"]
    assert layer["j2.rotateY"] == other  # carried unchanged
    after = load(path, anim=out)
    length = chain_length(after, 2)
    assert flip_change(after, np.arange(1.0, 7.0), length) <= 1e-6 * length
    # matched on the --anim pose: the FK side is the one with the layer's curves
    fk_in = load(path, anim=anim).evaluate(np.arange(1.0, 7.0), {"h.ikBlend": 0.0},
                                           meshes=False).matrices
    fk_out = after.evaluate(np.arange(1.0, 7.0), {"h.ikBlend": 0.0}, meshes=False).matrices
    for name in ("j0", "j1", "j2"):
        np.testing.assert_array_equal(fk_out[name], fk_in[name])


@pytest.mark.parametrize("args,expected", [
    (["--chain", "hh", "--to", "fk"], "--chain: error: unknown IK handle 'hh' (did you mean 'h'?)"),
    (["--chain", "h", "--to", "up"], "--to: error: --to with --chain is fk or ik, not 'up'"),
    (["--chain", "h", "--space", "h", "--to", "fk"], "give one of --chain HANDLE or --space"),
    (["--space", "j0", "--to", "world"], "--space: error: 'j0' has no space switch"),
])
def test_located_errors(tmp_path, args, expected):
    path = write(tmp_path, chain_spec(np.random.default_rng(1), 2, "rotatePlane", None))
    result = rigc_result("match", path, "--frame", "2", *args, "-o", tmp_path / "o.yaml")
    assert result.exit_code == 2 and expected in result.stderr, result.stderr
    assert not (tmp_path / "o.yaml").exists()


def test_frame_outside_the_range_and_clobbering_are_refused(tmp_path):
    path = write(tmp_path, chain_spec(np.random.default_rng(2), 2, "rotatePlane", None))
    result = rigc_result("match", path, "--frame", "9", "--chain", "h", "--to", "fk",
                         "-o", tmp_path / "o.yaml")
    assert result.exit_code == 2
    assert "--frame: error: frame 9 is outside the spec's frame range 1:6" in result.stderr
    text = path.read_text()
    result = rigc_result("match", path, "--frame", "2", "--chain", "h", "--to", "fk",
                         "-o", path)
    assert result.exit_code == 2 and "-o" in result.stderr and path.read_text() == text


def test_a_driven_ikblend_has_nothing_to_flip(tmp_path):
    spec = chain_spec(np.random.default_rng(3), 2, "rotatePlane", None)
    spec["expressions"] = ["h.ikBlend = 1"]
    path = write(tmp_path, spec)
    result = rigc_result("match", path, "--frame", "2", "--chain", "h", "--to", "fk",
                         "-o", tmp_path / "o.yaml")
    assert result.exit_code == 2
    assert "'h.ikBlend' is driven by" in result.stderr
    assert "there is no ikBlend to flip" in result.stderr


def test_stretched_chain_keys_its_translates(tmp_path):
    """A stretching two-bone handle beyond reach: the IK lengthens the bones, so to FK also
    keys the translate channels the handle writes, and the flip is still seamless."""
    rng = np.random.default_rng(21)
    spec = chain_spec(rng, 2, "rotatePlane", "node")
    spec["ik"][0]["stretch"] = True
    reach = sum(j["translate"][0] for j in spec["joints"][1:])
    direction = rng.normal(size=(len(FRAMES), 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = np.array([0.0, 100.0, 0.0]) + direction * rng.uniform(1.2, 1.5, (6, 1)) * reach
    for k, c in enumerate("XYZ"):
        spec["animation"][f"h.translate{c}"] = _keys(target[:, k])
    path = write(tmp_path, spec)
    result, out = match(tmp_path, path, "fk")
    assert result.exit_code == 0, result.stderr
    layer = yaml.safe_load(out.read_text())["animation"]
    assert {"j1.translateX", "j2.translateX"} <= set(layer)
    after = load(path, anim=out)
    frames = np.arange(1.0, 7.0)
    ends = after.evaluate(frames, {"h.ikBlend": 0.0}, meshes=False).matrices["j2"][:, :3, 3]
    np.testing.assert_allclose(ends, target, atol=1e-6 * reach)  # FK now reaches the handle
    assert flip_change(after, frames, reach) <= 1e-6 * reach * 1.5


def test_curves_from_a_curve_file_come_back_inline(tmp_path):
    from rigc.io.curve_file import save_curves

    rng = np.random.default_rng(22)
    spec = chain_spec(rng, 2, "rotatePlane", "node")
    keys = np.array(spec["animation"].pop("j0.rotateZ")["keys"])
    save_curves(tmp_path / "fk.anim.npz", {"z": keys})
    spec["animation"]["j0.rotateZ"] = {"file": "fk.anim.npz", "curve": "z",
                                       "tangents": "linear"}
    path = write(tmp_path, spec)
    out = tmp_path / "one.yaml"
    result = rigc_result("match", path, "--frame", "2.5", "--chain", "h", "--to", "ik",
                         "-o", out)
    assert result.exit_code == 0, result.stderr
    assert "j0.rotateZ" not in yaml.safe_load(out.read_text())["animation"]  # not keyed
    result = rigc_result("match", path, "--frame", "2.5", "--chain", "h", "--to", "fk",
                         "-o", out)
    assert result.exit_code == 0, result.stderr
    curve = yaml.safe_load(out.read_text())["animation"]["j0.rotateZ"]
    assert curve["tangents"] == "linear" and "file" not in curve
    assert [k for k in curve["keys"] if k[0] != 2.5] == keys.tolist()


def test_an_anim_clip_that_is_not_yaml_is_refused(tmp_path):
    path = write(tmp_path, chain_spec(np.random.default_rng(23), 2, "rotatePlane", None))
    clip = tmp_path / "clip.bvh"
    clip.write_text("HIERARCHY\nROOT j0\n{\n OFFSET 0 100 0\n CHANNELS 3 Zrotation Xrotation "
                    "Yrotation\n End Site\n {\n  OFFSET 1 0 0\n }\n}\nMOTION\nFrames: 1\n"
                    "Frame Time: 0.041667\n0 0 0\n")
    result = rigc_result("match", path, "--frame", "2", "--chain", "h", "--to", "fk",
                         "-o", tmp_path / "o.yaml", "--anim", clip)
    assert result.exit_code == 2, result.stderr
    assert "--anim: error: rigc match carries an --anim layer" in result.stderr


def test_a_driven_pole_cannot_be_keyed(tmp_path):
    spec = chain_spec(np.random.default_rng(24), 2, "rotatePlane", "node")
    for c in "XYZ":
        spec["animation"].pop(f"pole.translate{c}")
    spec["transforms"].append({"name": "anchor", "type": "locator", "translate": [5, 90, 40]})
    spec["constraints"] = [{"type": "point", "driven": "pole", "targets": ["anchor"]}]
    path = write(tmp_path, spec)
    result = rigc_result("match", path, "--frame", "2", "--chain", "h", "--to", "ik",
                         "-o", tmp_path / "o.yaml")
    assert result.exit_code == 2
    assert "'pole.translateX' is driven by pointConstraint pole_pointConstraint" in result.stderr
    assert not (tmp_path / "o.yaml").exists()


def test_a_quaternion_rotation_curve_is_not_keyed(tmp_path):
    spec = chain_spec(np.random.default_rng(25), 2, "rotatePlane", None)
    spec["joints"][1]["rotateInterpolation"] = "quaternion"
    for c in "XYZ":
        spec["animation"].pop(f"j1.rotate{c}")
    spec["animation"]["j1.rotate"] = {"keys": [[1, [0, 0, 0]], [6, [40, 10, -20]]]}
    path = write(tmp_path, spec)
    load(path)  # a valid rig
    result = rigc_result("match", path, "--frame", "2", "--chain", "h", "--to", "fk",
                         "-o", tmp_path / "o.yaml")
    assert result.exit_code == 2, result.stderr
    assert "'j1' is animated by a quaternion rotation curve" in result.stderr
    assert not (tmp_path / "o.yaml").exists()
    # to IK keys only the handle: the quaternion curve stays the spec's
    result = rigc_result("match", path, "--frame", "2", "--chain", "h", "--to", "ik",
                         "-o", tmp_path / "o.yaml")
    assert result.exit_code == 0, result.stderr


def test_quaternion_curves_of_the_anim_layer_are_carried(tmp_path):
    spec = chain_spec(np.random.default_rng(26), 2, "rotatePlane", None)
    spec["joints"][2]["rotateInterpolation"] = "quaternion"
    path = write(tmp_path, spec)
    anim = tmp_path / "in.yaml"
    turn = {"keys": [[1, [0.0, 0.0, 0.0, 1.0]], [6, [0.0, 0.0, 0.6, 0.8]]]}
    anim.write_text(yaml.safe_dump({"rigc": 1, "animation": {"j2.rotate": turn}}))
    result, out = match(tmp_path, path, "fk", "--anim", anim)
    assert result.exit_code == 0, result.stderr
    assert yaml.safe_load(out.read_text())["animation"]["j2.rotate"] == turn
    frames = np.arange(1.0, 7.0)
    before = load(path, anim=anim).evaluate(frames, meshes=False).matrices["j2"]
    after = load(path, anim=out).evaluate(frames, {"h.ikBlend": 0.0}, meshes=False)
    np.testing.assert_allclose(after.matrices["j2"], before, atol=1e-9 * 100)
