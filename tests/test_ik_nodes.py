"""IK handles in compiled rigs: expectations from geometry by hand, scipy
rotations and B-splines, or the same rig without IK -- never the solver's
own output fed back."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.interpolate
import scipy.optimize
from scipy.spatial.transform import Rotation, Slerp

from helpers import spec
from rigc.errors import EvalError, SpecError

RNG = np.random.default_rng(5)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def perp(v, a):
    """Part of v perpendicular to the unit vectors a."""
    return v - np.sum(v * a, axis=-1, keepdims=True) * a


def keys(values) -> str:
    """Linear animation keys at frames 1, 2, ... for a sequence of values."""
    return "{keys: [" + ", ".join(f"[{i + 1}, {v!r}]" for i, v in enumerate(values)) + \
        "], tangents: linear}"


def animate(node: str, points: np.ndarray, attr: str = "translate") -> str:
    return "".join(f"  {node}.{attr}{ax}: {keys(points[:, i].tolist())}\n"
                   for i, ax in enumerate("XYZ"))


def world(result, *names):
    return [result.matrices[n] for n in names]


def pos(result, *names):
    return [result.matrices[n][:, :3, 3] for n in names]


LEG = """
joints:
  - {name: hip, translate: [0.5, 10, -0.3], rotate: [5, 10, -80]}
  - {name: knee, parent: hip, translate: [4, 0, 0], jointOrient: [0, 0, 12]}
  - {name: ankle, parent: knee, translate: [3.5, 0, 0], jointOrient: [0, 0, -30]}
  - {name: ball, parent: ankle, translate: [1, 0, 0]}
transforms:
  - {name: pole, type: locator, translate: [3, 6, 4]}
"""
L0, L1 = 4.0, 3.5


def leg(tmp_path, targets, poles=None, ik="poleVector: pole", extra=""):
    """The leg with a rotate-plane handle following `targets` (one per frame)."""
    anim = animate("h", targets) + (animate("pole", poles) if poles is not None else "")
    return spec(tmp_path, f"""
        frames: "1:{len(targets)}"
        {LEG}
        ik:
          - {{type: rotatePlane, name: h, startJoint: hip, endJoint: ankle, {ik}}}
        animation:
        {anim}
        {extra}
        """.replace("\n        ", "\n"))


def random_targets(n, lo, hi, centre=np.array([0.5, 10, -0.3])):
    d = unit(RNG.normal(size=(n, 3)))
    return centre + d * RNG.uniform(lo, hi, size=(n, 1))


# -- rotate plane ----------------------------------------------------------------

def test_two_bone_reaches_bends_towards_the_pole_and_keeps_lengths(tmp_path):
    targets = random_targets(40, 1.0, 7.3)
    poles = targets * 0.3 + RNG.normal(size=(40, 3)) * 6
    r = leg(tmp_path, targets, poles).evaluate(np.arange(1.0, 41))
    hip, knee, ankle, pole = pos(r, "hip", "knee", "ankle", "pole")
    np.testing.assert_allclose(ankle, targets, atol=1e-6)
    axis = unit(targets - hip)
    normal = unit(np.cross(axis, pole - hip))
    np.testing.assert_allclose(np.sum((knee - hip) * normal, axis=-1), 0, atol=1e-6)
    side = np.sum(perp(knee - hip, axis) * perp(pole - hip, axis), axis=-1)
    assert np.all(side > 0)
    np.testing.assert_allclose(np.linalg.norm(knee - hip, axis=-1), L0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ankle - knee, axis=-1), L1, atol=1e-9)
    # the end joint is carried by the knee: its offset in the knee frame is FK's
    k, a = world(r, "knee", "ankle")
    np.testing.assert_allclose(np.linalg.inv(k) @ a, np.broadcast_to(
        np.linalg.inv(k[0]) @ a[0], a.shape), atol=1e-9)


def test_reach_under_a_moving_scaled_parent_with_rotate_orders(tmp_path):
    """Channels are written back through jointOrient, rotateAxis, non-xyz rotate
    orders and a scaled, animated parent: the world result still reaches."""
    targets = random_targets(8, 2.0, 10.0, centre=np.array([1.0, 2.0, 3.0]))
    p = spec(tmp_path, f"""
frames: "1:8"
joints:
  - {{name: root, translate: [1, 2, 3], scale: [1.5, 1.5, 1.5]}}
  - {{name: a, parent: root, rotate: [10, 20, 30], rotateOrder: zxy, rotateAxis: [5, -10, 15],
     segmentScaleCompensate: false}}
  - {{name: b, parent: a, translate: [4, 0, 0], jointOrient: [10, 0, 25], rotateOrder: yzx}}
  - {{name: c, parent: b, translate: [3, 0, 0]}}
ik:
  - {{type: rotatePlane, name: h, startJoint: a, endJoint: c, poleVector: [0, 9, 9]}}
animation:
  root.rotateY: {{keys: [[1, 0], [8, 70]], tangents: linear}}
{animate("h", targets)}""")
    r = p.evaluate(np.arange(1.0, 9))
    a, b, c = pos(r, "a", "b", "c")
    np.testing.assert_allclose(c, targets, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(b - a, axis=-1), 6.0, atol=1e-9)  # scaled 1.5
    np.testing.assert_allclose(np.linalg.norm(c - b, axis=-1), 4.5, atol=1e-9)
    normal = unit(np.cross(targets - a, np.array([0, 9, 9]) - a))
    np.testing.assert_allclose(np.sum((b - a) * normal, -1), 0, atol=1e-6)


def test_twist_rolls_the_plane_by_exactly_that_angle(tmp_path):
    targets = random_targets(12, 2.0, 7.0)
    p = leg(tmp_path, targets)
    frames = np.arange(1.0, 13)
    base = p.evaluate(frames)
    for twist in (30.0, -75.0, 170.0):
        r = p.evaluate(frames, {"h.twist": twist})
        hip, knee0 = pos(base, "hip", "knee")
        knee, ankle = pos(r, "knee", "ankle")
        np.testing.assert_allclose(ankle, targets, atol=1e-6)
        axis = unit(targets - hip)
        u0, u1 = perp(knee0 - hip, axis), perp(knee - hip, axis)
        angle = np.degrees(np.arctan2(np.sum(np.cross(u0, u1) * axis, -1), np.sum(u0 * u1, -1)))
        np.testing.assert_allclose(angle, twist, atol=1e-6)


def test_out_of_reach_straightens_towards_the_target(tmp_path):
    targets = random_targets(10, 8.0, 50.0)
    r = leg(tmp_path, targets).evaluate(np.arange(1.0, 11))
    hip, knee, ankle = pos(r, "hip", "knee", "ankle")
    d = unit(targets - hip)
    np.testing.assert_allclose(knee, hip + L0 * d, atol=1e-9)
    np.testing.assert_allclose(ankle, hip + (L0 + L1) * d, atol=1e-9)


def test_target_at_start_and_collinear_pole_are_finite_and_stateless(tmp_path):
    hip = np.array([0.5, 10, -0.3])
    targets = np.array([hip, hip + [1e-13, 0, 0], hip + [0, 3, 0], hip + [2, 2, 0], hip + [0, 0, 5]])
    poles = hip + 2.0 * (targets - hip)  # on the start -> target line (or at the start)
    p = leg(tmp_path, targets, poles)
    frames = np.arange(1.0, 6)
    r = p.evaluate(frames)
    for name in ("hip", "knee", "ankle", "ball"):
        assert np.isfinite(r.matrices[name]).all()
    h, knee, ankle = pos(r, "hip", "knee", "ankle")
    np.testing.assert_allclose(np.linalg.norm(knee - h, axis=-1), L0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ankle - knee, axis=-1), L1, atol=1e-9)
    np.testing.assert_allclose(ankle[2:], targets[2:], atol=1e-6)
    for i, f in enumerate(frames):  # each frame alone gives the same pose
        one = p.evaluate([f])
        for name in ("knee", "ankle"):
            np.testing.assert_allclose(one.matrices[name][0], r.matrices[name][i], atol=1e-12)


def test_default_pole_keeps_the_rest_pose(tmp_path):
    rest = spec(tmp_path, LEG, "fk.yaml").evaluate([1.0])
    ik = spec(tmp_path, LEG + "ik:\n  - {type: rotatePlane, name: h, startJoint: hip, "
              "endJoint: ankle}\n", "ik.yaml").evaluate([1.0])
    for name in ("hip", "knee", "ankle", "ball"):
        np.testing.assert_allclose(ik.matrices[name], rest.matrices[name], atol=1e-9)
    np.testing.assert_allclose(ik.matrices["h"][:, :3, 3], rest.matrices["ankle"][:, :3, 3],
                               atol=1e-12)


FK_ANIM = """
  hip.rotateZ: {keys: [[1, 0], [6, -40]], tangents: linear}
  knee.rotateZ: {keys: [[1, 10], [6, 70]], tangents: linear}
  knee.rotateX: {keys: [[1, 0], [6, 25]], tangents: linear}
"""


def test_ik_blend_zero_is_fk_exactly_and_half_is_the_local_slerp(tmp_path):
    targets = random_targets(6, 2.0, 7.0)
    frames = np.arange(1.0, 7)
    fk = spec(tmp_path, f"frames: '1:6'\n{LEG}animation:\n{FK_ANIM}", "fk.yaml").evaluate(frames)
    p = leg(tmp_path, targets, extra=FK_ANIM)
    zero = p.evaluate(frames, {"h.ikBlend": 0})
    for name in ("hip", "knee", "ankle", "ball"):
        assert np.array_equal(zero.matrices[name], fk.matrices[name])
    one = p.evaluate(frames, {"h.ikBlend": 1})
    np.testing.assert_allclose(one.matrices["ankle"][:, :3, 3], targets, atol=1e-6)
    half = p.evaluate(frames, {"h.ikBlend": 0.3})

    def local(r, name, parent):
        m = r.matrices[name][:, :3, :3]
        return m if parent is None else np.swapaxes(r.matrices[parent][:, :3, :3], 1, 2) @ m

    for name, parent in (("hip", None), ("knee", "hip")):
        for f in range(6):
            rots = Rotation.from_matrix([local(zero, name, parent)[f], local(one, name, parent)[f]])
            expected = Slerp([0, 1], rots)(0.3).as_matrix()
            np.testing.assert_allclose(local(half, name, parent)[f], expected, atol=1e-9)


def test_single_chain_keeps_the_fk_plane_swung_onto_the_target(tmp_path):
    targets = random_targets(15, 2.0, 7.0)
    p = spec(tmp_path, f"""
        frames: "1:15"
        {LEG}
        ik:
          - {{type: singleChain, name: h, startJoint: hip, endJoint: ankle}}
        animation:
        {animate("h", targets)}
        """.replace("\n        ", "\n"))
    r = p.evaluate(np.arange(1.0, 16))
    rest = p.evaluate([1.0], {"h.ikBlend": 0})
    hip, knee, ankle = pos(r, "hip", "knee", "ankle")
    h0, k0, a0 = pos(rest, "hip", "knee", "ankle")
    np.testing.assert_allclose(ankle, targets, atol=1e-6)
    # the smallest rotation taking the FK start->end onto start->target, applied to the FK bend
    e, d = unit(a0 - h0), unit(targets - hip)
    axis = np.cross(e, d)  # the smallest rotation e -> d, by hand
    swing = Rotation.from_rotvec(unit(axis) * np.arctan2(np.linalg.norm(axis, axis=-1),
                                                         np.sum(e * d, -1))[:, None])
    bend = swing.apply(np.repeat(perp(k0 - h0, e), len(d), axis=0))
    got = perp(knee - hip, d)
    np.testing.assert_allclose(unit(got), unit(perp(bend, d)), atol=1e-6)


def test_one_bone_aims_at_the_handle_with_its_y_axis_towards_the_pole(tmp_path):
    targets = random_targets(10, 0.5, 9.0)
    poles = RNG.normal(size=(10, 3)) * 5 + [0, 12, 0]
    p = spec(tmp_path, f"""
        frames: "1:10"
        joints:
          - {{name: clav, translate: [0.5, 10, -0.3], jointOrient: [10, 20, 30]}}
          - {{name: tip, parent: clav, translate: [4, 0, 0]}}
        transforms:
          - {{name: up, type: locator}}
        ik:
          - {{type: rotatePlane, name: h, startJoint: clav, endJoint: tip, poleVector: up}}
        animation:
        {animate("h", targets)}{animate("up", poles)}
        """.replace("\n        ", "\n"))
    r = p.evaluate(np.arange(1.0, 11))
    m, up = r.matrices["clav"], r.matrices["up"][:, :3, 3]
    x, y, start = m[:, :3, 0], m[:, :3, 1], m[:, :3, 3]
    d = unit(targets - start)
    np.testing.assert_allclose(x, d, atol=1e-9)
    np.testing.assert_allclose(y, unit(perp(up - start, d)), atol=1e-9)
    np.testing.assert_allclose(r.matrices["tip"][:, :3, 3], start + 4 * d, atol=1e-9)


def test_three_bone_rotate_plane_reaches_in_the_pole_plane(tmp_path):
    targets = random_targets(10, 2.0, 7.0, centre=np.zeros(3))
    p = spec(tmp_path, f"""
        frames: "1:10"
        joints:
          - {{name: a}}
          - {{name: b, parent: a, translate: [3, 0, 0], jointOrient: [0, 0, 15]}}
          - {{name: c, parent: b, translate: [2.5, 0, 0], jointOrient: [0, 0, 20]}}
          - {{name: d, parent: c, translate: [2, 0, 0]}}
        transforms:
          - {{name: pole, translate: [2, 5, 1]}}
        ik:
          - {{type: rotatePlane, name: h, startJoint: a, endJoint: d, poleVector: pole}}
        animation:
        {animate("h", targets)}
        """.replace("\n        ", "\n"))
    r = p.evaluate(np.arange(1.0, 11))
    a, b, c, d, pole = pos(r, "a", "b", "c", "d", "pole")
    np.testing.assert_allclose(d, targets, atol=1e-6)
    normal = unit(np.cross(targets - a, pole - a))
    for j in (b, c):
        np.testing.assert_allclose(np.sum((j - a) * normal, -1), 0, atol=1e-6)
    for x, y, length in ((a, b, 3), (b, c, 2.5), (c, d, 2)):
        np.testing.assert_allclose(np.linalg.norm(y - x, axis=-1), length, atol=1e-9)


def test_stretch_and_soft(tmp_path):
    hip = np.array([0.5, 10, -0.3])
    direction = unit(np.array([0.2, -1, 0.3]))
    distances = np.array([5.0, 7.0, 7.5, 9.0, 12.0])
    targets = hip + distances[:, None] * direction
    p = leg(tmp_path, targets)
    frames = np.arange(1.0, 6)
    r = p.evaluate(frames, {"h.stretch": 1})
    hip_, knee, ankle = pos(r, "hip", "knee", "ankle")
    np.testing.assert_allclose(ankle, targets, atol=1e-6)
    scale = np.maximum(distances / (L0 + L1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(knee - hip_, axis=-1), L0 * scale, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ankle - knee, axis=-1), L1 * scale, atol=1e-9)
    soft = 1.5
    r = p.evaluate(frames, {"h.soft": soft})
    ankle = r.matrices["ankle"][:, :3, 3]
    start = L0 + L1 - soft  # Andersson's soft IK: exponential approach beyond reach - soft
    reach = np.where(distances > start, start + soft * (1 - np.exp(-(distances - start) / soft)),
                     distances)
    np.testing.assert_allclose(np.linalg.norm(ankle - hip, axis=-1), reach, atol=1e-9)
    np.testing.assert_allclose(unit(ankle - hip), np.broadcast_to(direction, ankle.shape),
                               atol=1e-9)


def test_parented_handle_follows_its_parent(tmp_path):
    p = spec(tmp_path, f"""
        frames: "1:5"
        {LEG}
          - {{name: ctrl, translate: [1, 4, 1]}}
        ik:
          - {{type: rotatePlane, name: h, startJoint: hip, endJoint: ankle, parent: ctrl,
             translate: [1, 0, 2], poleVector: pole}}
        animation:
          ctrl.rotateY: {{keys: [[1, 0], [5, 90]], tangents: linear}}
        """.replace("\n        ", "\n"))
    frames = np.arange(1.0, 6)
    r = p.evaluate(frames)
    angle = np.radians(np.linspace(0, 90, 5))
    expected = np.array([1, 4, 1]) + np.stack([np.cos(angle) + 2 * np.sin(angle), 0 * angle,
                                              -np.sin(angle) + 2 * np.cos(angle)], -1)
    np.testing.assert_allclose(r.matrices["ankle"][:, :3, 3], expected, atol=1e-6)


def test_handle_attributes_are_drivable(tmp_path):
    """An expression drives twist; the constrained pole cannot be --set."""
    body = LEG + "  - {name: ctrl, attributes: [{name: knob}]}\n"
    handle = "ik:\n  - {type: rotatePlane, name: h, startJoint: hip, endJoint: ankle, " \
             "poleVector: pole, translate: [3, 6, 0]}\n"
    driven = spec(tmp_path, body + handle + "expressions: |\n  h.twist = ctrl.knob * 10;\n",
                  "a.yaml")
    plain = spec(tmp_path, body + handle, "b.yaml")
    a = driven.evaluate([1.0], {"ctrl.knob": 3})
    b = plain.evaluate([1.0], {"h.twist": 30})
    np.testing.assert_array_equal(a.matrices["knee"], b.matrices["knee"])
    assert not np.allclose(b.matrices["knee"], plain.evaluate([1.0]).matrices["knee"])
    with pytest.raises(SpecError, match="poleVectorConstraint"):
        driven.evaluate([1.0], {"h.pvx": 1})


# -- build errors ----------------------------------------------------------------------

@pytest.mark.parametrize("body, message", [
    ("""
joints:
  - {name: a}
  - {name: b, parent: a}
  - {name: c, parent: b, translate: [1, 0, 0]}
ik:
  - {type: rotatePlane, name: h, startJoint: a, endJoint: c}
""", "zero-length bone a -> b in the chain of IK handle 'h'"),
    ("""
joints:
  - {name: a}
  - {name: b, translate: [1, 0, 0]}
ik:
  - {type: singleChain, name: h, startJoint: a, endJoint: b}
""", "endJoint 'b' is not below startJoint 'a'"),
    ("""
joints:
  - {name: a}
  - {name: b, parent: a, translate: [1, 0, 0]}
  - {name: c, parent: b, translate: [1, 0, 0]}
ik:
  - {type: rotatePlane, name: h, startJoint: a, endJoint: c, parent: b}
""", "dependency cycle"),
    ("""
joints:
  - {name: a}
  - {name: b, parent: a, translate: [1, 0, 0]}
ik:
  - {type: rotatePlane, name: h, startJoint: a, endJoint: b}
expressions: |
  a.rotateX = 3;
""", "'a.rotateX' has two drivers"),
    ("""
joints:
  - {name: a}
  - {name: b, parent: a, translate: [1, 0, 0]}
ik:
  - {type: spline, name: h, startJoint: a, endJoint: b, curve: {points: [[0, 0, 0]]}}
""", "'points' needs at least 2 entries"),
])
def test_build_errors(tmp_path, body, message):
    with pytest.raises(SpecError, match=message.replace("(", r"\(")):
        spec(tmp_path, body)


def test_animated_zero_length_bone_is_an_evaluation_error(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a}
          - {name: b, parent: a, translate: [1, 0, 0]}
          - {name: c, parent: b, translate: [1, 0, 0]}
        ik:
          - {type: rotatePlane, name: h, startJoint: a, endJoint: c}
        """)
    with pytest.raises(EvalError, match="zero-length bone b -> c"):
        p.evaluate([1.0], {"c.translateX": 0})


# -- spline IK -------------------------------------------------------------------------

CHAIN5 = """
joints:
  - {name: j0, translate: [0, 0, 0], jointOrient: [0, 0, 0]}
  - {name: j1, parent: j0, translate: [1, 0, 0], jointOrient: [0, 0, 8]}
  - {name: j2, parent: j1, translate: [1.2, 0, 0], jointOrient: [0, 0, 8]}
  - {name: j3, parent: j2, translate: [0.9, 0, 0], jointOrient: [0, 5, 8]}
  - {name: j4, parent: j3, translate: [1.1, 0, 0]}
"""
BONES = np.array([1.0, 1.2, 0.9, 1.1])


def spline_chain(tmp_path, cvs: np.ndarray, extra: str = "", x_back: bool = False):
    """The 5-joint chain on a curve whose 5 CVs are animated locators."""
    body = CHAIN5
    if x_back:  # X axes pointing back along the bones
        body = body.replace("translate: [1", "translate: [-1").replace(
            "translate: [0.9", "translate: [-0.9").replace(
            "{name: j0, translate: [0, 0, 0], jointOrient: [0, 0, 0]}",
            "{name: j0, translate: [0, 0, 0], jointOrient: [0, 180, 0]}")
    locs = "".join(f"  - {{name: cv{i}, type: locator}}\n" for i in range(cvs.shape[1]))
    anim = "".join(animate(f"cv{i}", cvs[:, i]) for i in range(cvs.shape[1]))
    return spec(tmp_path, f"""frames: "1:{len(cvs)}"
{body}
transforms:
{locs}
ik:
  - {{type: spline, name: h, startJoint: j0, endJoint: j4,
     curve: {{cvs: [{', '.join(f'cv{i}' for i in range(cvs.shape[1]))}]}}}}
animation:
{anim}{extra}""")


def reference_curve(cv: np.ndarray, degree: int = 3):
    """scipy's clamped uniform B-spline through control points cv (C, 3)."""
    inner = np.linspace(0, 1, len(cv) - degree + 1)[1:-1]
    knots = np.r_[[0.0] * (degree + 1), inner, [1.0] * (degree + 1)]
    return scipy.interpolate.BSpline(knots, cv, degree)


def distance_to_curve(curve, point) -> float:
    u = np.linspace(0, 1, 2001)
    best = u[np.argmin(np.linalg.norm(curve(u) - point, axis=1))]
    res = scipy.optimize.minimize_scalar(lambda s: np.sum((curve(s) - point) ** 2),
                                         bounds=(max(0, best - 1e-3), min(1, best + 1e-3)),
                                         method="bounded", options={"xatol": 1e-14})
    return float(np.sqrt(min(res.fun, *(np.sum((curve(s) - point) ** 2) for s in (0.0, 1.0)))))


def on_curve_or_run_on(curve, point) -> bool:
    """On the curve, or on the straight run-on past its end along the end tangent."""
    if distance_to_curve(curve, point) < 1e-7:
        return True
    offset, tangent = point - curve(1.0), unit(curve.derivative()(1.0))
    return bool(np.linalg.norm(perp(offset, tangent)) < 1e-9 and offset @ tangent > 0)


def wavy_cvs(frames: int, scale: float = 1.0) -> np.ndarray:
    base = np.stack([np.linspace(0, 4.4, 5), np.zeros(5), np.zeros(5)], -1)
    t = np.linspace(0, 1, frames)[:, None, None]
    wobble = np.stack([np.zeros(5), np.sin(np.arange(5) * 1.3), np.cos(np.arange(5))], -1)
    return (base + t * wobble * 0.8) * scale


def test_spline_joints_lie_on_the_curve_with_chords_equal_to_bones(tmp_path):
    cvs = wavy_cvs(6)
    r = spline_chain(tmp_path, cvs).evaluate(np.arange(1.0, 7))
    P = np.stack(pos(r, "j0", "j1", "j2", "j3", "j4"), axis=1)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P, axis=1), axis=-1),
                               np.broadcast_to(BONES, (6, 4)), atol=1e-9)
    for f in range(6):
        curve = reference_curve(cvs[f])
        np.testing.assert_allclose(P[f, 0], curve(0.0), atol=1e-12)
        for j in range(1, 5):
            assert distance_to_curve(curve, P[f, j]) < 1e-7
        # each joint is the *first* point along the curve at its bone length
        u = np.linspace(0, 1, 4001)
        d = np.linalg.norm(curve(u) - P[f, 0], axis=1)
        first = u[np.argmax(d >= BONES[0])]
        assert np.linalg.norm(curve(first) - P[f, 1]) < 2e-3


@pytest.mark.parametrize("x_back", [False, True])
def test_spline_twist_is_linear_from_roll_to_roll_plus_twist(tmp_path, x_back):
    cvs = wavy_cvs(4)
    p = spline_chain(tmp_path, cvs, x_back=x_back)
    frames = np.arange(1.0, 5)
    plain = p.evaluate(frames)
    roll, twist = 20.0, -130.0
    r = p.evaluate(frames, {"h.roll": roll, "h.twist": twist})
    sense = -1.0 if x_back else 1.0
    for i in range(4):
        name, child = f"j{i}", f"j{i + 1}"
        np.testing.assert_allclose(r.matrices[name][:, :3, 3], plain.matrices[name][:, :3, 3],
                                   atol=1e-9)
        bone = unit(plain.matrices[child][:, :3, 3] - plain.matrices[name][:, :3, 3])
        angle = np.radians(sense * (roll + twist * i / 3))
        spin = Rotation.from_rotvec(bone * angle).as_matrix()
        np.testing.assert_allclose(r.matrices[name][:, :3, :3],
                                   spin @ plain.matrices[name][:, :3, :3], atol=1e-9)


def test_spline_shorter_than_the_chain_runs_on_along_the_end_tangent(tmp_path):
    cvs = wavy_cvs(3, scale=0.4)
    r = spline_chain(tmp_path, cvs).evaluate(np.arange(1.0, 4))
    P = np.stack(pos(r, "j0", "j1", "j2", "j3", "j4"), axis=1)
    assert np.isfinite(P).all()
    np.testing.assert_allclose(np.linalg.norm(np.diff(P, axis=1), axis=-1),
                               np.broadcast_to(BONES, (3, 4)), atol=1e-9)
    for f in range(3):
        curve = reference_curve(cvs[f])
        end, tangent = curve(1.0), unit(curve.derivative()(1.0))
        # the last joint is beyond the curve: on the tangent line after the end
        offset = P[f, -1] - end
        np.testing.assert_allclose(perp(offset, tangent), 0, atol=1e-9)
        assert offset @ tangent > 0


def test_spline_stretch_fits_the_chain_to_the_curve(tmp_path):
    """One scale for every bone, the end joint on the curve's end, joints on the curve."""
    frames = np.arange(1.0, 4)
    for scale in (1.6, 0.5):
        cvs = wavy_cvs(3, scale=scale)
        r = spline_chain(tmp_path, cvs).evaluate(frames, {"h.stretch": 1})
        P = np.stack(pos(r, "j0", "j1", "j2", "j3", "j4"), axis=1)
        ratio = np.linalg.norm(np.diff(P, axis=1), axis=-1) / BONES
        np.testing.assert_allclose(ratio, ratio[:, :1] * np.ones(4), rtol=1e-9)
        for f in range(3):
            curve = reference_curve(cvs[f])
            np.testing.assert_allclose(P[f, -1], curve(1.0), atol=1e-9)
            for j in range(5):
                assert distance_to_curve(curve, P[f, j]) < 1e-7
            # the bones' sum is a little less than the arc length (chords)
            speed = curve.derivative()
            arc = scipy.integrate.quad(lambda s: np.linalg.norm(speed(s)), 0, 1, limit=200)[0]
            assert 0.95 * arc < ratio[f, 0] * BONES.sum() <= arc + 1e-9


def test_spline_through_the_chain_keeps_the_rest_pose_and_follows_its_skin(tmp_path):
    fk_body = CHAIN5 + "  - {name: drv, translate: [2, 0, 0]}\n  - {name: anchor}\n"
    body = fk_body + """
ik:
  - type: spline
    name: h
    startJoint: j0
    endJoint: j4
    curve:
      through: chain
      skin: {influences: [anchor, drv], weights: {anchor: [[0, 1], [1, 1], [2, 0.5]], drv: [[2, 0.5], [3, 1], [4, 1]]}}
animation:
  drv.rotateY: {keys: [[1, 0], [3, 40]], tangents: linear}
  drv.translateY: {keys: [[1, 0], [3, 1]], tangents: linear}
"""
    fk = spec(tmp_path, fk_body, "fk.yaml").evaluate([1.0])
    p = spec(tmp_path, "frames: '1:3'\n" + body, "ik.yaml")
    r = p.evaluate([1.0, 2.0, 3.0])
    for j in range(5):
        np.testing.assert_allclose(r.matrices[f"j{j}"][0], fk.matrices[f"j{j}"][0], atol=1e-9)
    # the curve: interpolating through the rest joints (chord-length parameters,
    # averaged knots), its CVs skinned to j0 (still) and drv (moving)
    rest = np.stack([fk.matrices[f"j{j}"][0, :3, 3] for j in range(5)])
    chords = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    u = np.r_[0, np.cumsum(chords)] / chords.sum()
    knots = np.r_[[0.0] * 4, [u[1:4].mean()], [1.0] * 4]
    basis = scipy.interpolate.BSpline(knots, np.eye(5), 3)(u)
    cv_rest = np.linalg.solve(basis, rest)
    w = np.array([[1, 0], [1, 0], [0.5, 0.5], [0, 1], [0, 1]])
    drv_rest = fk.matrices["drv"][0]
    for f in range(3):
        move = r.matrices["drv"][f] @ np.linalg.inv(drv_rest)
        moved = cv_rest @ move[:3, :3].T + move[:3, 3]
        cv = w[:, :1] * cv_rest + w[:, 1:] * moved
        curve = scipy.interpolate.BSpline(knots, cv, 3)
        P = np.stack([r.matrices[f"j{j}"][f, :3, 3] for j in range(5)])
        np.testing.assert_allclose(P[0], curve(0.0), atol=1e-12)
        assert all(on_curve_or_run_on(curve, P[j]) for j in range(1, 5))
        np.testing.assert_allclose(np.linalg.norm(np.diff(P, axis=0), axis=1), chords, atol=1e-9)
    zero = p.evaluate([1.0, 2.0, 3.0], {"h.ikBlend": 0})
    for j in range(5):
        assert np.array_equal(zero.matrices[f"j{j}"], np.broadcast_to(fk.matrices[f"j{j}"],
                                                                       (3, 4, 4)))


def test_compiled_program_round_trips(tmp_path):
    from rigc.api import load

    p = spline_chain(tmp_path, wavy_cvs(3))
    target = tmp_path / "prog.rigc"
    p.save(target)
    q = load(target)
    a, b = p.evaluate([1.0, 2.5]), q.evaluate([1.0, 2.5])
    for name in a.matrices:
        np.testing.assert_array_equal(a.matrices[name], b.matrices[name])


# -- the shipped leg, through the CLI -------------------------------------------------

def cli_pose(tmp_path, frame, sets=()) -> dict[str, np.ndarray]:
    import json

    from helpers import ROOT, rigc

    joints = tmp_path / "j.json"
    args = ["pose", ROOT / "specs" / "leg_ikfk.yaml", "--frame", frame, "-o", tmp_path / "p.npz",
            "--joints", joints]
    for s in sets:
        args += ["--set", s]
    rigc(*args, check=True)
    return {k: np.array(v) for k, v in json.loads(joints.read_text()).items()}


@pytest.mark.parametrize("target", [[22.0, 40.0, 30.0], [-5.0, 20.0, -12.0]])
def test_leg_spec_puts_the_ankle_on_a_target_with_the_knee_in_the_pole_plane(tmp_path, target):
    sets = [f"leg_ik.translate{a}={v!r}" for a, v in zip("XYZ", target)] + ["leg_ik.ikBlend=1"]
    j = cli_pose(tmp_path, 1, sets)
    hip, knee, ankle, pole = (j[n][:3, 3] for n in ("hip", "knee", "ankle", "knee_pole"))
    target = np.array(target)
    assert np.linalg.norm(target - hip) < 45.099889 + 42.107007
    np.testing.assert_allclose(ankle, target, atol=1e-6)
    normal = unit(np.cross(target - hip, pole - hip))
    assert abs((knee - hip) @ normal) < 1e-6
    axis = unit(target - hip)
    assert perp(knee - hip, axis) @ perp(pole - hip, axis) > 0
    np.testing.assert_allclose(np.linalg.norm(knee - hip), 45.099889, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(ankle - knee), 42.107007, atol=1e-6)


def test_leg_spec_is_fk_while_ik_blend_is_zero(tmp_path):
    """Frame 26: ikBlend 0, hip.rotateZ -50 and knee.rotateZ 70 (keys): plain FK by scipy."""
    j = cli_pose(tmp_path, 26)

    def joint(t, jo, rz=0.0):
        m = np.eye(4)
        m[:3, :3] = Rotation.from_euler("xyz", jo, degrees=True).as_matrix() @ \
            Rotation.from_euler("z", rz, degrees=True).as_matrix()
        m[:3, 3] = t
        return m

    hip = joint([10, 95, 0], [-90, -3.814075, -90], -50)
    knee = hip @ joint([45.099889, 0, 0], [0, 0, 7.899692], 70)
    ankle = knee @ joint([42.107007, 0, 0], [0, 0, -67.520566])
    for name, m in (("hip", hip), ("knee", knee), ("ankle", ankle)):
        np.testing.assert_allclose(j[name], m, atol=1e-9)
