"""The capstone creature (specs/creature.yaml): components, mirroring, IK, the walk cycle.

Run as a script, it regenerates the beast torso shape the spec references.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from rigc.api import load

SPECS = Path(__file__).resolve().parent.parent / "specs"
CREATURE = SPECS / "creature.yaml"
BEAST = SPECS / "creature_beast_torso.obj"

# the torso tube at rest: spine_1..spine_5, chest, neck (world positions, by hand)
TORSO_PATH = np.array([[0, 100, 0], [0, 107.5, 0], [0, 115, 0], [0, 122.5, 0], [0, 130, 0],
                       [0, 134, 0], [0, 149, 0]], float)
TORSO_RADIUS = [14, 15.5, 16, 15, 14, 12, 5.5]


def beast_torso() -> tuple[np.ndarray, np.ndarray]:
    """The beast's torso, in the torso tube's vertex order: bulkier, hunched, raised."""
    from rigc.kernels.procedural import tube
    mesh = tube(TORSO_PATH, TORSO_RADIUS, 3, 16, True)
    v = np.array(mesh.vertices, float)
    s = np.clip((v[:, 1] - 100) / 49, 0, 1)
    out = np.column_stack([v[:, 0] * 1.25, v[:, 1] + 4 * s, v[:, 2] * 1.25 + 8 * s ** 2])
    return out, np.asarray(mesh.faces)


def write_beast_torso(path: Path = BEAST) -> None:
    from rigc.io.meshio import write_mesh
    write_mesh(path, *beast_torso())


def copy_creature(folder: Path, walk: bool = True, corrective: bool = True) -> Path:
    """A copy of the creature's files, optionally with the walk or the correctives emptied
    (the elbow sculpt once it exists)."""
    for name in ("creature.yaml", BEAST.name) + ((SCULPT.name,) if SCULPT.exists() else ()):
        shutil.copy(SPECS / name, folder / name)
    shutil.copytree(SPECS / "parts", folder / "parts")
    if not walk:
        (folder / "parts" / "walk.yaml").write_text("animation: {}\n")
    if not corrective:
        (folder / "parts" / "elbow_corrective.yaml").write_text(
            "components: {elbow_corrective: {body: {}}}\n")
    return folder / "creature.yaml"


BULGE = 1.2  # cm, the bicep bulge's peak height at the sculpt pose


def bulge_offsets(mesh: np.ndarray, shoulder: np.ndarray, elbow: np.ndarray) -> np.ndarray:
    """(V, 3) bind-space deltas: a radial bump on the upper arm's +Z (bicep) side."""
    axis = (elbow - shoulder) / np.linalg.norm(elbow - shoulder)
    rel = mesh - shoulder
    along = rel @ axis / np.linalg.norm(elbow - shoulder)
    radial = rel - np.outer(rel @ axis, axis)
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
    front = np.clip(radial[:, 2], 0, None) ** 2
    height = BULGE * np.exp(-((along - 0.6) / 0.18) ** 2) * front
    return np.where(height[:, None] > 0.01, height[:, None] * radial, 0.0)


SCULPT = SPECS / "creature_elbow_sculpt_L.ply"
SCULPT_POSE = {"elbow_L.rotateY": -90}  # parts/elbow_corrective.yaml's target pose


def elbow_sculpt(at_pose, rest) -> np.ndarray:
    """(V, 3) the left bicep bulge's sculpt: the arm skin at the sculpt pose (`at_pose`, a
    Result of it: the elbow bent 90°, the corrective off) plus a radial bump on the upper
    arm, laid out on the rest arm (`rest`, a Result): the bent forearm's vertices that come
    near the bicep are not bumped, and the upper arm does not turn with the elbow."""
    m = rest.matrices
    bump = bulge_offsets(rest.meshes["arm_skin_L"][0].astype(float), m["arm_L"][0][:3, 3],
                         m["elbow_L"][0][:3, 3])
    return at_pose.meshes["arm_skin_L"][0].astype(float) + bump


def write_elbow_sculpt(path: Path = SCULPT) -> None:
    """The sculptor's step of the corrective workflow, done by a script: `rigc pose
    --at-pose elbow_corrective_L.bicep_bulge` (the sculpt need not exist), plus the bump."""
    from rigc.commands.sculpt_pose import sculpt_pose
    from rigc.io.meshio import write_mesh

    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        spec = copy_creature(Path(tmp))
        program, overrides, frame = sculpt_pose(str(spec), "elbow_corrective_L.bicep_bulge",
                                                None, None, {})
        result = program.evaluate([frame], overrides)
        rest = program.evaluate([frame], {**overrides, "elbow_L.rotateY": 0})
    faces = next(m.faces for m in program.meshes if m.name == "arm_skin_L")
    write_mesh(path, elbow_sculpt(result, rest), faces)


@pytest.fixture(scope="module")
def creature():
    return load(CREATURE)


@pytest.fixture(scope="module")
def rest_program(tmp_path_factory):
    """The creature with its walk swapped out: every channel at its rest value."""
    return load(copy_creature(tmp_path_factory.mktemp("creature"), walk=False))


def test_beast_torso_file_is_the_generated_shape():
    from rigc.io.meshio import read_mesh
    v, f = beast_torso()
    shipped = read_mesh(BEAST)
    np.testing.assert_allclose(shipped.vertices, v, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(shipped.faces, f)


def test_builds_with_both_sides(creature):
    names = set(creature.transforms)
    for base in ("clav", "scapula", "sh_12", "elbow", "twist_1", "wrist", "bicep", "hip", "knee",
                 "ankle", "leg_ik", "knee_pole", "clav_pole"):
        assert {f"{base}_L", f"{base}_R"} <= names, base


PAIRS = ["clav_end", "scapula", "arm", "elbow", "wrist", "hand", "twist_2", "sh_6", "sh_12",
         "bicep_belly", "hip", "knee", "ankle", "ball", "knee_pole", "clav_pole"]


def test_mirrored_sides_are_mirror_images_at_rest(rest_program):
    r = rest_program.evaluate([1.0])
    for base in PAIRS:
        left = r.matrices[f"{base}_L"][0][:3, 3]
        right = r.matrices[f"{base}_R"][0][:3, 3]
        assert left[0] > 1, base  # the left side really is on +X
        np.testing.assert_allclose(right, left * [-1, 1, 1], rtol=0, atol=1e-9, err_msg=base)
    # and the arm skins: the same surface reflected
    from scipy.spatial import cKDTree
    mesh_L, mesh_R = r.meshes["arm_skin_L"][0], r.meshes["arm_skin_R"][0]
    dist, _ = cKDTree(mesh_R).query(mesh_L * [-1, 1, 1])
    assert dist.max() < 1e-4  # float32 meshes


def test_hand_written_handle_values_at_rest_match_the_mirror(rest_program):
    """Rest handles sit on the ankles, mirrored (the default translate)."""
    r = rest_program.evaluate([1.0])
    np.testing.assert_allclose(r.matrices["leg_ik_L"][0][:3, 3], [10, 8, 0], atol=1e-5)
    np.testing.assert_allclose(r.matrices["leg_ik_R"][0][:3, 3], [-10, 8, 0], atol=1e-5)


FRAMES = np.array([1.0, 5.0, 10.0, 13.0, 19.0, 22.5, 40.0])


def test_leg_ik_reaches_the_animated_handles(creature):
    r = creature.evaluate(FRAMES)
    for side, x in (("_L", 10.0), ("_R", -10.0)):
        handle = r.matrices[f"leg_ik{side}"][:, :3, 3]
        ankle = r.matrices[f"ankle{side}"][:, :3, 3]
        np.testing.assert_allclose(ankle, handle, rtol=0, atol=1e-6)
        np.testing.assert_allclose(handle[:, 0], x, atol=1e-12)
    # the keys by hand: left foot planted at z = 28 over frames 1..13, one cycle later + 112
    left = creature.evaluate([1.0, 13.0, 25.0, 37.0]).matrices["leg_ik_L"][:, :3, 3]
    np.testing.assert_allclose(left[:, 2], [28, 28, 140, 140], atol=1e-9)
    np.testing.assert_allclose(left[:, 1], 8, atol=1e-9)


def test_ik_blend_zero_gives_the_fk_keys(creature):
    """ikBlend 0: the hip's own key (rotateZ 20 at frame 1) under the pelvis."""
    fk = creature.evaluate([1.0], {"leg_ik_L.ikBlend": 0})
    ik = creature.evaluate([1.0])
    assert np.abs(fk.matrices["ankle_L"][0][:3, 3] - ik.matrices["ankle_L"][0][:3, 3]).max() > 1
    hip = fk.matrices["hip_L"][0]
    pelvis = fk.matrices["pelvis"][0]
    local = np.linalg.inv(pelvis) @ hip
    # hip local = T · JO · Rz(20): its X axis is JO's X turned 20° about JO's Z
    from scipy.spatial.transform import Rotation
    jo = Rotation.from_euler("xyz", [-90, -3.814075, -90], degrees=True).as_matrix()
    rz = Rotation.from_euler("z", 20, degrees=True).as_matrix()
    np.testing.assert_allclose(local[:3, :3], jo @ rz, atol=1e-9)
    np.testing.assert_allclose(local[:3, 3], [10, -3, 0], atol=1e-9)


def test_walk_cycle_repeats_with_the_forward_travel(creature):
    """Frame f + 24 is frame f moved 112 cm forward (beast blend held at 0; no jiggle)."""
    frames = np.array([1.0, 4.0, 9.5, 13.0, 20.0])
    pose = {"beast.blend": 0}
    a = creature.evaluate(frames, pose)
    b = creature.evaluate(frames + 24, pose)
    shift = np.array([0, 0, 112.0])
    for name in ("pelvis", "spine_5", "chest", "head", "wrist_L", "twist_1_R", "sh_12_L",
                 "ankle_R", "ball_L", "scapula_R", "bicep_L"):
        A, B = a.matrices[name], b.matrices[name]
        np.testing.assert_allclose(B[:, :3, 3], A[:, :3, 3] + shift, rtol=0, atol=1e-6,
                                   err_msg=name)
        np.testing.assert_allclose(B[:, :3, :3], A[:, :3, :3], rtol=0, atol=1e-9, err_msg=name)
    for mesh in ("arm_skin_L", "leg_skin_R", "bicep_R_mesh", "hips"):
        np.testing.assert_allclose(b.meshes[mesh], a.meshes[mesh] + shift, rtol=0, atol=1e-3,
                                   err_msg=mesh)


def test_elbow_sculpt_file_is_the_generated_shape(rest_program):
    """The shipped sculpt is the bump on the arm at the sculpt pose (walk removed: every
    channel at its static value, as --at-pose holds them), the corrective off."""
    from rigc.io.meshio import read_mesh
    at_pose = rest_program.evaluate([1.0], {**SCULPT_POSE, "elbow_corrective_L.envelope": 0})
    np.testing.assert_allclose(read_mesh(SCULPT).vertices,
                               elbow_sculpt(at_pose, rest_program.evaluate([1.0])), rtol=0,
                               atol=1e-9)


def test_elbow_correctives_are_mirror_images_and_driven_by_the_elbow(tmp_path, rest_program):
    from rigc.io.meshio import read_mesh
    plain = load(copy_creature(tmp_path, walk=False, corrective=False))
    bent = {"elbow_L.rotateY": -90, "elbow_R.rotateY": -90}
    with_, without = rest_program.evaluate([1.0], bent), plain.evaluate([1.0], bent)
    # at its pose the left arm is its sculpt
    np.testing.assert_allclose(with_.meshes["arm_skin_L"][0], read_mesh(SCULPT).vertices,
                               rtol=0, atol=1e-9)
    bulge = {s: with_.meshes[f"arm_skin{s}"][0] - without.meshes[f"arm_skin{s}"][0]
             for s in ("_L", "_R")}
    assert 0.8 < np.linalg.norm(bulge["_L"], axis=1).max() <= BULGE
    from scipy.spatial import cKDTree
    rest = rest_program.evaluate([1.0])
    _, match = cKDTree(rest.meshes["arm_skin_R"][0]).query(rest.meshes["arm_skin_L"][0] * [-1, 1, 1])
    np.testing.assert_allclose(bulge["_R"][match], bulge["_L"] * [-1, 1, 1], rtol=0, atol=1e-9)
    # half way the driven key gives half the bulge on both sides (one linear target)
    half = {"elbow_L.rotateY": -45, "elbow_R.rotateY": -45}
    off = {**half, "elbow_corrective_L.envelope": 0, "elbow_corrective_R.envelope": 0}
    d = rest_program.evaluate([1.0], half).meshes["arm_skin_R"][0] - \
        rest_program.evaluate([1.0], off).meshes["arm_skin_R"][0]
    assert np.linalg.norm(d, axis=1).max() > 0.3
    # at rest the driven key holds it off
    np.testing.assert_allclose(rest.meshes["arm_skin_L"], plain.evaluate([1.0]).meshes["arm_skin_L"],
                               atol=0)


if __name__ == "__main__":
    write_beast_torso()
    if sys.argv[1:] == ["--corrective"]:
        write_elbow_sculpt()
