"""Twist distribution against closed forms, scipy's swing-twist, and the course's constraint trick."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import spec
from rigc.errors import SpecError

ARM = """
        joints:
          - {name: elbow, rotate: [0, 0, 20]}
          - {name: wrist, parent: elbow, translate: [10, 0, 0]}
          - {name: wrist_rest, parent: elbow, translate: [10, 0, 0]}
          - {name: wrist_half, parent: elbow, translate: [10, 0, 0]}
          - {name: t1, parent: elbow, translate: [7.5, 0, 0]}
          - {name: t2, parent: elbow, translate: [5, 0, 0]}
          - {name: t3, parent: elbow, translate: [2.5, 0, 0]}
"""


def local_roll(res, joint):
    """Rotation vector (degrees) of a joint relative to the elbow."""
    rel = np.swapaxes(res.matrices["elbow"][:, :3, :3], -1, -2) @ res.matrices[joint][:, :3, :3]
    return np.degrees(Rotation.from_matrix(rel).as_rotvec())


def roll_curve(lo, hi, frames):
    return f"wrist.rotateX: {{keys: [[1, {lo}], [{frames}, {hi}]], tangents: linear}}"


def test_pure_roll_gives_exactly_k_theta(tmp_path):
    n = 359
    p = spec(tmp_path, ARM + f"""
        frames: "1:{n}"
        twist:
          - {{name: tw, driver: wrist, joints: [t1, t2, t3], multipliers: [0.9, 0.5, 0.2]}}
        animation:
          {roll_curve(-179, 179, n)}
        """)
    frames = np.arange(1.0, n + 1)
    theta = -179 + (frames - 1)
    res = p.evaluate(frames)
    for joint, k in (("t1", 0.9), ("t2", 0.5), ("t3", 0.2)):
        roll = local_roll(res, joint)
        np.testing.assert_allclose(roll[:, 0], k * theta, atol=1e-9)
        np.testing.assert_allclose(roll[:, 1:], 0, atol=1e-9)


def test_continuous_past_180_to_400(tmp_path):
    """Multiplier 0.5 tells the branches apart: 0.5 · 400° = 200°, not 0.5 · 40°."""
    n = 401
    p = spec(tmp_path, ARM + f"""
        frames: "1:{n}"
        twist:
          - {{name: tw, driver: wrist, joints: [t2], multipliers: [0.5]}}
        animation:
          {roll_curve(0, 400, n)}
        """)
    frames = np.arange(1.0, n + 1)
    res = p.evaluate(frames)
    rel = np.swapaxes(res.matrices["elbow"][:, :3, :3], -1, -2) @ res.matrices["t2"][:, :3, :3]
    expected = Rotation.from_euler("x", 0.5 * (frames - 1)[:, None], degrees=True).as_matrix()
    np.testing.assert_allclose(rel, expected, atol=1e-12)


def scipy_twist(rot: Rotation) -> np.ndarray:
    """Twist about the body X axis (q = swing · twist, twist first): 2·atan2(q_x, q_w), degrees."""
    q = rot.as_quat(canonical=True)  # w >= 0: the angle is in [-180°, 180°]
    return np.degrees(2 * np.arctan2(q[:, 0], q[:, 3]))


def wrapped(a):
    """Angle differences folded into [-180°, 180°) (world matrices show angles mod 360°)."""
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def test_swing_twist_with_swing_and_the_half_constraint_departure(tmp_path):
    """The twist node equals the true swing-twist; the course's trick departs from it with swing.

    Measured departure of 2 · wrist_half.rotateX (X-only orient constraint,
    50/50 wrist / wrist_rest) from the true twist, over rolls in [-170°, 170°]
    for a few swings (wrist rotateY, rotateZ; xyz order): printed with -s,
    and bounded by the measured values (rounded up).
    """
    rolls = np.linspace(-170, 170, 69)
    swings = [(0, 0), (0, 30), (20, 0), (30, 30), (45, 45)]
    bounds = [1e-9, 1e-9, 3.3, 8.3, 23.5]  # measured: 0, 0, 3.218, 8.184, 23.436
    poses = np.array([(r, y, z) for y, z in swings for r in rolls])
    frames = np.arange(1.0, len(poses) + 1)

    def keys(values):
        return "{keys: [" + ", ".join(f"[{f:g}, {float(v)!r}]" for f, v in zip(frames, values)) + \
            "], tangents: linear}"

    p = spec(tmp_path, ARM + f"""
        frames: "1:{len(poses)}"
        constraints:
          - {{type: orient, driven: wrist_half, targets: [wrist, wrist_rest], axes: [x]}}
        twist:
          - {{name: tw, driver: wrist, joints: [t1], multipliers: [1]}}
        animation:
          wrist.rotateX: {keys(poses[:, 0])}
          wrist.rotateY: {keys(poses[:, 1])}
          wrist.rotateZ: {keys(poses[:, 2])}
        """)
    res = p.evaluate(frames)
    truth = scipy_twist(Rotation.from_euler("xyz", poses, degrees=True))
    np.testing.assert_allclose(wrapped(local_roll(res, "t1")[:, 0] - truth), 0, atol=1e-9)
    departure = np.abs(wrapped(2 * local_roll(res, "wrist_half")[:, 0] - truth))
    worst = departure.reshape(len(swings), len(rolls)).max(axis=1)
    print("\nmax |2·wrist_half.rotateX - twist| (deg) per swing (ry, rz):",
          {f"{s}": round(float(w), 3) for s, w in zip(swings, worst)})
    assert np.all(worst <= bounds)
    assert worst[-1] > 20  # a 45°/45° swing makes the trick miss by more than 20°


def test_reference_rest(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: root}
          - {name: drv, parent: root, rotate: [30, 0, 0]}
          - {name: j, parent: root}
        twist:
          - {name: tw, driver: drv, reference: rest, joints: [j]}
        """)
    m = p.evaluate([1], {"drv.rotateX": 100}).matrices["j"][0, :3, :3]
    np.testing.assert_allclose(m, Rotation.from_euler("x", 70, degrees=True).as_matrix(), atol=1e-12)
    rest = p.evaluate([1]).matrices["j"][0, :3, :3]
    np.testing.assert_allclose(rest, np.eye(3), atol=1e-12)


def test_linear_falloff_and_other_axis(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: drv, rotateOrder: yzx}
          - {name: a}
          - {name: b}
          - {name: c}
        twist:
          - {name: tw, driver: drv, axis: y, joints: [a, b, c], falloff: linear}
        """)
    res = p.evaluate([1], {"drv.rotateY": 120})
    for joint, k in (("a", 1.0), ("b", 2 / 3), ("c", 1 / 3)):
        expected = Rotation.from_euler("y", k * 120, degrees=True).as_matrix()
        np.testing.assert_allclose(res.matrices[joint][0, :3, :3], expected, atol=1e-12)


def test_twist_attribute_is_driven(tmp_path):
    p = spec(tmp_path, ARM + """
        twist:
          - {name: tw, driver: wrist, joints: [t1]}
        """)
    assert p.attributes["tw.twist"].driver == "twist tw"
    with pytest.raises(SpecError, match="driven by twist tw"):
        p.evaluate([1], {"tw.twist": 3})


@pytest.mark.parametrize("extra, message", [
    ("twist:\n  - {name: tw, driver: wrist, joints: [t1, wrist]}", "is the driver"),
    ("twist:\n  - {name: tw, driver: wrist, joints: [t1, t1]}", "listed twice"),
    ("twist:\n  - {name: tw, driver: wirst, joints: [t1]}", "did you mean 'wrist'"),
    ("twist:\n  - {name: tw, driver: wrist, joints: [t1, t2], multipliers: [1]}",
     "1 multipliers for 2 joints"),
    ("twist:\n  - {name: tw, driver: wrist, joints: [t1], multipliers: [1], falloff: linear}",
     "not both"),
    ("twist:\n  - {name: tw, driver: wrist, joints: [t1]}\n"
     "animation:\n  t1.rotateX: {keys: [[1, 0]]}", "animated .* and also driven by twist tw"),
    ("twist:\n  - {name: tw, driver: wrist, joints: [t1]}\n"
     "constraints:\n  - {type: orient, driven: t1, targets: [wrist]}",
     "'t1.rotateX' has two drivers"),
])
def test_twist_errors(tmp_path, extra, message):
    import textwrap

    with pytest.raises(SpecError, match=message):
        spec(tmp_path, textwrap.dedent(ARM) + extra + "\n")


def test_course_spec_and_twist_node_spec_agree_inside_the_range():
    """specs/arm_wrist_twist.yaml (constraint + expressions) vs arm_wrist_twist_node3.yaml
    (the twist node with the course's three joints).

    The wrist's roll is inside (-180°, 180°) up to frame 44 (it passes 180°
    at frame 44.94): there both rigs give the same mesh; at frame 48 (300°)
    the course's half constraint has flipped to -30° and the twist node has not.
    """
    from helpers import ROOT
    from rigc.api import load

    frames = np.arange(1.0, 49)
    course = load(ROOT / "specs" / "arm_wrist_twist.yaml").evaluate(frames)
    node = load(ROOT / "specs" / "arm_wrist_twist_node3.yaml").evaluate(frames)
    a, b = course.meshes["arm_skin"], node.meshes["arm_skin"]
    np.testing.assert_allclose(a[:44], b[:44], atol=1e-9)
    roll = {name: local_roll(res, "twist_1")[-1, 0] for name, res in (("c", course), ("n", node))}
    assert roll["c"] == pytest.approx(0.9 * -60, abs=1e-9)  # 2 · 0.9 · (-30°)
    assert wrapped(roll["n"] - 0.9 * 300) == pytest.approx(0, abs=1e-9)


def _wrist_roll(frame: float) -> float:
    """specs/arm_wrist_twist_node.yaml's wrist.rotateX: linear through its five keys."""
    return float(np.interp(frame, [1, 12, 24, 36, 48], [0, 90, 170, -170, 300]))


def test_shipped_twist_node_spec_has_six_joints_at_k_sixths():
    """specs/arm_wrist_twist_node.yaml: twist_k sits at (7 - k)/6 of the 26 cm forearm and
    turns by (7 - k)/6 of the wrist's roll about the forearm (twist_1 at the wrist: 1;
    twist_6 nearest the elbow: 1/6), at every frame, past 180° too."""
    from helpers import ROOT
    from rigc.api import load

    frames = np.arange(1.0, 49)
    res = load(ROOT / "specs" / "arm_wrist_twist_node.yaml").evaluate(frames)
    elbow = res.matrices["elbow"]
    for k in range(1, 7):
        m = (7 - k) / 6
        local = np.linalg.inv(elbow) @ res.matrices[f"twist_{k}"]
        np.testing.assert_allclose(local[:, :3, 3], np.tile([26 * m, 0, 0], (48, 1)), atol=1e-9)
        want = Rotation.from_euler("x", [[m * _wrist_roll(f)] for f in frames], degrees=True)
        np.testing.assert_allclose(local[:, :3, :3], want.as_matrix(), atol=1e-9)
    assert f"twist_{7}" not in res.matrices


def test_shipped_twist_node_spec_keeps_82_percent_of_the_section_at_300_degrees():
    """At frame 48 (roll 300°, elbow straight) neighbouring influences differ by 50°, so
    the thinnest ring (a segment's midpoint, weights 1/2, 1/2) keeps cos²(25°) of its
    area (tests/test_collapse.py's closed form); with the course's three joints the
    0.9 -> 1 step is 30° but 0.5 -> 0.9 is 120°: cos²(60°) = 1/4."""
    from helpers import ROOT
    from rigc.api import load

    def thinnest(name: str) -> float:
        """Smallest ratio of a ring's vector area at frame 48 to its rest area (16 sides)."""
        points = load(ROOT / "specs" / f"{name}.yaml").evaluate([1.0, 48.0]).meshes["arm_skin"]
        rings = points.reshape(2, -1, 16, 3)
        centred = rings - rings.mean(axis=2, keepdims=True)
        area = np.linalg.norm(np.cross(centred, np.roll(centred, -1, axis=2)).sum(axis=2), axis=-1)
        return float((area[1] / area[0]).min())

    assert thinnest("arm_wrist_twist_node") == pytest.approx(np.cos(np.radians(25)) ** 2,
                                                             abs=1e-9)
    assert thinnest("arm_wrist_twist_node3") == pytest.approx(0.25, abs=1e-9)


def test_expression_reads_the_twist_attribute(tmp_path):
    p = spec(tmp_path, ARM + """
        twist:
          - {name: tw, driver: wrist, joints: [t1], multipliers: [1]}
        expressions: |
          t2.rotateX = tw.twist * 0.25;
        """)
    res = p.evaluate([1], {"wrist.rotateX": 200})
    np.testing.assert_allclose(local_roll(res, "t2")[0], [50, 0, 0], atol=1e-9)
