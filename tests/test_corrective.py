"""Corrective shapes and pose readers (issue 6), against an independent skinning."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator

from helpers import ROOT, spec
from rigc.api import load
from rigc.errors import SpecError
from rigc.kernels.procedural import tube


def read_obj(path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.array(rows, dtype=np.float64)


def blended(skin, worlds: np.ndarray, binds: np.ndarray) -> np.ndarray:
    """Per-vertex Σ w M (V, 3, 4) computed here, from the skin cluster's weights."""
    mats = worlds @ np.linalg.inv(binds)
    return sum(skin.weight[:, k, None, None] * mats[skin.index[:, k], :3]
               for k in range(skin.index.shape[1]))


def lbs(a: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.einsum("vij,vj->vi", a[..., :3], points) + a[..., 3]


def skin_of(program):
    return next(op for op in program.ops if op.OPCODE == "skinCluster")


def worlds_at(program, names, overrides):
    res = program.evaluate([1], overrides)
    return np.array([res.matrices[n][0] for n in names])


ARM = ["shoulder", "elbow", "wrist", "hand"]


@pytest.fixture(scope="module")
def elbow():
    p = load(ROOT / "specs/elbow_corrective.yaml")
    rest = tube(np.array([[0, 140, 0], [30, 140, 0], [56, 140, 0], [64, 140, 0.0]]),
                [5, 4, 3, 2.5], 8, 16).vertices
    binds = worlds_at(p, ARM, {})
    a90 = blended(skin_of(p), worlds_at(p, ARM, {"arm_ctrl.elbowBend": 90}), binds)
    sculpt = read_obj(ROOT / "specs/elbow_corrective_sculpt.obj")
    delta = np.linalg.solve(a90[..., :3], (sculpt - lbs(a90, rest))[..., None])[..., 0]
    return p, rest, binds, sculpt, delta


def test_at_the_sculpt_pose_the_output_is_the_sculpt(elbow):
    p, _, _, sculpt, delta = elbow
    out = p.evaluate([1], {"arm_ctrl.elbowBend": 90}).meshes["arm_skin"][0]
    np.testing.assert_allclose(out, sculpt, atol=1e-6)
    assert np.abs(delta).max() > 0.5  # the sculpt does change the arm
    assert p.summary["correctives"]["arm_correctives"]["singular_vertices"] == 0


def test_at_the_rest_pose_the_corrective_contributes_nothing(elbow):
    p, rest, *_ = elbow
    out = p.evaluate([1]).meshes["arm_skin"][0]
    np.testing.assert_allclose(out, rest, atol=1e-9)
    rolled = p.evaluate([1], {"shoulder.rotateZ": 40, "wrist.rotateX": 70}).meshes["arm_skin"][0]
    off = p.evaluate([1], {"shoulder.rotateZ": 40, "wrist.rotateX": 70,
                           "arm_correctives.envelope": 0}).meshes["arm_skin"][0]
    np.testing.assert_allclose(rolled, off, atol=1e-12)  # elbow straight: the key gives 0


@pytest.mark.parametrize("bend,weight", [(45, 0.5), (30, 1 / 3), (81, 0.9)])
def test_partway_through_the_driven_key_the_delta_is_the_curve_value_times_the_delta(
        elbow, bend, weight):
    p, rest, binds, _, delta = elbow
    a = blended(skin_of(p), worlds_at(p, ARM, {"arm_ctrl.elbowBend": bend}), binds)
    out = p.evaluate([1], {"arm_ctrl.elbowBend": bend}).meshes["arm_skin"][0]
    np.testing.assert_allclose(out, lbs(a, rest + weight * delta), atol=1e-9)


TWO_JOINTS = """
joints:
  - {name: a}
  - {name: b, translate: [4, 0, 0]}
meshes:
  - {name: m, grid: {size: [8, 2], divisions: [8, 2], plane: xy}}
"""


def rig(tmp_path, *parts: str, name: str = "t.yaml"):
    return spec(tmp_path, "".join(textwrap.dedent(x) for x in parts), name)


def test_targets_on_together_still_reproduce_each_sculpt(tmp_path):
    p = rig(tmp_path, TWO_JOINTS, """
        deformers:
          - type: corrective
            name: c
            mesh: m
            targets:
              - {name: full, pose: {b.rotateZ: 90}, offsets: [[5, 0.3, 0.2, 0.1], [6, 0, 0, 1]]}
              - {name: half, pose: {b.rotateZ: 45}, offsets: [[6, 0.5, 0, 0], [16, 0, 1, 0]]}
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {along: [a, b]}}
        drivenKeys:
          - driven: c.full
            curves: [{driver: b.rotateZ, keys: [[0, 0], [90, 1]], tangents: linear}]
          - driven: c.half
            curves: [{driver: b.rotateZ, keys: [[0, 0], [45, 1], [90, 0.5]], tangents: linear}]
        """)
    rest = p.evaluate([1]).meshes["m"][0]
    binds = worlds_at(p, ["a", "b"], {})
    for angle, offsets in ((90, {5: [0.3, 0.2, 0.1], 6: [0, 0, 1]}),
                           (45, {6: [0.5, 0, 0], 16: [0, 1, 0]})):
        a = blended(skin_of(p), worlds_at(p, ["a", "b"], {"b.rotateZ": angle}), binds)
        expected = lbs(a, rest)
        for v, d in offsets.items():
            expected[v] += d
        out = p.evaluate([1], {"b.rotateZ": angle}).meshes["m"][0]
        np.testing.assert_allclose(out, expected, atol=1e-9)


def test_tiny_weights_at_the_other_poses_store_only_the_sculpted_vertices(tmp_path):
    """Weights of ~1e-13 (not exactly 0) at the other target's pose used to leak a ~1e-13
    share of every sculpt into every target: both stored all 7 sculpted vertices."""
    p = rig(tmp_path, TWO_JOINTS, """
        deformers:
          - type: corrective
            name: c
            mesh: m
            targets:
              - {name: bend, pose: {b.rotateZ: 90},
                 offsets: [[5, 0.3, 0.2, 0.1], [6, 0, 0, 1], [7, 0, -0.4, 0]]}
              - {name: turn, pose: {b.rotateY: -60},
                 offsets: [[14, 0, 0, 1], [15, 0.2, 0, 0], [16, 0, 0.5, 0.5], [17, 1, 0, 0]]}
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {along: [a, b]}}
        expressions: |
          c.bend = b.rotateZ / 90 + 3e-13 * b.rotateY / -60;
          c.turn = b.rotateY / -60 + 2e-13 * b.rotateZ / 90;
        """)
    assert p.summary["correctives"]["c"]["targets"] == {"bend": 3, "turn": 4}
    shapes = next(op for op in p.ops if op.OPCODE == "blendShape" and op.label == "corrective c")
    assert [sorted(shapes.index[shapes.ptr[t]:shapes.ptr[t + 1]]) for t in range(2)] == \
        [[5, 6, 7], [14, 15, 16, 17]]
    rest = p.evaluate([1]).meshes["m"][0]
    binds = worlds_at(p, ["a", "b"], {})
    for pose, offsets in (({"b.rotateZ": 90}, {5: [0.3, 0.2, 0.1], 6: [0, 0, 1], 7: [0, -0.4, 0]}),
                          ({"b.rotateY": -60}, {14: [0, 0, 1], 15: [0.2, 0, 0], 16: [0, 0.5, 0.5],
                                                17: [1, 0, 0]})):
        expected = lbs(blended(skin_of(p), worlds_at(p, ["a", "b"], pose), binds), rest)
        for v, d in offsets.items():
            expected[v] += d
        np.testing.assert_allclose(p.evaluate([1], pose).meshes["m"][0], expected, atol=1e-9)


def test_near_singular_skinning_uses_the_truncated_inverse_and_reports_it(tmp_path):
    p = rig(tmp_path, TWO_JOINTS, """
        deformers:
          - type: corrective
            name: c
            mesh: m
            targets: [{name: t, pose: {a.rotateX: 90, b.rotateX: -90}, offsets: [[5, 0.3, 0.2, 0.1]]}]
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {a: 0.5, b: 0.5}}
        expressions: |
          c.t = a.rotateX / 90;
        """)
    assert p.summary["correctives"]["c"] == {"targets": {"t": 1}, "singular_vertices": 1}
    pose = {"a.rotateX": 90, "b.rotateX": -90}
    out = p.evaluate([1], pose).meshes["m"][0]
    rest = p.evaluate([1]).meshes["m"][0]
    # ½(Rx(90°) + Rx(-90°)) keeps x and collapses y, z: only the x part is reachable
    expected = np.c_[rest[:, 0], np.zeros(len(rest)), np.zeros(len(rest))]
    expected[5, 0] += 0.3
    np.testing.assert_allclose(out, expected, atol=1e-9)


def test_an_rbf_driven_corrective_over_two_angles(tmp_path):
    p = rig(tmp_path, TWO_JOINTS, """
        deformers:
          - type: corrective
            name: c
            mesh: m
            targets: [{name: up, pose: {b.rotateY: -60, b.rotateZ: 50}, offsets: [[14, 0, 0, 1]]}]
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {along: [a, b]}}
        poseReaders:
          - type: rbf
            name: psd
            inputs: [b.rotateY, b.rotateZ]
            outputs: [c.up]
            poses:
              - {input: [0, 0], output: [0]}
              - {input: [-60, 50], output: [1]}
              - {input: [60, 0], output: [0]}
              - {input: [0, -60], output: [0]}
        """)
    binds = worlds_at(p, ["a", "b"], {})
    pose = {"b.rotateY": -60, "b.rotateZ": 50}
    a = blended(skin_of(p), worlds_at(p, ["a", "b"], pose), binds)
    expected = lbs(a, p.evaluate([1]).meshes["m"][0])
    expected[14, 2] += 1
    np.testing.assert_allclose(p.evaluate([1], pose).meshes["m"][0], expected, atol=1e-9)


READER = """
joints:
  - {name: p, rotate: [0, 0, 30]}
  - {name: j, parent: p, translate: [2, 0, 0], rotate: [0, 0, 10]}
transforms:
  - {name: out, type: locator}
expressions: |
  out.translateX = r.angle;
  out.translateY = r.weight;
"""


@pytest.mark.parametrize("falloff", ["linear", "smooth"])
def test_cone_reader_angle_and_falloff(tmp_path, falloff):
    p = rig(tmp_path, READER, f"""
        poseReaders:
          - {{type: cone, name: r, node: j, angle: 80, falloff: {falloff}}}
        """)
    for rz, ry, turn in ((10, 0, 0), (55, 0, 0), (-30, 0, 70), (10, 60, -40), (160, 0, 0)):
        res = p.evaluate([1], {"j.rotateZ": rz, "j.rotateY": ry, "p.rotateX": turn})
        angle, weight = res.matrices["out"][0, :2, 3]
        rest_x = np.array([np.cos(np.radians(10)), np.sin(np.radians(10)), 0])
        z, y = np.radians(rz), np.radians(ry)  # X axis of Rz(z) Ry(y), in the parent's frame
        now = np.array([np.cos(z) * np.cos(y), np.sin(z) * np.cos(y), -np.sin(y)])
        expected = np.degrees(np.arctan2(np.linalg.norm(np.cross(rest_x, now)), rest_x @ now))
        assert angle == pytest.approx(expected, abs=1e-9)
        x = max(0.0, 1 - expected / 80)
        assert weight == pytest.approx(x if falloff == "linear" else 3 * x * x - 2 * x ** 3,
                                       abs=1e-12)


def test_cone_reader_with_a_target_and_a_space(tmp_path):
    p = rig(tmp_path, READER, """
        poseReaders:
          - {type: cone, name: r, node: j, space: p, target: [0, 1, 0], angle: 90, falloff: linear}
        """)
    angle, weight = p.evaluate([1], {"j.rotateZ": 90}).matrices["out"][0, :2, 3]
    assert (angle, weight) == pytest.approx((0.0, 1.0), abs=1e-9)
    angle, weight = p.evaluate([1], {"j.rotateZ": 45}).matrices["out"][0, :2, 3]
    assert (angle, weight) == pytest.approx((45.0, 0.5), abs=1e-9)


def test_rbf_driver_interpolates_its_poses_like_scipy(tmp_path):
    centres = np.array([[0, 0], [40, 0], [0, 40], [-30, 20], [25, -35.0]])
    values = np.array([[0, 0], [1, 0], [0, 1], [0.5, 0.5], [-1, 2.0]])
    poses = ", ".join(f"{{input: {list(c)}, output: {list(v)}}}"
                      for c, v in zip(centres.tolist(), values.tolist()))
    p = rig(tmp_path, f"""
        joints: [{{name: j}}]
        transforms: [{{name: out, type: locator}}]
        poseReaders:
          - type: rbf
            name: psd
            inputs: [j.rotateY, j.rotateZ]
            outputs: [out.translateX, out.translateY]
            kernel: gaussian
            epsilon: 0.02
            poses: [{poses}]
        """)
    for c, v in zip(centres, values):
        got = p.evaluate([1], {"j.rotateY": c[0], "j.rotateZ": c[1]}).matrices["out"][0, :2, 3]
        np.testing.assert_allclose(got, v, atol=1e-9)
    ref = RBFInterpolator(centres, values, kernel="gaussian", epsilon=0.02)
    got = p.evaluate([1], {"j.rotateY": 12, "j.rotateZ": 17}).matrices["out"][0, :2, 3]
    np.testing.assert_allclose(got, ref([[12, 17]])[0], atol=1e-12)


@pytest.mark.parametrize("body,message", [
    ("""
     deformers:
       - {type: corrective, mesh: m, targets: [{name: t, pose: {b.rotateZ: 90}, offsets: [[1, 0, 1, 0]]}]}
     """, "needs a skin cluster after it"),
    ("""
     deformers:
       - {type: corrective, mesh: m, targets: [{name: t, pose: {b.rotateZ: 90}, offsets: [[1, 0, 1, 0]]}]}
       - {type: skinCluster, mesh: m, influences: [a, b]}
     """, "has weight 0 at its own sculpt pose"),
    ("""
     deformers:
       - {type: corrective, mesh: m, targets: [{name: t, pose: {b.rotateZ: 90}, offsets: [[1, 0, 1, 0]]}]}
       - {type: skinCluster, mesh: m, influences: [a, b]}
     expressions: |
       b.rotateZ = a.rotateZ;
     """, "pose the driver's inputs"),
    ("""
     deformers:
       - {type: corrective, mesh: m, targets: [{name: t, pose: {b.rotateZ: 9}, sculpt: none.obj}]}
       - {type: skinCluster, mesh: m, influences: [a, b]}
     """, "not found"),
])
def test_bad_correctives_are_located_errors(tmp_path, body, message):
    with pytest.raises(SpecError, match=message):
        rig(tmp_path, TWO_JOINTS, body)


def test_corrective_builds_beside_a_simulation(tmp_path, monkeypatch):
    """Inverting a corrective runs only the ops its skin depends on — never another
    mesh's jiggle (which would need the finished program): regression for a build crash."""
    from helpers import spec as build

    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    p = build(tmp_path, """
        frames: "1:10"
        joints:
          - {name: shoulder, translate: [0, 140, 0]}
          - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
          - {name: wrist, parent: elbow, translate: [26, 0, 0]}
        meshes:
          - {name: arm, tube: {along: [shoulder, elbow, wrist], radius: 4, ringsPerSegment: 3, sides: 8}}
          - {name: blob, capsule: {radius: 5, length: 4, axis: y, center: [0, 150, 0], rings: 3, sides: 8}}
        deformers:
          - type: corrective
            name: fix
            mesh: arm
            targets: [{name: t, pose: {elbow.rotateY: -90}, offsets: [[0, 0, 0.5, 0]]}]
          - {type: skinCluster, mesh: arm, influences: [shoulder, elbow, wrist]}
          - {type: skinCluster, mesh: blob, influences: [shoulder]}
          - {type: jiggle, name: j, mesh: blob, weights: 1.0, stiffness: 900, damping: 15}
        drivenKeys:
          - {driven: fix.t, curves: [{driver: elbow.rotateY, keys: [[0, 0], [-90, 1]], tangents: linear}]}
        """)
    rest = p.evaluate([1]).meshes["arm"][0]
    posed = p.evaluate([1], {"elbow.rotateY": -90}).meshes["arm"][0]
    plain = p.evaluate([1], {"elbow.rotateY": -90, "fix.envelope": 0}).meshes["arm"][0]
    # at the sculpt pose vertex 0 sits 0.5 above where the skin alone puts it
    np.testing.assert_allclose(posed[0] - plain[0], [0, 0.5, 0], atol=1e-6)
    np.testing.assert_allclose(rest, p.evaluate([1], {"fix.envelope": 0}).meshes["arm"][0],
                               atol=1e-12)
