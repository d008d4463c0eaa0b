"""Quaternion rotation curves (`rotateInterpolation: quaternion`, `node.rotate` keys):
evaluation against closed forms and scipy, the rotate channels they show, and the
one-driver rule's errors (exit 2, located, naming both writers)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from helpers import rigc_in_process, spec
from rigc.errors import SpecError
from rigc.evaluate.program import Program
from rigc.io.curve_file import save_curves

S2 = float(np.sqrt(0.5))
HALF_TURN_ABOUT_XY = [0.5, 0.5, 0.0, S2]  # 90° about (1, 1, 0)/√2, (x, y, z, w)

HEADER = """\
units: m
fps: 24
frames: 0:24
"""


def one_joint(tmp_path, animation: str, joint: str = "", extra: str = ""):
    """A spec with joint `j` (rotateInterpolation: quaternion) and the given animation."""
    return spec(tmp_path, HEADER + textwrap.dedent(f"""\
        joints:
          - {{name: j, rotateInterpolation: quaternion{joint}}}
        """) + textwrap.dedent(extra) + "animation:\n" + textwrap.indent(
        textwrap.dedent(animation), "  "))


def rotation_at(program, frames) -> np.ndarray:
    return program.evaluate(frames).matrices["j"][:, :3, :3]


def test_the_issue_minimal_case_gives_the_slerp_closed_form(tmp_path):
    """LINEAR identity -> 90° about (1,1,0)/√2 over 24 frames; a point 1 m along +x at
    frame 12 is rotated by 45° about that axis (Rodrigues): (0.854, 0.146, -0.500)."""
    program = one_joint(tmp_path, f"j.rotate: {{keys: [[0, [0, 0, 0, 1]], "
                                  f"[24, {HALF_TURN_ABOUT_XY}]]}}")
    k, v, th = np.array([S2, S2, 0.0]), np.array([1.0, 0.0, 0.0]), np.pi / 4
    rodrigues = v * np.cos(th) + np.cross(k, v) * np.sin(th) + k * (k @ v) * (1 - np.cos(th))
    got = rotation_at(program, [12.0])[0] @ v
    assert np.abs(got - rodrigues).max() < 1e-12
    assert np.abs(got - [0.8535534, 0.1464466, -0.5]).max() < 1e-7


def test_linear_keys_slerp_along_the_shortest_arc_like_scipy(tmp_path):
    rng = np.random.default_rng(7)
    quats = Rotation.random(6, random_state=rng).as_quat()
    quats[2] *= -1  # the same rotation, the long way round: still the shortest arc
    times = np.array([0.0, 3.0, 7.5, 12.0, 18.0, 24.0])
    keys = [[float(t), q] for t, q in zip(times, quats.tolist())]
    program = one_joint(tmp_path, f"j.rotate: {{keys: {keys}}}")
    frames = np.linspace(0, 24, 97)
    want = Slerp(times, Rotation.from_quat(quats))(frames).as_matrix()
    assert np.abs(rotation_at(program, frames) - want).max() < 1e-12


def test_step_keys_hold_until_the_next_key(tmp_path):
    quats = Rotation.random(3, random_state=3).as_quat()
    keys = [[0.0, quats[0].tolist()], [10.0, quats[1].tolist()], [20.0, quats[2].tolist()]]
    program = one_joint(tmp_path, f"j.rotate: {{keys: {keys}, interpolation: step}}")
    got = rotation_at(program, [0.0, 9.99, 10.0, 19.5, 20.0, 30.0])
    want = Rotation.from_quat(quats[[0, 0, 1, 1, 2, 2]]).as_matrix()
    assert np.abs(got - want).max() < 1e-12


def test_cubic_spline_keys_are_hermite_on_components_normalised(tmp_path):
    """glTF's CUBICSPLINE formula written out: p = h00 q0 + h10 d b0 + h01 q1 + h11 d a1."""
    q0, q1 = Rotation.from_euler("xyz", [[10, 20, 30], [70, -40, 100]], degrees=True).as_quat()
    a0, b0, a1, b1 = (np.array(x) for x in ([0, 0, 0, 0], [0.02, -0.01, 0.03, 0.0],
                                            [-0.01, 0.04, 0.0, 0.01], [0, 0, 0, 0]))
    keys = [[0.0, q0.tolist(), a0.tolist(), b0.tolist()],
            [16.0, q1.tolist(), a1.tolist(), b1.tolist()]]
    program = one_joint(tmp_path, f"j.rotate: {{keys: {keys}, interpolation: cubicSpline}}")
    d, frames = 16.0, np.array([0.0, 4.0, 8.0, 13.0, 16.0])
    s = frames[:, None] / d
    p = ((2 * s**3 - 3 * s**2 + 1) * q0 + (s**3 - 2 * s**2 + s) * d * b0
         + (-2 * s**3 + 3 * s**2) * q1 + (s**3 - s**2) * d * a1)
    want = Rotation.from_quat(p / np.linalg.norm(p, axis=1, keepdims=True)).as_matrix()
    assert np.abs(rotation_at(program, frames) - want).max() < 1e-12


@pytest.mark.parametrize("order", ["xyz", "zxy", "yzx"])
def test_euler_keys_are_degrees_in_the_rotate_order_and_slerp_too(tmp_path, order):
    """[frame, [rx, ry, rz]]: rotateOrder xyz means X first (scipy's extrinsic 'xyz')."""
    e0, e1 = [10.0, -35.0, 60.0], [120.0, 40.0, -75.0]
    program = one_joint(tmp_path, f"j.rotate: {{keys: [[0, {e0}], [24, {e1}]]}}",
                        joint=f", rotateOrder: {order}")
    ends = Rotation.from_euler(order, [[e0["xyz".index(a)] for a in order],
                                       [e1["xyz".index(a)] for a in order]], degrees=True)
    frames = np.array([0.0, 5.0, 12.0, 24.0])
    want = Slerp([0.0, 24.0], ends)(frames).as_matrix()
    assert np.abs(rotation_at(program, frames) - want).max() < 1e-12


def test_quaternion_and_euler_keys_mix_in_one_curve(tmp_path):
    mixed = one_joint(tmp_path, "j.rotate: {keys: [[0, [0, 0, 0, 1]], [24, [0, 0, 90]]]}")
    want = Slerp([0.0, 24.0], Rotation.from_euler("z", [[0], [90]], degrees=True))([6.0])
    assert np.abs(rotation_at(mixed, [6.0]) - want.as_matrix()).max() < 1e-12


def test_cycle_infinity_repeats_the_keyed_range(tmp_path):
    keys = [[0.0, [0, 0, 0, 1]], [12.0, HALF_TURN_ABOUT_XY], [24.0, [0, 0, 0, 1]]]
    program = one_joint(tmp_path, f"j.rotate: {{keys: {keys}, infinity: cycle}}")
    a, b = rotation_at(program, [5.0, 29.0, -19.0]), rotation_at(program, [5.0, 5.0, 5.0])
    assert np.abs(a - b).max() < 1e-12
    held = one_joint(tmp_path, f"j.rotate: {{keys: {keys}}}")
    assert np.abs(rotation_at(held, [40.0])[0] - np.eye(3)).max() < 1e-12


def test_rotate_channels_read_the_principal_branch_euler_decomposition(tmp_path):
    """An expression copies j.rotateX/Y/Z to a plain node: they are scipy's Euler angles
    of the slerped rotation (middle angle within ±90°), so the copy rotates the same."""
    program = one_joint(tmp_path, "j.rotate: {keys: [[0, [0, 0, 0]], [24, [170, 100, -30]]]}",
                        joint=", rotateOrder: zxy", extra="""\
        transforms:
          - {name: copy, rotateOrder: zxy}
        expressions: |
          copy.rotateX = j.rotateX
          copy.rotateY = j.rotateY
          copy.rotateZ = j.rotateZ
        """)
    frames = np.array([3.0, 12.0, 21.0])
    result = program.evaluate(frames)
    mats = result.matrices["j"][:, :3, :3]
    angles = Rotation.from_matrix(mats).as_euler("zxy", degrees=True)  # (z, x, y)
    assert np.abs(result.matrices["copy"][:, :3, :3] - mats).max() < 1e-12
    got = np.stack([result_channel(program, frames, f"copy.rotate{a}") for a in "ZXY"], axis=1)
    assert np.abs(got - angles).max() < 1e-9
    assert np.all(np.abs(got[:, 1]) <= 90.0)


def result_channel(program, frames, address: str) -> np.ndarray:
    env = program.evaluate_slots(np.asarray(frames, dtype=np.float64), [address], {})
    return np.broadcast_to(env[address], (len(frames),))


def test_the_euler_detour_costs_no_precision_even_at_gimbal_lock(tmp_path):
    """The op writes Euler channels that the transform op turns back into a matrix: next
    to gimbal lock (middle angle 90° ± 1e-7) the joint matrix equals quat_to_matrix's."""
    near = Rotation.from_euler("xyz", [[33, 90 - 1e-7, -20], [0, 90, 45]], degrees=True)
    quats = near.as_quat()
    keys = [[0.0, quats[0].tolist()], [24.0, quats[1].tolist()]]
    program = one_joint(tmp_path, f"j.rotate: {{keys: {keys}, interpolation: step}}")
    assert np.abs(rotation_at(program, [0.0, 24.0]) - near.as_matrix()).max() < 1e-14


def test_a_whole_rotation_constraint_blends_over_the_curve_as_over_euler_curves(tmp_path):
    """blend 0.5 of an orient constraint: at the keys the quaternion-animated joint and an
    Euler-keyed joint holding the same rotations give the same world matrix."""
    e = [[0, [20.0, -10.0, 35.0]], [24, [-40.0, 25.0, 80.0]]]
    euler_keys = "\n".join(f"k.rotate{a}: {{keys: [[0, {e[0][1][i]}], [24, {e[1][1][i]}]]}}"
                           for i, a in enumerate("XYZ"))
    program = one_joint(tmp_path, f"j.rotate: {{keys: {e}}}\n" + euler_keys, extra="""\
        transforms:
          - {name: k}
          - {name: target, rotate: [0, 90, 0]}
        constraints:
          - {type: orient, driven: j, targets: [target], blend: 0.5}
          - {type: orient, driven: k, targets: [target], blend: 0.5}
        """)
    result = program.evaluate([0.0, 24.0])
    assert np.abs(result.matrices["j"] - result.matrices["k"]).max() < 1e-12
    assert np.abs(result.matrices["j"][0] - result.matrices["target"][0]).max() > 0.1


def test_a_curve_file_carries_the_same_curve_bit_for_bit(tmp_path):
    rows = np.column_stack([[0.0, 7.0, 24.0], Rotation.random(3, random_state=5).as_quat()])
    save_curves(tmp_path / "a.anim.npz", {"j.rotate": rows})
    inline = one_joint(tmp_path, f"j.rotate: {{keys: {[[r[0], r[1:]] for r in rows.tolist()]}}}")
    in_file = one_joint(tmp_path, "j.rotate: {file: a.anim.npz, quaternionCurve: j.rotate}")
    frames = np.linspace(-2, 26, 57)
    assert np.array_equal(rotation_at(inline, frames), rotation_at(in_file, frames))


def test_a_saved_program_evaluates_bit_for_bit_as_compiled(tmp_path):
    keys = [[0.0, q] for q in Rotation.random(1, random_state=9).as_quat().tolist()]
    keys += [[24.0, HALF_TURN_ABOUT_XY]]
    program = one_joint(tmp_path, f"j.rotate: {{keys: {keys}}}")
    program.save(tmp_path / "t.rigc")
    loaded = Program.load(tmp_path / "t.rigc")
    frames = np.linspace(0, 24, 31)
    assert np.array_equal(rotation_at(program, frames), rotation_at(loaded, frames))


# -- the one-driver rule: errors naming both writers ----------------------------------------

def _cli_error(tmp_path, body: str) -> tuple[int, str]:
    path = tmp_path / "bad.yaml"
    path.write_text("rigc: 1\nname: bad\n" + HEADER + textwrap.dedent(body))
    return rigc_in_process("build", path, "-o", tmp_path)


JOINT = """\
joints:
  - {name: j, rotateInterpolation: quaternion}
  - {name: t}
"""
CURVE = "  j.rotate: {keys: [[0, [0, 0, 0, 1]], [24, [0.5, 0.5, 0, 0.7071067811865476]]]}\n"


@pytest.mark.parametrize("body, words", [
    (JOINT + "expressions: |\n  j.rotateX = t.rotateY\nanimation:\n" + CURVE,
     ["the expression at line 10 writes 'j.rotateX'", "rotateInterpolation: quaternion (line 7"]),
    (JOINT + "constraints:\n  - {type: orient, driven: j, targets: [t], axes: [x, z]}\n",
     ["orientConstraint", "'j.rotateX'", "rotateInterpolation: quaternion", "only some"]),
    (JOINT + "animation:\n  j.rotateY: {keys: [[0, 0], [24, 30]]}\n",
     ["'j.rotateY' is animated as a curve of its own", "rotateInterpolation: quaternion"]),
    (JOINT + "animation:\n  t.rotate: {keys: [[0, [0, 0, 0, 1]]]}\n",
     ["'t.rotate' is a quaternion rotation curve", "rotateInterpolation: euler"]),
    (JOINT + "animation:\n  j.rotate: {keys: [[0, [0, 0, 0, 1]]], interpolation: cubicSpline}\n",
     ["cubicSpline keys are [frame, rotation] with [in tangent], [out tangent]"]),
    (JOINT + "animation:\n  j.rotate: {keys: [[0, [0, 0, 0, 0]]]}\n",
     ["key 0's quaternion is zero"]),
    (JOINT + "animation:\n  j.rotate: {keys: [[0, [0, 0, 1, 1, 1]]]}\n",
     ["animation.j.rotate.keys[0]"]),
])
def test_single_channel_writes_and_bad_keys_are_located_errors(tmp_path, body, words):
    """Each error is at line 10, where the offending driver, curve or key is written."""
    code, err = _cli_error(tmp_path, body)
    assert code == 2, err
    assert "bad.yaml:10:" in err and "error:" in err, err
    for w in words:
        assert w in err, err
    assert "Traceback" not in err


def test_set_of_one_channel_is_refused_naming_the_quaternion(tmp_path):
    path = tmp_path / "q.yaml"
    path.write_text("rigc: 1\nname: q\n" + HEADER + JOINT + "animation:\n" + CURVE)
    code, err = rigc_in_process("pose", path, "--frame", "3", "--set", "j.rotateX=10",
                                "-o", tmp_path / "pose.obj")
    assert code == 2, err
    assert "'j.rotateX' is driven by the rotation of 'j', one quaternion" in err, err


def test_a_rotation_curve_on_a_plain_euler_address_is_refused(tmp_path):
    with pytest.raises(SpecError, match="write it as 'j.rotate'"):
        one_joint(tmp_path, "j.rotateX: {keys: [[0, [0, 0, 0, 1]]]}")


def test_ik_with_an_fk_switch_blends_over_quaternion_curves_as_over_euler_curves(tmp_path):
    """specs/leg_ikfk.yaml with ikBlend 0.5 at frame 26, once as shipped and once with its
    FK keys as quaternion curves (the same rotations at the keys): IK and the ikBlend
    switch read the curve as the joints' base value, so at the key frames the two bake
    the same."""
    from helpers import ROOT
    from rigc.api import load

    shipped = (ROOT / "specs" / "leg_ikfk.yaml").read_text()
    half = shipped.replace("[22, 0], [30, 0]", "[22, 0.5], [30, 0.5]")
    text = half
    for joint, angle in (("hip", -50), ("knee", 70)):
        text = text.replace(f"{{name: {joint}, ", f"{{name: {joint}, rotateInterpolation: "
                                                  "quaternion, ")
        text = text.replace(f"{joint}.rotateZ: {{keys: [[1, 0], [26, {angle}], [48, 0]]}}",
                            f"{joint}.rotate: {{keys: [[1, [0, 0, 0]], [26, [0, 0, {angle}]], "
                            "[48, [0, 0, 0]]]}")
    assert half != shipped and text.count("rotateInterpolation") == 2
    assert text.count(".rotate:") == 2
    (tmp_path / "euler.yaml").write_text(half)
    (tmp_path / "quaternion.yaml").write_text(text)
    frames = [1.0, 26.0, 48.0]
    want = load(tmp_path / "euler.yaml").evaluate(frames).meshes["leg_skin"]
    got = load(tmp_path / "quaternion.yaml").evaluate(frames).meshes["leg_skin"]
    assert np.abs(got - want).max() < 1e-9
    fk_only = load(ROOT / "specs" / "leg_ikfk.yaml").evaluate([26.0]).meshes["leg_skin"]
    assert np.abs(got[1] - fk_only[0]).max() > 1.0  # ikBlend 0.5, not 0, moves the leg (cm)


def test_an_animation_file_layers_a_quaternion_curve_onto_the_rig(tmp_path):
    """`--anim layer.yaml` with a `j.rotate` quaternion curve replaces the rig's own (here
    a constant identity) and gives the rotation the same curve inline gives."""
    from rigc.api import load

    curve = f"j.rotate: {{keys: [[0, [0, 0, 0, 1]], [24, {HALF_TURN_ABOUT_XY}]]}}"
    (tmp_path / "layer.yaml").write_text(f"rigc: 1\nanimation:\n  {curve}\n")
    (tmp_path / "rig").mkdir()
    (tmp_path / "inline").mkdir()
    still = one_joint(tmp_path / "rig", "j.rotate: {keys: [[0, [0, 0, 0, 1]]]}")
    inline = one_joint(tmp_path / "inline", curve)
    layered = load(tmp_path / "rig" / "t.yaml", anim=tmp_path / "layer.yaml")
    frames = [3.0, 12.0, 20.5]
    assert np.abs(rotation_at(still, frames) - np.eye(3)).max() == 0.0
    assert np.array_equal(rotation_at(layered, frames), rotation_at(inline, frames))


def test_the_per_segment_slerp_equals_quat_slerp_frame_by_frame():
    """The curve's slerp does each segment's angle once; rigc.kernels.rotation.quat_slerp
    per frame is its reference, including opposite-sign and nearly equal keys (nlerp)."""
    from rigc.kernels.quat_curve import build_quat_curve, evaluate_quat_curve
    from rigc.kernels.rotation import quat_slerp

    quats = Rotation.random(8, random_state=11).as_quat()
    quats[3] = -quats[2]  # the same rotation: a zero-angle segment
    quats[5] = quats[4] + 1e-12  # 4D angle below 1e-9 rad
    quats[6] *= -1
    times = np.cumsum(np.random.default_rng(2).uniform(0.5, 3, 8))
    curve = build_quat_curve(times, quats)
    frames = np.linspace(times[0], times[-1], 401)
    k = np.clip(np.searchsorted(times, frames, side="right") - 1, 0, 6)
    want = quat_slerp(curve.quats[k], curve.quats[k + 1], (frames - times[k]) / np.diff(times)[k])
    assert np.abs(evaluate_quat_curve(curve, frames) - want).max() < 1e-15


def test_slerp_bank_is_each_curve_evaluated_alone_bit_for_bit():
    """rigc.kernels.quat_curve.SlerpBank (QuaternionCurvesOp's slerp curves, together)
    against evaluate_quat_curve per curve: key counts 2 to 440, uneven key times, both
    infinities, frames before, between, on and after the keys."""
    from scipy.spatial.transform import Rotation

    from rigc.kernels.quat_curve import SlerpBank, build_quat_curve, evaluate_quat_curve

    rng = np.random.default_rng(4)
    curves = []
    for n, keys in enumerate((2, 3, 17, 440, 5)):
        times = np.cumsum(rng.uniform(0.2, 3.0, keys))
        quats = Rotation.random(keys, random_state=n).as_quat()
        quats[1::3] *= -1.0  # neighbours in opposite hemispheres: the sign alignment
        if keys > 3:
            quats[2] = quats[1] * (1 + 1e-12)  # a segment under the nlerp threshold
        infinity = ("cycle", "constant")[n % 2]
        curves.append(build_quat_curve(times, quats, "linear", pre_infinity=infinity,
                                       post_infinity=("constant", "cycle")[n % 2]))
    frames = np.concatenate([rng.uniform(-20, 1500, 300), curves[3].times[::7], [-3.0]])
    together = SlerpBank(curves).evaluate(frames)
    for curve, got in zip(curves, together):
        assert np.array_equal(got, evaluate_quat_curve(curve, frames))
