"""Joint placement (position:) and orientation (orient:) at compile time.

Expectations are the closed form of Maya's Orient Joint with a world up:
aim axis = unit(child - joint), up axis = unit(w - (w.a) a), third axis
completing a right-handed frame; end joints keep their parent's rotation;
world positions are the given ones.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rigc.api import load

AXES = ["x", "y", "z", "-x", "-y", "-z"]


def rig(tmp_path: Path, joints: list[dict], transforms=(), name="orient") -> dict:
    spec = {"rigc": 1, "name": name, "joints": joints}
    if transforms:
        spec["transforms"] = list(transforms)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return {k: v[0] for k, v in load(path).evaluate(np.array([1.0])).matrices.items()}


def axis(m: np.ndarray, text: str) -> np.ndarray:
    k = "xyz".index(text[-1])
    return (-1.0 if text.startswith("-") else 1.0) * m[:3, k]


def unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


@pytest.mark.parametrize("seed", range(8))
def test_random_chains_match_the_closed_form(tmp_path, seed):
    rng = np.random.default_rng(seed)
    aim = AXES[rng.integers(6)]
    up = rng.choice([a for a in AXES if a[-1] != aim[-1]])
    world_up = rng.normal(size=3)
    points = np.cumsum(rng.normal(scale=10, size=(5, 3)), axis=0)
    # under a rotated, moved group, so jointOrient is solved against a real parent
    group = {"name": "grp", "translate": rng.normal(size=3).tolist(),
             "rotate": rng.uniform(-180, 180, 3).tolist(), "rotateOrder": "zxy"}
    joints = [{"name": f"j{i}", "parent": "grp" if i == 0 else f"j{i - 1}",
               "position": points[i].tolist()} for i in range(5)]
    joints[0]["orient"] = {"aim": aim, "up": str(up), "worldUp": world_up.tolist()}
    joints[2]["rotate"] = rng.uniform(-40, 40, 3).tolist()  # a rest rotation is honoured
    joints[2]["rotateOrder"] = "yzx"
    world = rig(tmp_path, joints, [group])
    for i in range(5):
        m = world[f"j{i}"]
        np.testing.assert_allclose(m[:3, 3], points[i], atol=1e-9)
        np.testing.assert_allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0, abs=1e-12)
        if i == 4:  # the end joint takes its parent's orientation
            np.testing.assert_allclose(m[:3, :3], world["j3"][:3, :3], atol=1e-12)
            continue
        a = unit(points[i + 1] - points[i])
        np.testing.assert_allclose(axis(m, aim), a, atol=1e-9)
        np.testing.assert_allclose(axis(m, str(up)), unit(world_up - (world_up @ a) * a),
                                   atol=1e-9)


def test_up_object_and_aim_at(tmp_path):
    joints = [{"name": "a", "position": [0, 0, 0],
               "orient": {"aim": "x", "up": "y", "upObject": "pole"}},
              {"name": "b", "parent": "a", "position": [10, 0, 0]},
              {"name": "copy", "position": [0, 0, 0],
               "orient": {"aim": "x", "up": "y", "upObject": "pole", "aimAt": "b"}}]
    pole = {"name": "pole", "type": "locator", "translate": [3, 4, 4]}
    world = rig(tmp_path, joints, [pole])
    for name in ("a", "copy"):
        np.testing.assert_allclose(world[name][:3, 0], [1, 0, 0], atol=1e-12)
        np.testing.assert_allclose(world[name][:3, 1], unit([0, 4, 4]), atol=1e-12)
        np.testing.assert_allclose(world[name][:3, 2], unit([0, -4, 4]), atol=1e-12)


def test_collinear_chain_along_the_world_up_picks_world_z(tmp_path):
    """Documented: aim parallel to the up reference, no oriented parent: the world axis
    most perpendicular to the aim, +Z first on ties."""
    joints = [{"name": f"j{i}", **({"parent": f"j{i - 1}"} if i else {}),
               "position": [0, 10.0 * i, 0]} for i in range(4)]
    joints[0]["orient"] = {"aim": "x", "up": "y"}
    world = rig(tmp_path, joints)
    for i in range(4):
        np.testing.assert_allclose(world[f"j{i}"][:3, :3], np.array(
            [[0, 0, 1], [1, 0, 0], [0, 1, 0]]), atol=1e-12)  # X = +Y, Y = +Z, Z = +X


def test_parallel_joint_below_an_oriented_parent_keeps_the_parents_up(tmp_path):
    """j0 aims along (1, 1, 0): up (-1, 1, 0)/sqrt2. j1 aims along +Y (parallel to the world
    up), so it takes j0's up made perpendicular: -X; Z = Y x -X = +Z."""
    joints = [{"name": "j0", "position": [0, 0, 0], "orient": {"aim": "x", "up": "y"}},
              {"name": "j1", "parent": "j0", "position": [5, 5, 0]},
              {"name": "j2", "parent": "j1", "position": [5, 12, 0]}]
    world = rig(tmp_path, joints)
    np.testing.assert_allclose(world["j0"][:3, 1], unit([-1, 1, 0]), atol=1e-12)
    np.testing.assert_allclose(world["j1"][:3, :3], np.array(
        [[0, -1, 0], [1, 0, 0], [0, 0, 1]]), atol=1e-12)


def test_orient_false_stops_the_chain_and_children_keep_world_positions(tmp_path):
    joints = [{"name": "a", "translate": [1, 2, 3], "orient": {"aim": "y", "up": "z"}},
              {"name": "b", "parent": "a", "translate": [0, 0, 4]},
              {"name": "c", "parent": "b", "translate": [3, 0, 0], "orient": False,
               "jointOrient": [0, 0, 30]},
              {"name": "d", "parent": "c", "translate": [2, 0, 0]}]
    world = rig(tmp_path, joints)
    # positions are those of the spec as written, before orienting (a and b had no rotation)
    np.testing.assert_allclose(world["b"][:3, 3], [1, 2, 7], atol=1e-12)
    np.testing.assert_allclose(world["c"][:3, 3], [4, 2, 7], atol=1e-12)
    np.testing.assert_allclose(world["a"][:3, 1], [0, 0, 1], atol=1e-12)  # aim y at b
    np.testing.assert_allclose(world["b"][:3, 1], [1, 0, 0], atol=1e-12)  # aim y at c
    # c keeps its own jointOrient relative to b's new orientation; d keeps the world
    # position the spec gave it: c's unrotated frame turned 30 degrees about Z, 2 along X
    c30 = np.array([[np.cos(np.pi / 6), -np.sin(np.pi / 6), 0],
                    [np.sin(np.pi / 6), np.cos(np.pi / 6), 0], [0, 0, 1]])
    np.testing.assert_allclose(world["c"][:3, :3], world["b"][:3, :3] @ c30, atol=1e-12)
    np.testing.assert_allclose(world["d"][:3, 3], [4 + 2 * np.cos(np.pi / 6), 3, 7],
                               atol=1e-12)


def test_leg_ikfk_orient_reproduces_its_typed_joint_orients(tmp_path):
    """The shipped leg used jointOrient triples typed to six decimals; orient: gives them."""
    old = [{"name": "hip", "translate": [10, 95, 0], "jointOrient": [-90, -3.814075, -90]},
           {"name": "knee", "parent": "hip", "translate": [45.099889, 0, 0],
            "jointOrient": [0, 0, 7.899692]},
           {"name": "ankle", "parent": "knee", "translate": [42.107007, 0, 0],
            "jointOrient": [0, 0, -67.520566]},
           {"name": "ball", "parent": "ankle", "translate": [13.416408, 0, 0]}]
    typed = rig(tmp_path, old, name="typed")
    shipped = load(Path(__file__).parents[1] / "specs" / "leg_ikfk.yaml").evaluate(
        np.array([1.0])).matrices
    for name in ("hip", "knee", "ankle", "ball"):
        np.testing.assert_allclose(shipped[name][0][:3, :3], typed[name][:3, :3], atol=2e-7)
        np.testing.assert_allclose(shipped[name][0][:3, 3], typed[name][:3, 3], atol=2e-5)


def test_scaled_parent_and_segment_scale_compensation(tmp_path):
    joints = [{"name": "root", "scale": [2, 2, 2]},
              {"name": "a", "parent": "root", "position": [2, 0, 0],
               "orient": {"aim": "z", "up": "x", "worldUp": [0, 0, 1]}},
              {"name": "b", "parent": "a", "position": [2, 6, 0]}]
    world = rig(tmp_path, joints)
    np.testing.assert_allclose(world["a"][:3, 3], [2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(world["b"][:3, 3], [2, 6, 0], atol=1e-12)
    lin = world["a"][:3, :3]  # segment scale compensation: a's world has no scale
    np.testing.assert_allclose(lin[:, 2], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(lin[:, 0], [0, 0, 1], atol=1e-12)
