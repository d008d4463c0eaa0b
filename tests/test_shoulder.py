"""specs/shoulder.yaml through the real CLI: `rigc pose --joints` world matrices
satisfy the IK properties at every tested frame. Expectations are rebuilt
from the rest pose with scipy (the chain's interpolating B-spline, its
skin, the spline twist, the clavicle's aim and pole, the scapula's
counter-rotation) -- never from rigc's own IK code."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.interpolate
import scipy.optimize
from scipy.spatial.transform import Rotation

from helpers import ROOT, rigc
from rigc.api import load

SPEC = ROOT / "specs" / "shoulder.yaml"
FRAMES = [1, 20, 37.5]  # through the CLI; every golden frame through the API below
CHAIN = [f"sh_{i}" for i in range(1, 13)]


GOLDEN = [8, 16, 24, 30, 36, 44, 50, 56, 60]


@pytest.fixture(scope="module")
def poses(tmp_path_factory) -> dict[float, dict[str, np.ndarray]]:
    """World matrices per frame: `rigc pose --joints` for FRAMES, the API for GOLDEN."""
    out = tmp_path_factory.mktemp("shoulder")
    rigc("build", SPEC, "-o", out, check=True)
    program = out / "shoulder.rigc"
    result = {}
    for f in FRAMES:
        joints = out / f"j{f}.json"
        rigc("pose", program, "--frame", f, "-o", out / "p.npz", "--joints", joints, check=True)
        result[f] = {k: np.array(v) for k, v in json.loads(joints.read_text()).items()}
    batch = load(program).evaluate(GOLDEN, meshes=False).matrices
    for i, f in enumerate(GOLDEN):
        result[f] = {k: np.asarray(v[i]) for k, v in batch.items()}
    return result


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def perp(v, a):
    return v - (v @ a) * a


def segment_distance(p, a, b):
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def rest_curve(rest):
    """The chain's curve at rest: interpolating cubic through the rest joints
    (chord-length parameters, knots averaging 3 parameters, Piegl & Tiller
    9.2.1) and its control points' skin weights (1/d^4 to each influence's
    bone: clav -> clav_end, arm -> elbow)."""
    pts = np.stack([rest[n][:3, 3] for n in CHAIN])
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    u = np.r_[0, np.cumsum(chords)] / chords.sum()
    inner = [u[j:j + 3].mean() for j in range(1, len(u) - 3)]
    knots = np.r_[[0.0] * 4, inner, [1.0] * 4]
    colloc = scipy.interpolate.BSpline(knots, np.eye(len(pts)), 3)(u)
    cvs = np.linalg.solve(colloc, pts)
    d = np.stack([segment_distance(cvs, rest["clav"][:3, 3], rest["clav_end"][:3, 3]),
                  segment_distance(cvs, rest["arm"][:3, 3], rest["elbow"][:3, 3])], axis=1)
    w = (d.min(axis=1, keepdims=True) / d) ** 4
    return knots, cvs, w / w.sum(axis=1, keepdims=True), chords


def curve_at(pose, rest):
    knots, cvs, w, _ = rest_curve(rest)
    moved = []
    for name in ("clav", "arm"):
        m = pose[name] @ np.linalg.inv(rest[name])
        moved.append(cvs @ m[:3, :3].T + m[:3, 3])
    cv = w[:, :1] * moved[0] + w[:, 1:] * moved[1]
    return scipy.interpolate.BSpline(knots, cv, 3)


def distance_to_curve(curve, point) -> float:
    u = np.linspace(0, 1, 4001)
    best = u[np.argmin(np.linalg.norm(curve(u) - point, axis=1))]
    res = scipy.optimize.minimize_scalar(lambda s: np.sum((curve(s) - point) ** 2),
                                         bounds=(max(0, best - 1e-3), min(1, best + 1e-3)),
                                         method="bounded", options={"xatol": 1e-14})
    return float(np.sqrt(min(res.fun, *(np.sum((curve(s) - point) ** 2) for s in (0.0, 1.0)))))


def on_curve_or_run_on(curve, point) -> bool:
    """On the curve, or on the straight run-on past its end along the end tangent
    (the skinned curve gets a little shorter than the chain as the arm bends)."""
    if distance_to_curve(curve, point) < 1e-6:
        return True
    offset, tangent = point - curve(1.0), unit(curve.derivative()(1.0))
    return bool(np.linalg.norm(perp(offset, tangent)) < 1e-9 and offset @ tangent > 0)


def local(pose, name, parent):
    return pose[parent][:3, :3].T @ pose[name][:3, :3]


def test_rest_frame_is_the_rest_pose(poses):
    """Frame 1 has every key at its static value: the IK keeps the modelled pose."""
    rest = poses[1]
    pts = np.stack([rest[n][:3, 3] for n in CHAIN])
    np.testing.assert_allclose(pts, [[3, 146, 2], [6.396, 146.963, 1.344],
                                     [9.863, 147.723, 0.801], [13.378, 148.308, 0.354],
                                     [16.922, 148.745, -0.011], [20.487, 149.054, -0.305],
                                     [24.065, 149.253, -0.538], [27.65, 149.355, -0.716],
                                     [31.237, 149.372, -0.846], [34.827, 149.313, -0.934],
                                     [38.416, 149.187, -0.984], [42, 149, -1]], atol=1e-9)
    # the bone lengths the spec used to type as translates (six decimals, so 1e-6)
    bones = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    np.testing.assert_allclose(bones, [3.590337, 3.590618, 3.591275, 3.589447, 3.590424,
                                       3.591096, 3.590865, 3.589395, 3.591563, 3.591559,
                                       3.588911], atol=1e-6)
    # the clavicle lies along [2, 146, 4] -> [16, 149, -1] (the arm's rest position)
    np.testing.assert_allclose(rest["clav_end"][:3, 3], [16, 149, -1], atol=1e-5)


@pytest.mark.parametrize("frame", FRAMES + GOLDEN)
def test_spline_chain_lies_on_its_skinned_curve(poses, frame):
    pose, rest = poses[frame], poses[1]
    curve = curve_at(pose, rest)
    chords = rest_curve(rest)[3]
    pts = np.stack([pose[n][:3, 3] for n in CHAIN])
    np.testing.assert_allclose(pts[0], curve(0.0), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), chords, atol=1e-9)
    on = [distance_to_curve(curve, p) < 1e-6 for p in pts[1:]]
    assert all(on[:9])  # at least the first ten joints are on the curve
    assert all(on_curve_or_run_on(curve, p) for p in pts[1:])


@pytest.mark.parametrize("frame", FRAMES + GOLDEN)
def test_spline_twist_is_the_course_expression_spread_linearly(poses, frame):
    """twist = (arm_half.rotateX * -2) * .75, spread from 0 at sh_1 to all of it
    at sh_11, about each bone in the sense of the joint's X (which points back)."""
    pose, rest = poses[frame], poses[1]
    half = local(pose, "arm_half", "spine_2")
    half_rx = np.degrees(np.arctan2(half[2, 1], half[1, 1]))
    twist = (half_rx * -2) * .75
    for i, name in enumerate(CHAIN[:-1]):
        child = CHAIN[i + 1]
        a = unit(rest[child][:3, 3] - rest[name][:3, 3])
        b = unit(pose[child][:3, 3] - pose[name][:3, 3])
        axis = np.cross(a, b)
        angle = np.arctan2(np.linalg.norm(axis), a @ b)
        swing = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle if angle > 1e-12 else
                                     np.zeros(3))
        x_sense = np.sign(rest[name][:3, 0] @ a)
        assert x_sense == -1  # the chain's X axes point back towards the neck
        roll = Rotation.from_rotvec(b * np.radians(x_sense * twist * i / 10))
        expected = (roll * swing).as_matrix() @ rest[name][:3, :3]
        np.testing.assert_allclose(pose[name][:3, :3], expected, atol=1e-8)


@pytest.mark.parametrize("frame", FRAMES + GOLDEN)
def test_clavicle_aims_at_its_handle_with_y_towards_the_pole(poses, frame):
    pose = poses[frame]
    start = pose["clav"][:3, 3]
    aim = unit(pose["clav_ik"][:3, 3] - start)
    np.testing.assert_allclose(pose["clav"][:3, 0], aim, atol=1e-9)
    up = unit(perp(pose["clav_pole"][:3, 3] - start, aim))
    np.testing.assert_allclose(pose["clav"][:3, 1], up, atol=1e-9)
    # the handle rides on the arm (its parent), at the arm's origin
    np.testing.assert_allclose(pose["clav_ik"], pose["arm"], atol=1e-12)


@pytest.mark.parametrize("frame", FRAMES + GOLDEN)
def test_scapula_counter_rotates(poses, frame):
    """scapula.rotateY = clav_half.rotateY * -2 (clav_half has the clavicle's joint orient:
    X at clav_end, Y towards the pole, under the world-aligned spine_2)."""
    pose, rest = poses[frame], poses[1]
    start = rest["clav"][:3, 3]
    x = unit(rest["clav_end"][:3, 3] - start)
    y = unit(perp(rest["clav_pole"][:3, 3] - start, x))
    jo = np.column_stack([x, y, np.cross(x, y)])
    half = jo.T @ local(pose, "clav_half", "spine_2")
    half_ry = np.degrees(np.arctan2(half[0, 2], half[0, 0]))
    scap = local(pose, "scapula", "clav")
    np.testing.assert_allclose(scap, Rotation.from_euler(
        "y", half_ry * -2, degrees=True).as_matrix(), atol=1e-9)


def test_the_rig_moves(poses):
    """The tested frames are not all the rest pose: arm up, forward, twisting."""
    rest = poses[1]
    assert np.linalg.norm(poses[20]["sh_12"][:3, 3] - rest["sh_12"][:3, 3]) > 5
    assert np.linalg.norm(poses[30]["clav_end"][:3, 3] - rest["clav_end"][:3, 3]) > 1
    half = local(poses[37.5], "arm_half", "spine_2")
    assert abs(np.degrees(np.arctan2(half[2, 1], half[1, 1]))) > 20
