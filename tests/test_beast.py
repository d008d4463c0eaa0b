"""Human to beast (issue 6): the blended mesh and skeleton against an independent FK + LBS."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from helpers import ROOT, rigc, spec
from rigc.api import load
from rigc.errors import SpecError
from rigc.kernels.procedural import tube

SPEC = ROOT / "specs/human_to_beast.yaml"
NAMES = ["shoulder", "elbow", "wrist", "hand"]
HUMAN_T = np.array([[0, 140, 0], [30, 0, 0], [26, 0, 0], [8, 0, 0]], dtype=float)
BEAST_T = np.array([[0, 150, 0], [38, 0, 0], [34, 0, 0], [13, 0, 0]], dtype=float)
BEAST_JO_Z = np.array([0.0, 0.0, -20.0, 0.0])  # only the wrist's orient changes, about Z
REST_POSE = {"shoulder.rotateZ": 0, "elbow.rotateY": 0, "wrist.rotateX": 0}


def read_obj(path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.array(rows, dtype=np.float64)


@pytest.fixture(scope="module")
def rig():
    p = load(SPEC)
    human = tube(np.cumsum(HUMAN_T, axis=0), [5, 4, 3, 2.5], 8, 16).vertices
    beast = read_obj(ROOT / "specs/human_to_beast_beast.obj")
    skin = next(op for op in p.ops if op.OPCODE == "skinCluster")
    return p, human, beast, skin


def skeleton(t: float, rotations: dict[str, tuple[float, float, float]]) -> np.ndarray:
    """World matrices (4,4,4) of the chain with proportions blended by t: translations
    lerped, the wrist's orient slerped (about one axis: Rz(t × -20°)), then rotated."""
    out, parent = [], np.eye(4)
    for i, name in enumerate(NAMES):
        local = np.eye(4)
        local[:3, 3] = (1 - t) * HUMAN_T[i] + t * BEAST_T[i]
        jo = Rotation.from_euler("z", t * BEAST_JO_Z[i], degrees=True)
        rot = Rotation.from_euler("xyz", rotations.get(name, (0, 0, 0)), degrees=True)
        local[:3, :3] = (jo * rot).as_matrix()
        parent = parent @ local
        out.append(parent)
    return np.array(out)


def skinned(skin, worlds, binds, points) -> np.ndarray:
    mats = worlds @ np.linalg.inv(binds)
    hom = np.c_[points, np.ones(len(points))]
    return sum(skin.weight[:, k, None] * np.einsum("vij,vj->vi", mats[skin.index[:, k], :3], hom)
               for k in range(skin.index.shape[1]))


@pytest.mark.parametrize("t", [0.0, 0.25, 0.6, 1.0])
def test_at_the_rest_pose_the_output_is_the_blended_mesh(rig, t):
    p, human, beast, _ = rig
    res = p.evaluate([1], {**REST_POSE, "beast.blend": t})
    np.testing.assert_allclose(res.meshes["arm_skin"][0], (1 - t) * human + t * beast, atol=1e-9)
    np.testing.assert_allclose(np.array([res.matrices[n][0] for n in NAMES]), skeleton(t, {}),
                               atol=1e-9)


def test_the_animated_blend_over_a_batch_of_frames(rig):
    p, human, beast, _ = rig
    frames = np.array([1.0, 10.0, 24.5, 48.0])
    out = p.evaluate(frames, REST_POSE).meshes["arm_skin"]
    t = (frames - 1) / 47  # beast.blend is keyed linearly from 0 (frame 1) to 1 (frame 48)
    expected = (1 - t)[:, None, None] * human + t[:, None, None] * beast
    np.testing.assert_allclose(out, expected, atol=1e-9)


@pytest.mark.parametrize("t", [0.0, 0.6, 1.0])
def test_posed_skin_is_the_blended_mesh_skinned_by_the_blended_skeleton(rig, t):
    p, human, beast, skin = rig
    angles = {"shoulder": (0, 0, 30), "elbow": (0, -70, 0), "wrist": (40, 0, 0)}
    pose = {"shoulder.rotateZ": 30, "elbow.rotateY": -70, "wrist.rotateX": 40, "beast.blend": t}
    res = p.evaluate([1], pose)
    worlds = skeleton(t, angles)
    np.testing.assert_allclose(np.array([res.matrices[n][0] for n in NAMES]), worlds, atol=1e-9)
    expected = skinned(skin, worlds, skeleton(t, {}), (1 - t) * human + t * beast)
    np.testing.assert_allclose(res.meshes["arm_skin"][0], expected, atol=1e-9)


def test_another_mesh_on_the_blended_skeleton_is_not_transformed_twice(tmp_path):
    data = yaml.safe_load(SPEC.read_text())
    data["meshes"].append({"name": "band", "capsule": {"radius": 5, "length": 4,
                                                        "center": [30, 140, 0]}})
    data["deformers"].append({"type": "skinCluster", "mesh": "band",
                              "influences": ["elbow", "wrist"]})
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(data))
    shutil.copy(ROOT / "specs/human_to_beast_beast.obj", tmp_path)
    p = load(tmp_path / "t.yaml")
    rest = p.evaluate([1]).meshes["band"][0]
    np.testing.assert_allclose(p.evaluate([1], {**REST_POSE, "beast.blend": 0.7}).meshes["band"][0],
                               rest, atol=1e-9)


CHAIN = """
joints:
  - {name: a}
  - {name: b, parent: a, translate: [4, 0, 0]}
transforms:
  - {name: loc, type: locator}
meshes:
  - {name: m, grid: {size: [4, 2], divisions: [4, 2], plane: xy}}
"""


@pytest.mark.parametrize("body,message", [
    ("{type: humanToBeast, name: x, mesh: m, beastMesh: small.obj, joints: {b: {translate: [5, 0, 0]}}}",
     "'small.obj' has 4 vertices but mesh 'm' has 15"),
    ("{type: humanToBeast, name: x, mesh: m, beastMesh: small.obj, joints: {loc: {jointOrient: [0, 0, 5]}}}",
     "has no jointOrient"),
    ("{type: humanToBeast, name: x, mesh: m, beastMesh: small.obj, joints: {b: {}}}",
     "needs 'translate' and/or 'jointOrient'"),
])
def test_bad_beasts_are_located_errors(tmp_path, body, message):
    (tmp_path / "small.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    with pytest.raises(SpecError, match=message):
        spec(tmp_path, CHAIN + f"""
deformers:
  - {body}
""")


def test_the_beast_must_come_before_the_skin_cluster(tmp_path):
    (tmp_path / "t.yaml").write_text("rigc: 1\nname: t\n" + CHAIN + """
deformers:
  - {type: skinCluster, mesh: m, influences: [a, b]}
  - {type: humanToBeast, name: x, mesh: m, beastMesh: m.obj, joints: {b: {translate: [5, 0, 0]}}}
""")
    proc = rigc("build", tmp_path / "t.yaml", "-o", tmp_path / "out")
    assert proc.returncode == 2 and "list it before the skin cluster" in proc.stderr
