"""Mirroring per-vertex data through a vertex symmetry map (issue 20 item 7).

A component with an arm tube, a blend shape, a corrective (a sculpt file and
offsets), npz skin weights and per-vertex blendWeights is instanced on the left
and mirrored. The right side's compiled data and posed meshes are compared with a
mirror image built here: the rest tubes come from the procedural kernel along
joint positions written by hand, the partners from a brute-force distance matrix.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from helpers import rigc_in_process
from rigc.api import load
from rigc.errors import SpecError
from rigc.io.meshio import read_mesh, write_mesh
from rigc.kernels.procedural import tube
from rigc.kernels.symmetry import Unpartnered, symmetry_map

M = np.diag([-1.0, 1.0, 1.0])  # the yz plane
PATH_L = np.array([[5.0, 10, 0], [15, 10, 0], [23, 10, 0]])  # arm, elbow, wrist at rest
RADIUS = [2, 1.5, 1]

SPEC = """\
rigc: 1
name: mirrored
components:
  arm:
    body:
      joints:
        - {name: "arm${suffix}", translate: [5, 10, 0]}
        - {name: "elbow${suffix}", parent: "arm${suffix}", translate: [10, 0, 0]}
        - {name: "wrist${suffix}", parent: "elbow${suffix}", translate: [8, 0, 0]}
      meshes:
        - name: "skin${suffix}"
          tube: {along: ["arm${suffix}", "elbow${suffix}", "wrist${suffix}"],
                 radius: [2, 1.5, 1], ringsPerSegment: 3, sides: 8}
      deformers:
        - type: blendShape
          name: "shapes${suffix}"
          mesh: "skin${suffix}"
          targets:
            - {name: puff, weight: 0.7, deltas: [[3, 0.1, 0.2, 0.3], [10, -0.5, 0, 0.25]]}
        - type: corrective
          name: "fix${suffix}"
          mesh: "skin${suffix}"
          targets:
            - {name: bend, pose: {"elbow${suffix}.rotateY": -90}, sculpt: bend_L.obj}
            - {name: lift, pose: {"arm${suffix}.rotateZ": 40}, offsets: [[20, 0.4, 1, 0]]}
        - type: skinCluster
          mesh: "skin${suffix}"
          influences: ["arm${suffix}", "elbow${suffix}", "wrist${suffix}"]
          weights: {file: weights_L.npz}
          method: weightBlended
          blendWeights: [[2, 0.5], [30, 1.0]]
      drivenKeys:
        - driven: "fix${suffix}.bend"
          curves: [{driver: "elbow${suffix}.rotateY", keys: [[0, 0], [-90, 1]], tangents: linear}]
        - driven: "fix${suffix}.lift"
          curves: [{driver: "arm${suffix}.rotateZ", keys: [[0, 0], [40, 1]], tangents: linear}]
instances:
  - {component: arm, suffix: _L, mirror: {plane: yz, replace: [_L, _R]}}
"""


def rest_tubes() -> tuple[np.ndarray, np.ndarray]:
    """(rest L, rest R): the right tube is built along the reflected joint positions."""
    left = np.asarray(tube(PATH_L, RADIUS, 3, 8).vertices, dtype=np.float64)
    right = np.asarray(tube(PATH_L @ M, RADIUS, 3, 8).vertices, dtype=np.float64)
    return left, right


def brute_partner(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """For each right vertex, the left vertex whose reflection is closest (all pairs)."""
    d = np.linalg.norm((left @ M)[None, :, :] - right[:, None, :], axis=-1)
    assert d.min(axis=1).max() < 1e-9  # the rest tubes are exact mirror images
    return np.argmin(d, axis=1)


def dense_shape(op, k: int, count: int) -> np.ndarray:
    out = np.zeros((count, 3))
    lo, hi = op.ptr[k], op.ptr[k + 1]
    out[op.index[lo:hi]] = op.delta[lo:hi]
    return out


def dense_weights(op, count: int, influences: int) -> np.ndarray:
    out = np.zeros((count, influences))
    np.put_along_axis(out, op.index, op.weight, axis=1)
    return out


def by_label(program, label: str):
    return next(op for op in program.ops if op.label == label)


@pytest.fixture(scope="module")
def mirrored(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mirror")
    (folder / "s.yaml").write_text(SPEC)
    left, right = rest_tubes()
    rng = np.random.default_rng(7)
    np.savez(folder / "weights_L.npz", weights=rng.uniform(0.05, 1.0, (len(left), 3)))
    # the workflow: the sculpt pose first (the sculpt does not exist yet), then the sculpt
    code, err = rigc_in_process("pose", "s.yaml", "--at-pose", "fix_L.bend", "-o", "pose.obj",
                                cwd=folder)
    assert code == 0, err
    posed = read_mesh(folder / "pose.skin_L.obj")
    sculpt = posed.vertices.astype(np.float64)
    sculpt[[12, 13, 14]] += [[0, 0.3, 0.1], [0.2, 0.5, 0], [0, 0.3, -0.1]]
    write_mesh(folder / "bend_L.obj", sculpt, posed.faces)
    return load(folder / "s.yaml"), left, right, brute_partner(left, right), sculpt


def test_blend_shape_deltas_are_the_mirror_image(mirrored):
    program, left, right, partner, _ = mirrored
    L = dense_shape(by_label(program, "blendShape shapes_L"), 0, len(left))
    R = dense_shape(by_label(program, "blendShape shapes_R"), 0, len(right))
    assert np.count_nonzero(L.any(axis=1)) == 2
    np.testing.assert_allclose(R, L[partner] @ M, rtol=0, atol=1e-9)


def test_corrective_deltas_are_the_mirror_image(mirrored):
    program, left, right, partner, _ = mirrored
    op_L, op_R = by_label(program, "corrective fix_L"), by_label(program, "corrective fix_R")
    for k in range(2):
        L, R = dense_shape(op_L, k, len(left)), dense_shape(op_R, k, len(right))
        assert np.abs(L).max() > 0.1
        np.testing.assert_allclose(R, L[partner] @ M, rtol=0, atol=1e-9)


def test_skin_weights_and_blend_weights_are_the_mirror_image(mirrored):
    program, left, right, partner, _ = mirrored
    op_L, op_R = by_label(program, "skinCluster skin_L_skinCluster"), \
        by_label(program, "skinCluster skin_R_skinCluster")
    L, R = dense_weights(op_L, len(left), 3), dense_weights(op_R, len(right), 3)
    np.testing.assert_allclose(R, L[partner], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(op_R.blend, op_L.blend[partner])
    assert op_L.blend[2] == 0.5 and op_L.blend[30] == 1.0


@pytest.mark.parametrize("pose", [{}, {"elbow.rotateY": -90}, {"arm.rotateZ": 40},
                                  {"elbow.rotateY": -55, "arm.rotateZ": 25, "wrist.rotateX": 30}])
def test_posed_right_side_is_the_mirror_image_of_the_left(mirrored, pose):
    program, _, _, partner, _ = mirrored
    both = {f"{k.split('.')[0]}{s}.{k.split('.')[1]}": v for k, v in pose.items()
            for s in ("_L", "_R")}
    r = program.evaluate([1.0], both)
    L, R = r.meshes["skin_L"][0], r.meshes["skin_R"][0]
    np.testing.assert_allclose(R, L[partner] @ M, rtol=0, atol=1e-9)


def test_at_the_sculpt_pose_both_sides_give_the_sculpt(mirrored):
    program, _, _, partner, sculpt = mirrored
    r = program.evaluate([1.0], {"elbow_L.rotateY": -90, "elbow_R.rotateY": -90})
    np.testing.assert_allclose(r.meshes["skin_L"][0], sculpt, rtol=0, atol=1e-5)  # obj digits
    np.testing.assert_allclose(r.meshes["skin_R"][0], sculpt[partner] @ M, rtol=0, atol=1e-5)


def test_the_mirror_pass_writes_the_source_mesh_and_mirrors_the_pose(tmp_path):
    import yaml

    from rigc.nodes.mirroring import kind_mirror
    from rigc.spec.components import expanded_yaml

    (tmp_path / "s.yaml").write_text(SPEC)
    data = yaml.safe_load(expanded_yaml(tmp_path / "s.yaml", kind_mirror()))
    fix_R = next(d for d in data["deformers"] if d.get("name") == "fix_R")
    assert fix_R["mirror"] == {"mesh": "skin_L", "plane": "yz", "replace": [["_L", "_R"]]}
    assert fix_R["targets"][0]["pose"] == {"elbow_R.rotateY": -90}
    assert fix_R["targets"][0]["sculpt"] == "bend_L.obj"  # a file name is not renamed
    assert "mirror" not in next(d for d in data["deformers"] if d.get("name") == "fix_L")


def test_symmetry_map_finds_a_permutation_and_reports_the_unpartnered():
    left, right = rest_tubes()
    partner = symmetry_map(left, right, "yz", 1e-9)
    np.testing.assert_array_equal(partner, brute_partner(left, right))
    bent = right.copy()
    bent[[4, 9]] += [[0, 0.01, 0], [0, 0, 0.03]]
    with pytest.raises(Unpartnered) as info:
        symmetry_map(left, bent, "yz", 1e-3)
    assert (info.value.count, info.value.total, info.value.vertex) == (2, len(right), 9)
    assert info.value.worst == pytest.approx(0.03, abs=1e-12)


def test_meshes_that_are_not_mirror_images_are_a_located_error(tmp_path):
    body = textwrap.dedent("""\
        rigc: 1
        name: t
        joints: [{name: a}, {name: b, parent: a, translate: [4, 0, 0]}]
        meshes:
          - {name: left, grid: {size: [2, 2], divisions: [2, 2], center: [3, 0, 0]}}
          - {name: right, grid: {size: [2, 2], divisions: [2, 2], center: [-3, 0.01, 0]}}
        deformers:
          - type: blendShape
            mesh: right
            mirror: {mesh: left, tolerance: 0.001}
            targets: [{name: t, deltas: [[0, 1, 0, 0]]}]
        """)
    (tmp_path / "t.yaml").write_text(body)
    with pytest.raises(SpecError) as info:
        load(tmp_path / "t.yaml")
    assert info.value.mark.line == 10
    assert info.value.message.startswith(
        "mirror: 9 of 9 vertices of mesh 'right' have no mirror partner on mesh 'left' across "
        "the yz plane within 0.001 (the worst, vertex ")
    assert "is 0.01 from the nearest" in info.value.message


@pytest.mark.parametrize("deformer, message, line", [
    ('{type: jiggle, mesh: "skin${suffix}", weights: [[0, 1.0]]}',
     "jiggle weights: per-vertex data cannot be mirrored yet", 9),
    ('{type: skinSliding, mesh: "skin${suffix}"}',
     "mirroring is not defined for 'skinSliding' deformers yet", 9),
])
def test_kinds_without_a_mirror_are_located_errors(tmp_path, deformer, message, line):
    """A kind's hook refuses what it cannot mirror; a kind without a hook is refused."""
    (tmp_path / "s.yaml").write_text(textwrap.dedent(f"""\
        rigc: 1
        name: t
        components:
          c:
            body:
              joints: [{{name: "a${{suffix}}", translate: [2, 0, 0]}}, {{name: "b${{suffix}}", parent: "a${{suffix}}", translate: [3, 0, 0]}}]
              meshes: [{{name: "skin${{suffix}}", tube: {{along: ["a${{suffix}}", "b${{suffix}}"], radius: 1, ringsPerSegment: 2, sides: 4}}}}]
              deformers:
                - {deformer}
        instances: [{{component: c, suffix: _L, mirror: true}}]
        """))
    with pytest.raises(SpecError) as info:
        load(tmp_path / "s.yaml")
    assert info.value.message.startswith(message)
    assert info.value.mark.line == line


QUAT = """\
rigc: 1
name: q
frames: "1:10"
components:
  c:
    body:
      joints:
        - {name: "a${suffix}", translate: [2, 0, 0]}
        - {name: "b${suffix}", parent: "a${suffix}", translate: [3, 0, 0], rotateInterpolation: quaternion}
      transforms:
        - {name: "ctl${suffix}", type: locator, translate: [4, 2, 0], rotateInterpolation: quaternion}
      animation:
        NODE.rotate: {keys: [[1, [0, 0, 0, 1]], [10, [0.5, 0.5, 0, 0.7071067811865476]]]}
instances: [{component: c, suffix: _L, mirror: true}]
"""


def test_quaternion_curves_mirror_on_joints_and_are_refused_on_root_controls(tmp_path):
    """A mirrored joint's rotation is the same rotation (Maya's behaviour mirror), so its
    quaternion keys carry over; a root control's would need conjugating: refused."""
    path = tmp_path / "q.yaml"
    path.write_text(QUAT.replace("NODE", 'b${suffix}'))
    r = load(path).evaluate([1.0, 5.0, 10.0])
    for k in range(3):
        local_L = np.linalg.inv(r.matrices["a_L"][k]) @ r.matrices["b_L"][k]
        local_R = np.linalg.inv(r.matrices["a_R"][k]) @ r.matrices["b_R"][k]
        np.testing.assert_allclose(local_R[:3, :3], local_L[:3, :3], rtol=0, atol=1e-12)
    path.write_text(QUAT.replace("NODE", 'ctl${suffix}'))
    with pytest.raises(SpecError) as info:
        load(path)
    assert info.value.message.startswith(
        "cannot mirror the quaternion rotation curve 'ctl_R.rotate' of a mirrored root control")
    assert info.value.mark.line == 13 and info.value.mark.via.line == 14  # the instance


def test_mirrored_keys_scale_their_stated_slopes():
    """y -> s_y·y, x -> s_x·x: a stated slope dy/dx becomes (s_y / s_x)·dy/dx; a tangent
    rule is a rule, not a number."""
    from rigc.nodes.animation import mirror_key
    assert mirror_key((3.0, 2.0, 0.5, -0.25), 1.0, 0.0, -1.0, 0.0) == (3.0, -2.0, -0.5, 0.25)
    assert mirror_key((3.0, 2.0, 0.5, -0.25), -1.0, 0.0, -1.0, 0.0) == (-3.0, -2.0, 0.5, -0.25)
    assert mirror_key((3.0, 2.0, "linear"), 1.0, 0.0, -1.0, 180.0) == (3.0, 178.0, "linear")
