"""Dynamic curves: closed forms (pendulum, catenary), constraints, colliders, energy,
attract, driven chains, attributes, determinism and caching, located errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from helpers import rigc, spec
from rigc.errors import SpecError
from rigc.evaluate import simulation
from rigc.kernels import strands, strands_fast
from rigc.ops.dynamic_curves import DynamicCurvesOp

G = 980.0


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))


def settings(frames, gravity=(0.0, -G, 0.0), stiffness=0.0, attract=0.0, damping=0.0,
             drag=0.0, substeps=4, iterations=4):
    return np.tile([*gravity, stiffness, attract, damping, drag, substeps, iterations],
                   (frames, 1)).astype(np.float64)


def still(rest, frames):
    """rest (S, N, 3) held for `frames` frames, no colliders: the kernel's arguments."""
    return (np.broadcast_to(rest, (frames,) + rest.shape), np.zeros((frames, 0, 3)),
            np.zeros((frames, 0, 2, 3)))


def kernel(rest, locked, spheres=(), capsules=()):
    inv = np.ones(rest.shape[1])
    inv[list(locked)] = 0.0
    return strands.StrandKernel(np.linalg.norm(np.diff(rest, axis=1), axis=-1), inv,
                                np.array(spheres, dtype=float), np.array(capsules, dtype=float))


def step_frames(k, rest_frames, setting_rows, spheres, caps, fps=24.0):
    """Advance one frame at a time: (positions (C, S, N, 3), velocities (C, S, N, 3))."""
    state = k.initial(rest_frames[0], spheres[0], caps[0])
    xs, vs = [], []
    for f in range(len(rest_frames)):
        x, state = k.advance(state, rest_frames[f:f + 1], setting_rows[f:f + 1],
                             spheres[f:f + 1], caps[f:f + 1], fps)
        xs.append(x[0])
        vs.append(state["v"])
    return np.array(xs), np.array(vs)


# -- closed forms ---------------------------------------------------------------------
def test_pendulum_period_is_two_pi_root_l_over_g(tmp_path):
    """A single segment, base locked, no damping, 3 degrees: T = 2 pi sqrt(L / g) within 2 %
    (the small-amplitude correction is 1 + theta^2 / 16 = 1.00017)."""
    length, theta = 25.0, np.radians(3.0)
    tip = [float(length * np.sin(theta)), float(100 - length * np.cos(theta)), 0.0]
    p = spec(tmp_path, f"""
        fps: 24
        frames: "1:200"
        dynamicCurves:
          - {{name: pend, points: [[0, 100, 0], {tip}], substeps: 8}}
        """)
    frames = np.arange(1.0, 201.0)
    x = p.evaluate_slots(frames, ["pend.curves"], {})["pend.curves"][:, 0, 1, 0]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    crossing = frames[up] - x[up] / (x[up + 1] - x[up])  # linear between frames
    period = np.diff(crossing).mean() / 24.0
    expected = 2 * np.pi * np.sqrt(length / G)
    assert len(up) >= 5
    assert abs(period / expected - 1) < 0.02


def v_chain(segments, span, length):
    """A rest chain (1, segments+1, 3): ends at (0, 0, 0) and (span, 0, 0), the middle
    point below, total length `length` (a V of two straight runs)."""
    half = segments // 2
    depth = np.sqrt((length / 2) ** 2 - (span / 2) ** 2)
    a = np.linspace(0, 1, half + 1)[:, None] * np.array([span / 2, -depth, 0.0])
    b = np.array([span / 2, -depth, 0.0]) + np.linspace(0, 1, segments - half + 1)[1:, None] * \
        np.array([span / 2, depth, 0.0])
    return np.concatenate([a, b])[None]


def settle(k, rest, damping, frames=200):
    """(positions at the last frame (S, N, 3), velocities there)."""
    r, s, c = still(rest, frames)
    state = k.initial(rest, s[0], c[0])
    xs, state = k.advance(state, r, settings(frames, damping=damping), s, c, 24.0)
    return xs[-1], state["v"]


def test_hanging_chain_lies_on_the_catenary():
    """24 segments, both ends at height 0, span 60, length 100, stiffness 0, damping 5:
    settled (no point faster than 1e-6 x length per second), every point lies within
    1 % of the length of the catenary y = a cosh((x - d/2) / a) + c through the ends,
    with a solved from 2 a sinh(d / 2a) = L."""
    span, length = 60.0, 100.0
    rest = v_chain(24, span, length)
    x, v = settle(kernel(rest, [0, 24]), rest, damping=5.0)
    assert np.linalg.norm(v, axis=-1).max() < 1e-6 * length
    x = x[0]
    a = brentq(lambda a: 2 * a * np.sinh(span / (2 * a)) - length, 1.0, 1e4)
    s = np.linspace(0, span, 20001)
    curve = np.stack([s, a * np.cosh((s - span / 2) / a) - a * np.cosh(span / (2 * a)),
                      np.zeros_like(s)], -1)
    dist = np.linalg.norm(x[:, None] - curve[None], axis=-1).min(axis=1)
    assert dist.max() < 0.01 * length
    assert dist.max() > 0  # the chain moved off its V onto the curve
    np.testing.assert_allclose(np.linalg.norm(np.diff(x, axis=0), axis=1), length / 24,
                               rtol=1e-4)


def test_base_lock_only_settles_straight_down():
    span, length = 60.0, 100.0
    rest = v_chain(24, span, length)
    x, v = settle(kernel(rest, [0]), rest, damping=5.0)
    x = x[0]
    arc = np.r_[0, np.cumsum(np.full(24, length / 24))]
    assert np.linalg.norm(v, axis=-1).max() < 1e-6 * length
    np.testing.assert_allclose(x[:, 0], 0.0, atol=1e-3 * length)
    np.testing.assert_allclose(x[:, 1], -arc, atol=1e-3 * length)


def shake(frames, fps=24.0):
    """A head-shake: the head turns about Y, +-60 degrees at 1.5 Hz, and bobs."""
    t = np.arange(frames) / fps
    angle = np.radians(60.0) * np.sin(2 * np.pi * 1.5 * t)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.zeros((frames, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1, -s, c
    lift = 5.0 * np.sin(2 * np.pi * 3.0 * t)
    return rot, lift


def test_lengths_keep_their_rest_length_during_a_shake():
    """16 points hanging off a shaken head, stiffness on, the default 4 iterations: every
    segment keeps its rest length to 1e-4 relative at every frame."""
    n, frames = 16, 96
    rest0 = np.stack([np.full(n, 8.0), 150 - np.linspace(0, 30, n), np.zeros(n)], -1)
    rot, lift = shake(frames)
    rest = np.einsum("fij,nj->fni", rot, rest0)[:, None]
    rest[..., 1] += lift[:, None, None]
    k = kernel(rest[0], [0])
    state = k.initial(rest[0], np.zeros((0, 3)), np.zeros((0, 2, 3)))
    x, _ = k.advance(state, rest, settings(frames, stiffness=200.0, damping=1.0),
                     np.zeros((frames, 0, 3)), np.zeros((frames, 0, 2, 3)), 24.0)
    lengths = np.linalg.norm(np.diff(x, axis=2), axis=-1)
    assert np.abs(x[:, 0, -1] - rest[:, 0, -1]).max() > 1.0  # it did swing
    np.testing.assert_allclose(lengths, 2.0, rtol=1e-4)


def test_no_point_inside_the_head_sphere_after_any_step():
    """200 strands on a head that shakes them into itself: after every frame no free point
    is inside the sphere by more than 1e-6 x its radius (locked roots are exempt)."""
    rng = np.random.default_rng(3)
    radius, frames, n = 10.0, 72, 8
    up = rng.normal(size=(200, 3))
    up[:, 1] = np.abs(up[:, 1]) + 0.3
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    side = np.cross(up, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    # roots on the sphere, each strand a straight line tangent to it (so it falls onto it)
    rest0 = up[:, None] * radius + np.linspace(0, 12, n)[None, :, None] * side[:, None]
    rot, lift = shake(frames)
    rest = np.einsum("fij,snj->fsni", rot, rest0)
    rest[..., 1] += lift[:, None, None]
    centres = np.zeros((frames, 1, 3))
    centres[:, 0, 1] = lift
    k = kernel(rest0, [0], spheres=[radius])
    state = k.initial(rest[0], centres[0], np.zeros((0, 2, 3)))
    x, _ = k.advance(state, rest, settings(frames, damping=0.5), centres,
                     np.zeros((frames, 0, 2, 3)), 24.0)
    dist = np.linalg.norm(x[:, :, 1:] - centres[:, :, None], axis=-1)
    assert (dist < radius * 1.01).mean() > 0.2  # many strands lie on the head
    assert dist.min() >= radius * (1 - 1e-6)


def test_capsule_collider_keeps_points_out_and_the_collider_wins():
    """A strand falling across a capsule (its base locked inside it: exempt): no free point
    inside the radius at any frame, and the strand comes to lie on it."""
    rest = np.stack([np.linspace(-5, 15, 21), np.full(21, 1.0), np.zeros(21)], -1)[None]
    frames = 48
    caps = np.zeros((frames, 1, 2, 3))
    caps[:, 0, 0], caps[:, 0, 1] = [-3.0, 0.0, -20.0], [-3.0, 0.0, 20.0]
    k = kernel(rest, [0], capsules=[4.0])
    state = k.initial(rest, np.zeros((0, 3)), caps[0])
    x, _ = k.advance(state, np.broadcast_to(rest, (frames,) + rest.shape),
                     settings(frames, damping=1.0), np.zeros((frames, 0, 3)), caps, 24.0)
    axis_dist = np.hypot(x[..., 0] + 3.0, x[..., 1])
    assert axis_dist[1:, :, 1:].min() >= 4.0 * (1 - 1e-6)  # frame 0 is the rest shape
    assert axis_dist[0, 0, 0] < 4.0  # the locked base inside stays put
    assert np.isclose(axis_dist[1:, 0, 1:], 4.0, rtol=1e-9).sum() > 20  # it touches


def test_energy_never_increases_with_damping():
    """No driving motion, damping 0.5, bending stiffness 50: kinetic + gravity + bending
    energy, frame to frame, never grows (beyond round-off)."""
    n = 12
    rest = np.stack([np.linspace(0, 22, n), np.zeros(n), np.zeros(n)], -1)[None]  # level
    frames = 144
    k = kernel(rest, [0])
    rests, spheres, caps = still(rest, frames)
    xs, vs = step_frames(k, rests, settings(frames, stiffness=50.0, damping=0.5), spheres, caps)
    e = np.array([strands.energy(x, v, rest, k.inv_mass, np.array([0.0, -G, 0.0]), 50.0)
                  for x, v in zip(xs, vs)])
    assert e[0] - e[-1] > 1e4  # it fell and swung
    assert np.all(np.diff(e) <= 1e-9 * np.abs(e).max())


# -- the node in a rig ----------------------------------------------------------------
TAIL = """
    fps: 24
    frames: "1:72"
    joints:
      - {{name: hip, translate: [0, 100, 0]}}
      - {{name: tail_1, parent: hip, translate: [0, 0, -6]}}
      - {{name: tail_2, parent: tail_1, translate: [0, 0, -6]}}
      - {{name: tail_3, parent: tail_2, translate: [0, 0, -6]}}
      - {{name: tail_4, parent: tail_3, translate: [0, 0, -6]}}
      - {{name: tail_5, parent: tail_4, translate: [0, 0, -6]}}
    {dyn}
    animation:
      hip.rotateY: {{keys: [[1, 0], [12, 50], [24, -50], [36, 30], [48, 0]]}}
      hip.translateY: {{keys: [[1, 100], [18, 108], [36, 100]]}}
    {extra}
"""
CHAIN = "[tail_1, tail_2, tail_3, tail_4, tail_5]"


def tail(tmp_path, settings_text="damping: 2, stiffness: 100", extra="", drive=True,
         name="t.yaml"):
    drive_text = f", drive: {CHAIN}" if drive else ""
    dyn = f"dynamicCurves:\n      - {{name: tail_dyn, chain: {CHAIN}{drive_text}, " \
          f"{settings_text}}}"
    return spec(tmp_path, TAIL.format(dyn=dyn, extra=extra), name)


def joint_positions(result):
    return np.stack([result.matrices[f"tail_{i}"][:, :3, 3] for i in range(1, 6)], 1)


def test_start_curve_attract_one_follows_the_animated_rest_exactly(tmp_path):
    """attract 1: the driven chain's world matrices are the rig without dynamics, every
    frame (to the float32 of the stored state)."""
    frames = np.arange(1.0, 73.0)
    plain = spec(tmp_path, TAIL.format(dyn="", extra=""), "plain.yaml").evaluate(frames)
    followed = tail(tmp_path, "startCurveAttract: 1, damping: 0").evaluate(frames)
    free = tail(tmp_path, "startCurveAttract: 0, damping: 0", name="free.yaml").evaluate(frames)
    for j in range(1, 6):
        np.testing.assert_allclose(followed.matrices[f"tail_{j}"],
                                   plain.matrices[f"tail_{j}"], atol=2e-5)
    assert np.abs(joint_positions(free) - joint_positions(plain)).max() > 1.0


def test_driven_joints_sit_on_the_curve_and_before_the_start_are_the_rest(tmp_path):
    frames = np.arange(-5.0, 73.0)
    p = tail(tmp_path)
    result = p.evaluate(frames)
    curve = p.evaluate_slots(frames, ["tail_dyn.curves"], {})["tail_dyn.curves"][:, 0]
    np.testing.assert_allclose(joint_positions(result), curve, atol=1e-4)
    plain = spec(tmp_path, TAIL.format(dyn="", extra=""), "plain.yaml").evaluate(frames)
    before = frames <= 1
    np.testing.assert_allclose(joint_positions(result)[before],
                               joint_positions(plain)[before], atol=1e-9)
    assert np.abs(joint_positions(result) - joint_positions(plain)).max() > 1.0


def test_driven_rolls_have_no_flips_through_full_turns(tmp_path):
    """The hip spins 720 degrees about Y over 96 frames with the tail hanging off it:
    every joint's world rotation changes smoothly (a flip would be a half turn)."""
    p = spec(tmp_path, TAIL.format(
        dyn=f"dynamicCurves:\n      - {{name: tail_dyn, chain: {CHAIN}, drive: {CHAIN}, "
            "damping: 1}", extra="").replace(
        "hip.rotateY: {keys: [[1, 0], [12, 50], [24, -50], [36, 30], [48, 0]]}",
        "hip.rotateY: {keys: [[1, 0], [97, 720]], tangents: linear}"))
    frames = np.arange(1.0, 97.0)
    result = p.evaluate(frames)
    for j in range(1, 5):
        r = result.matrices[f"tail_{j}"][:, :3, :3]
        rel = np.einsum("fji,fjk->fik", r[:-1], r[1:])
        angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2,
                                             -1, 1)))
        assert angle.max() < 90.0, (j, angle.max())


def test_an_expression_changing_a_setting_per_frame_changes_the_motion(tmp_path):
    """Gravity switched off from frame 30 by an expression: identical motion before (the
    simulation at frame N depends on frames <= N only), different after."""
    frames = np.arange(1.0, 73.0)
    constant = tail(tmp_path).evaluate(frames)
    switched = tail(tmp_path, extra="expressions: |\n      tail_dyn.gravityY = frame < 30 ? "
                    "-980 : 0;", name="expr.yaml").evaluate(frames)
    a, b = joint_positions(constant), joint_positions(switched)
    np.testing.assert_array_equal(a[frames < 30], b[frames < 30])
    assert np.abs(a[frames > 40] - b[frames > 40]).max() > 1.0


def test_substeps_is_an_attribute_too(tmp_path):
    frames = np.arange(1.0, 40.0)
    p = tail(tmp_path)
    a = p.evaluate(frames)
    b = p.evaluate(frames, {"tail_dyn.substeps": 1})
    c = tail(tmp_path, "damping: 2, stiffness: 100, substeps: 1",
             name="one.yaml").evaluate(frames)
    assert np.abs(joint_positions(a) - joint_positions(b)).max() > 1e-3
    np.testing.assert_array_equal(joint_positions(b), joint_positions(c))


# -- determinism and caching --------------------------------------------------------------
def test_same_bytes_every_run_and_whatever_the_chunking(tmp_path, monkeypatch):
    frames = np.arange(1.0, 73.0)
    first = joint_positions(tail(tmp_path).evaluate(frames))
    again = joint_positions(tail(tmp_path).evaluate(frames))
    assert first.tobytes() == again.tobytes()
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    monkeypatch.setattr(simulation, "CHUNK_FRAMES", 7)
    chunked = joint_positions(tail(tmp_path).evaluate(frames))
    assert first.tobytes() == chunked.tobytes()


def test_resumed_from_a_checkpoint_equals_one_run(tmp_path, monkeypatch):
    """A bake stopped after its first chunks (the process gone: memory cleared), then asked
    for later frames, continues from the float64 checkpoint on disk: equal to one run."""
    monkeypatch.setattr(simulation, "CHUNK_FRAMES", 10)
    frames = np.arange(1.0, 73.0)
    p = tail(tmp_path)
    p.evaluate(frames[:25])  # simulates chunks 0..2
    resumed = joint_positions(tail(tmp_path).evaluate(frames))
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    whole = joint_positions(tail(tmp_path).evaluate(frames))
    assert resumed.tobytes() == whole.tobytes()


def test_pose_equals_bake_through_the_cli(tmp_path, monkeypatch):
    p = tail(tmp_path, "damping: 2, stiffness: 100, tube: {radius: 0.5, sides: 4}")
    path = p.spec_file
    rigc("bake", path, "--frames", "1:40", "-o", tmp_path / "b.npz", check=True)
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "other"))
    rigc("pose", path, "--frame", 29, "-o", tmp_path / "p.npz", check=True)
    with np.load(tmp_path / "p.npz") as posed, np.load(tmp_path / "b.npz") as baked:
        keys = [k for k in posed.files if "tail_dyn_tube" in k]
        assert keys
        for k in keys:
            np.testing.assert_array_equal(posed[k][0], baked[k][28])


def test_compiled_program_round_trip(tmp_path, monkeypatch):
    p = tail(tmp_path, extra="")
    p.save(tmp_path / "t.rigc")
    frames = np.array([1.0, 13.0, 20.5, 50.0])
    a = p.evaluate(frames).matrices["tail_4"]
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "fresh"))
    from rigc.api import load

    b = load(tmp_path / "t.rigc").evaluate(frames).matrices["tail_4"]
    assert a.tobytes() == b.tobytes()
    assert any(isinstance(op, DynamicCurvesOp) for op in load(tmp_path / "t.rigc").ops)


# -- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize("dyn, message", [
    ("{name: d, chain: [tail_1, tail_3]}", "'tail_3' is not a child of 'tail_1'"),  # CLI too
    ("{name: d, points: [[0, 1, 0], [0, 1, 0], [0, 2, 0]]}", "zero-length segment points 0 -> 1"),
    ("{name: d, chain: [tail_1, tail_2], colliders: [{sphere: {node: haed, radius: 2}}]}",
     "unknown node 'haed' (did you mean 'head'?)"),
    ("{name: d, on: {mesh: scalp, count: 20001, length: 3, segments: 4}}",
     "less than or equal to 20000"),
    ("{name: d, on: {mesh: scalp, count: 20, length: 3, segments: 129}}",
     "less than or equal to 128"),
    ("{name: d, chain: [tail_1, tail_2], substeps: 0}", "greater than or equal to 1"),
    ("{name: d, chain: [tail_1, tail_2], colliders: [{capsule: {from: hip, to: head, "
     "radius: -1}}]}", "greater than 0"),
])
def test_bad_specs_are_located_errors_exit_2(tmp_path, dyn, message):
    body = f"""
        fps: 24
        joints:
          - {{name: hip}}
          - {{name: head, parent: hip, translate: [0, 10, 0]}}
          - {{name: tail_1, parent: hip, translate: [0, 0, -6]}}
          - {{name: tail_2, parent: tail_1, translate: [0, 0, -6]}}
          - {{name: tail_3, parent: tail_2, translate: [0, 0, -6]}}
        meshes:
          - {{name: scalp, grid: {{size: [4, 4], divisions: [2, 2]}}}}
        dynamicCurves:
          - {dyn}
        """
    with pytest.raises(SpecError) as err:
        spec(tmp_path, body)
    assert message in err.value.message
    assert err.value.mark is not None and err.value.mark.line == 14
    if "tail_3" not in dyn:
        return  # one case through the CLI is enough: the same error path for all
    proc = rigc("build", tmp_path / "t.yaml", "-o", tmp_path / "t.rigc")
    assert proc.returncode == 2, proc.stderr
    assert "t.yaml:14:" in proc.stderr and "Traceback" not in proc.stderr


# -- strands on a mesh, tubes, locators ----------------------------------------------
SCALP = """
    fps: 24
    frames: "1:30"
    joints:
      - {{name: head, translate: [0, 150, 0]}}
    meshes:
      - {{name: scalp, grid: {{size: [10, 10], divisions: [4, 4], center: [0, 160, 0]}}}}
    deformers:
      - {{type: skinCluster, mesh: scalp, influences: [head]}}
    dynamicCurves:
      - {{name: hair, on: {{mesh: scalp, count: {count}, length: 6, segments: 6, seed: 7}},
         damping: 1, tube: {{radius: 0.2, sides: 5}}}}
    animation:
      head.rotateZ: {{keys: [[1, 0], [10, 30], [20, -20]]}}
      head.translateX: {{keys: [[1, 0], [15, 8]]}}
"""


def test_strand_roots_stick_to_the_deformed_mesh_and_grow_along_its_normal(tmp_path):
    from rigc.kernels.flesh import closest_on_mesh

    p = spec(tmp_path, SCALP.format(count=60))
    frames = np.arange(1.0, 31.0)
    result = p.evaluate(frames)
    curves = p.evaluate_slots(frames, ["hair.curves"], {})["hair.curves"]
    assert curves.shape == (30, 60, 7, 3)
    faces = next(m.faces for m in p.meshes if m.name == "scalp")
    for f in (0, 12, 29):
        closest, _, _ = closest_on_mesh(curves[f, :, 0], result.meshes["scalp"][f], faces)
        np.testing.assert_allclose(curves[f, :, 0], closest, atol=1e-4)
    rest = curves[0]  # the grid lies in y = 160 with its normal +Y: strands stand up
    np.testing.assert_allclose(rest[:, :, 1] - 160.0, np.broadcast_to(np.arange(7.0), (60, 7)),
                               atol=1e-5)
    assert np.abs(rest[:, 0, [0, 2]]).max() <= 5.0 + 1e-9  # roots on the 10 x 10 grid


def test_roots_are_area_uniform():
    """Two triangles of areas 1 and 2: a third of 4,000 roots on the small one (binomial
    standard deviation sqrt(4000 * 1/3 * 2/3) = 29.8: 5 sigma is 149)."""
    from rigc.nodes.dynamic_curves import _grow  # the sampling itself, without a rig

    class Item:  # the fields _grow reads
        on = type("On", (), {"mesh": "m", "count": 4000, "length": 1.0, "segments": 1,
                             "seed": 5})()

    class B:
        meshes = {}

        def mark(self, *a, **k):
            return None

        def mesh(self, name, mark):
            return type("M", (), {"rest": np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0],
                                                    [3, 0, 0], [3, 2, 0]], dtype=float),
                                  "faces": np.array([[0, 1, 2], [1, 3, 4]])})()

    rest, fields = _grow(Item(), B())
    small = int((fields["root_faces"][:, 0] == 0).sum())
    assert abs(small - 4000 / 3) < 149
    np.testing.assert_allclose(fields["root_bary"].sum(1), 1.0)
    assert (fields["root_bary"] >= 0).all()


def test_tube_rings_are_round_and_perpendicular(tmp_path):
    p = spec(tmp_path, SCALP.format(count=5))
    frames = np.arange(1.0, 31.0)
    tube = p.evaluate(frames).meshes["hair_tube"]
    curves = p.evaluate_slots(frames, ["hair.curves"], {})["hair.curves"]
    rings = tube.reshape(30, 5, 7, 5, 3)
    offset = rings - curves[:, :, :, None]
    np.testing.assert_allclose(np.linalg.norm(offset, axis=-1), 0.2, rtol=1e-6)
    tangent = np.gradient(curves, axis=2)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    np.testing.assert_allclose(np.einsum("fsnki,fsni->fsnk", offset, tangent), 0.0, atol=1e-6)
    faces = next(m.faces for m in p.meshes if m.name == "hair_tube")
    assert faces.shape == (5 * 6 * 5 * 2, 3) and faces.max() == 5 * 7 * 5 - 1


def test_locators_drive_a_spline_ik_curve(tmp_path):
    """A strap of 5 points hangs off `arm`; its point locators are a spline IK's CVs
    (degree 1: the curve is the simulated polyline), so the IK chain follows the
    simulation."""
    body = """
        fps: 24
        frames: "1:40"
        joints:
          - {name: arm, translate: [0, 100, 0]}
          - {name: s_1, parent: arm, translate: [2, 0, 0]}
          - {name: s_2, parent: s_1, translate: [4, 0, 0]}
          - {name: s_3, parent: s_2, translate: [4, 0, 0]}
          - {name: s_4, parent: s_3, translate: [4, 0, 0]}
        dynamicCurves:
          - {name: strap, points: [[2, 100, 0], [6, 100, 0], [10, 100, 0], [14, 100, 0],
                                   [18, 100, 0]], parent: arm, locators: true, damping: 2}
        ik:
          - {type: spline, name: strap_ik, startJoint: s_1, endJoint: s_4,
             curve: {cvs: [strap_point0, strap_point1, strap_point2, strap_point3,
                           strap_point4], degree: 1}}
        animation:
          arm.rotateY: {keys: [[1, 0], [20, 60]]}
        """
    p = spec(tmp_path, body)
    frames = np.arange(1.0, 41.0)
    result = p.evaluate(frames)
    curve = p.evaluate_slots(frames, ["strap.curves"], {})["strap.curves"][:, 0]
    for i in range(5):
        np.testing.assert_allclose(result.matrices[f"strap_point{i}"][:, :3, 3], curve[:, i],
                                   atol=1e-9)
    # degree 1 through points 4 apart and joints 4 apart from the first point: each joint
    # sits on a curve point (the chord of each bone is one segment of the polyline)
    joints = np.stack([result.matrices[f"s_{i}"][:, :3, 3] for i in range(1, 5)], 1)
    np.testing.assert_allclose(joints, curve[:, :4], atol=1e-3)
    assert curve[:, -1, 1].min() < 95.0  # the strap fell under gravity


@pytest.mark.skipif(not strands_fast.numba_available(), reason="numba (rigc[fast]) not installed")
def test_compiled_solver_agrees_with_the_numpy_reference():
    """Bending, attraction, drag, a sphere and a capsule, a moving rest shape, two chunks:
    the numba kernel and the reference agree to 1e-9 of the strands' size."""
    s, n, c = 30, 10, 40
    rest0 = np.zeros((s, n, 3))
    rest0[:, :, 0] = np.arange(n) * 2.0
    rest0[:, :, 2] = np.arange(s)[:, None] * 0.3
    rest = np.broadcast_to(rest0, (c, s, n, 3)).copy()
    rest[..., 1] += 5 * np.sin(np.linspace(0, 1.5, c))[:, None, None]
    spheres = np.zeros((c, 1, 3))
    spheres[:, 0] = [6, -4, 5]
    caps = np.zeros((c, 1, 2, 3))
    caps[:, 0, 0], caps[:, 0, 1] = [10, -6, -5], [10, -6, 20]
    rows = np.tile([0, -980, 0, 30, 0.1, 1, 0.2, 4, 3], (c, 1)).astype(float)
    out = {}
    for fast in (False, True):
        k = kernel(rest0, [0], spheres=[4.0], capsules=[2.5])
        k.fast = fast
        state = k.initial(rest[0], spheres[0], caps[0])
        a, state = k.advance(state, rest[:17], rows[:17], spheres[:17], caps[:17], 24.0)
        b, state = k.advance(state, rest[17:], rows[17:], spheres[17:], caps[17:], 24.0)
        out[fast] = np.concatenate([a, b]), state
    assert np.abs(out[False][0] - rest).max() > 1.0  # it moved
    np.testing.assert_allclose(out[True][0], out[False][0], rtol=0, atol=1e-9 * 20)
    for key in ("x", "v", "r", "spheres", "capsules"):
        np.testing.assert_allclose(out[True][1][key], out[False][1][key], rtol=0, atol=1e-7)


def test_point_locks_tip_and_none(tmp_path):
    """tip: the tip follows its parent exactly and the base falls; none with a drive: the
    whole chain falls and the start joint moves with the curve (its translate is driven)."""
    frames = np.arange(1.0, 30.0)
    p = spec(tmp_path, """
        fps: 24
        frames: "1:30"
        joints: [{name: arm, translate: [0, 100, 0]}]
        dynamicCurves:
          - {name: strap, points: [[0, 100, 0], [5, 100, 0], [10, 100, 0]], parent: arm,
             pointLock: tip, damping: 1}
        animation:
          arm.translateX: {keys: [[1, 0], [30, 20]]}
        """, "tip.yaml")
    curve = p.evaluate_slots(frames, ["strap.curves"], {})["strap.curves"][:, 0]
    arm = p.evaluate(frames).matrices["arm"][:, :3, 3]
    np.testing.assert_allclose(curve[:, 2], arm + [10.0, 0.0, 0.0], atol=1e-4)
    assert curve[-1, 0, 1] < 95.0
    free = tail(tmp_path, "pointLock: none", name="none.yaml")
    result = free.evaluate(frames)
    curve = free.evaluate_slots(frames, ["tail_dyn.curves"], {})["tail_dyn.curves"][:, 0]
    np.testing.assert_allclose(joint_positions(result), curve, atol=1e-4)
    drop = 0.5 * G * ((frames[-1] - 1) / 24.0) ** 2  # free fall of the whole chain
    assert abs((curve[0, :, 1] - curve[-1, :, 1]).mean() - drop) < 0.02 * drop
