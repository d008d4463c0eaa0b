"""The corrective workflow (issue 20 item 6): pose -> sculpt -> corrective -> check.

The rig is a capsule skinned rigidly to joint `b` (one influence), so at any pose
the skinned mesh is b's rotation about b's pivot applied to the rest points: a
closed form computed here with numpy, independent of rigc's skinning.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from helpers import rigc, rigc_in_process
from rigc.api import load
from rigc.io.meshio import read_mesh, write_mesh
from rigc.kernels.procedural import capsule

PIVOT = np.array([10.0, 0.0, 0.0])  # b's rest world position
ANGLE = 90.0  # the target's pose: b.rotateZ

SPEC = """\
rigc: 1
name: sculpted
frames: "1:10"
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, capsule: {radius: 1, length: 4, axis: x, center: [14, 0, 0], rings: 3, sides: 8}}
deformers:
  - type: corrective
    name: fix
    mesh: m
    targets:
      - {name: bend, pose: {b.rotateZ: 90}, sculpt: bend.obj}
  - {type: skinCluster, mesh: m, influences: [b]}
drivenKeys:
  - driven: fix.bend
    curves: [{driver: b.rotateZ, keys: [[0, 0], [90, 1]], tangents: linear}]
animation:
  a.rotateZ: {keys: [[1, 30], [10, 60]]}
  b.rotateX: {keys: [[1, 45], [10, 0]]}
"""


def rest_points() -> np.ndarray:
    return np.asarray(capsule(1.0, 4.0, "x", 3, 8, center=[14, 0, 0]).vertices, dtype=np.float64)


def rz(degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def at_pose(points: np.ndarray) -> np.ndarray:
    """Rest points moved with b turned ANGLE about Z at its pivot (a held at rest)."""
    return (points - PIVOT) @ rz(ANGLE).T + PIVOT


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "s.yaml").write_text(SPEC)
    return tmp_path


def test_at_pose_writes_the_mesh_to_sculpt_on_before_the_sculpt_exists(folder):
    code, err = rigc_in_process("pose", "s.yaml", "--at-pose", "fix.bend", "-o", "pose.obj",
                                cwd=folder)
    assert code == 0, err
    assert "s.yaml:14:53: warning: corrective 'fix' target 'bend': sculpt 'bend.obj' does " \
           "not exist yet" in err
    got = read_mesh(folder / "pose.obj").vertices
    # the pose applied, a.rotateZ and b.rotateX (animated) at rest, not at frame 1's 30 / 45
    np.testing.assert_allclose(got, at_pose(rest_points()), rtol=0, atol=1e-5)
    assert not (folder / "bend.obj").exists()
    # a plain pose still needs the sculpt: the missing file stays an error there
    code, err = rigc_in_process("pose", "s.yaml", "--frame", "1", "-o", "p1.obj", cwd=folder)
    assert code == 2 and "s.yaml:14:53: error: mesh file 'bend.obj' not found" in err


def test_the_loop_reproduces_the_sculpt_and_at_pose_switches_the_corrective_off(folder):
    rigc_in_process("pose", "s.yaml", "--at-pose", "fix.bend", "-o", "pose.obj", cwd=folder)
    base = read_mesh(folder / "pose.obj")
    sculpt = base.vertices.astype(np.float64)
    sculpt[3] += [0.0, 0.4, 0.2]  # the sculptor's fix, in world space at the pose
    write_mesh(folder / "bend.obj", sculpt, base.faces)
    program = load(folder / "s.yaml")
    hold = {"a.rotateZ": 0, "b.rotateX": 0}
    posed = program.evaluate([1], {**hold, "b.rotateZ": ANGLE}).meshes["m"][0]
    np.testing.assert_allclose(posed, sculpt, rtol=0, atol=1e-5)
    rest = program.evaluate([1], {**hold, "b.rotateZ": 0}).meshes["m"][0]
    np.testing.assert_allclose(rest, rest_points(), rtol=0, atol=1e-5)
    # with the sculpt made, --at-pose still gives the mesh without the corrective
    code, err = rigc_in_process("pose", "s.yaml", "--at-pose", "fix.bend", "-o", "again.obj",
                                cwd=folder)
    assert code == 0 and "warning" not in err
    np.testing.assert_allclose(read_mesh(folder / "again.obj").vertices, at_pose(rest_points()),
                               rtol=0, atol=1e-5)


def test_build_warns_about_a_sculpt_made_at_another_pose(folder):
    rest = rest_points()
    faces = capsule(1.0, 4.0, "x", 3, 8, center=[14, 0, 0]).faces
    write_mesh(folder / "bend.obj", rest, faces)  # sculpted on the rest mesh, not at the pose
    proc = rigc("build", "s.yaml", "-o", "out", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    # the farthest vertex: the capsule's tip (rest x = 17) against its place at the pose
    reach = np.linalg.norm(rest - at_pose(rest), axis=1)
    size = np.linalg.norm(np.ptp(rest, axis=0))
    worst = int(np.argmax(reach))
    assert reach[worst] / size > 0.1
    assert (f"s.yaml:14:53: warning: corrective 'fix' target 'bend': sculpt 'bend.obj' moves "
            f"vertex {worst} by {reach[worst]:.4g} ({reach[worst] / size:.2f} × the mesh's size "
            f"{size:.4g}") in proc.stdout
    assert (folder / "out" / "s.rigc").exists()


def test_a_sculpt_with_the_wrong_vertex_count_stays_an_error(folder):
    points = rest_points()[:-1]
    write_mesh(folder / "bend.obj", points, np.array([[0, 1, 2]]))
    code, err = rigc_in_process("build", "s.yaml", "-o", "out", cwd=folder)
    assert code == 2
    assert f"'bend.obj' has {len(points)} vertices but mesh 'm' has {len(points) + 1}" in err


@pytest.mark.parametrize("address,message", [
    ("fix", "--at-pose expects DEFORMER.TARGET"),
    ("fox.bend", "'fox' is not a corrective of this rig (did you mean 'fix'?)"),
    ("fix.bent", "corrective 'fix' has no target 'bent' (its targets: bend)"),
])
def test_bad_at_pose_addresses_are_clear_errors(folder, address, message):
    code, err = rigc_in_process("pose", "s.yaml", "--at-pose", address, "-o", "p.obj",
                                cwd=folder)
    assert code == 2 and message in err, err


def test_pose_without_frame_or_at_pose_is_an_error(folder):
    code, err = rigc_in_process("pose", "s.yaml", "-o", "p.obj", cwd=folder)
    assert code == 2 and "pose needs --frame (or --at-pose)" in err
