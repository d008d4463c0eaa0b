"""Jiggle: closed-form oscillator responses, stress, volume, envelope, maps, determinism, CLI."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
import yaml

from helpers import ROOT, rigc, spec
from rigc.api import load
from rigc.errors import SpecError
from rigc.evaluate import simulation
from rigc.kernels import flesh
from rigc.nodes.jiggle import JiggleOp


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))


def impulse_response(t, omega, zeta):
    """K with K'' + 2 zeta omega K' + omega^2 K = 0, K(0) = 0, K'(0) = 1 (0 for t < 0)."""
    t = np.asarray(t, dtype=float)
    if zeta < 1:
        wd = omega * np.sqrt(1 - zeta ** 2)
        k = np.exp(-zeta * omega * t) * np.sin(wd * t) / wd
    elif zeta == 1:
        k = t * np.exp(-omega * t)
    else:
        wo = omega * np.sqrt(zeta ** 2 - 1)
        k = np.exp(-zeta * omega * t) * np.sinh(wo * t) / wo
    return np.where(t > 0, k, 0.0)


def ramp_offset(t, amplitude, dt, omega, zeta):
    """x - g for a goal ramping by `amplitude` over [0, dt] (the kernel's view of a step
    between two frames): u'' + 2 zeta omega u' + omega^2 u = -g'' = -(A/dt)(delta(t) -
    delta(t - dt)), so u = -(A/dt) (K(t) - K(t - dt))."""
    return -(amplitude / dt) * (impulse_response(t, omega, zeta)
                                - impulse_response(t - dt, omega, zeta))


def step_offset(t, amplitude, omega, zeta):
    """x - g after a true step at t = 0 with the dashpot on relative motion: -A K'(t)."""
    h = 1e-7
    return -amplitude * (impulse_response(t + h, omega, zeta)
                         - impulse_response(t - h, omega, zeta)) / (2 * h)


STEP_SPEC = """
    fps: 24
    frames: "1:60"
    joints:
      - {{name: root}}
      - {{name: tip, parent: root, translate: [4, 0, 0]}}
    meshes:
      - {{name: blob, capsule: {{radius: 1, length: 4, center: [2, 0, 0], rings: 2, sides: 6}}}}
    deformers:
      - {{type: skinCluster, mesh: blob, influences: [root]}}
      - {{type: jiggle, name: jig, mesh: blob, stiffness: 800, damping: {damping}, mass: 2,
         substeps: {substeps}, startFrame: 1}}
    animation:
      root.translateY: {{keys: [[1, 0], [10, 5]], tangents: step}}
"""


@pytest.mark.parametrize("zeta", [0.2, 1.0, 3.0])
def test_step_in_the_goal_gives_the_damped_oscillator_response(tmp_path, zeta):
    """omega = sqrt(800 / 2) = 20, damping = 2 zeta omega m. Exact for the piecewise-linear
    goal (to float32 storage), whatever the substeps."""
    omega, amplitude, dt = 20.0, 5.0, 1 / 24
    p = spec(tmp_path, STEP_SPEC.format(damping=2 * zeta * omega * 2, substeps=3))
    frames = np.arange(1.0, 61.0)
    result = p.evaluate(frames).meshes["blob"]
    rest = result[0, :, 1]  # frame 1: the start, at rest on the unmoved goal
    offset = result[:, :, 1] - rest - np.where(frames >= 10, amplitude, 0.0)[:, None]
    expected = ramp_offset((frames - 9) * dt, amplitude, dt, omega, zeta)
    np.testing.assert_allclose(offset, np.broadcast_to(expected[:, None], offset.shape),
                               rtol=0, atol=1e-6 * amplitude)
    np.testing.assert_allclose(result[:, :, [0, 2]], p.evaluate(frames, {"jig.envelope": 0})
                               .meshes["blob"][:, :, [0, 2]], atol=1e-12)


def kernel_offsets(goal_y: np.ndarray, fps: float, zeta: float, substeps: int = 1):
    """One free vertex (no volume, no limit) following goal_y (frames,)."""
    omega, mass = 20.0, 2.0
    kernel = flesh.JiggleKernel(
        phi=flesh.oscillator_transition(omega ** 2 * mass, 2 * zeta * omega * mass, mass,
                                        1 / fps / substeps),
        substeps=substeps, weights=np.ones(1), u_limit=np.full(1, np.inf),
        gravity_offset=np.zeros(3), region=None, volume=None)
    goal = np.zeros((len(goal_y), 1, 3))
    goal[:, 0, 1] = goal_y
    u, _ = kernel.advance(kernel.initial(1), goal, fps)
    return u[:, 0, 1].astype(float)


@pytest.mark.parametrize("zeta", [0.2, 1.0, 3.0])
def test_true_step_is_approached_at_second_order(zeta):
    """A step between frames is a one-frame ramp: its response is the step response
    delayed by half a frame, to O((omega dt)^2): within 2% of the step at 24 fps here
    (omega = 20), and the error falls ~4x per halving of dt once dt is small against
    the fastest mode (1 / (zeta + sqrt(zeta^2 - 1)) omega)."""
    errors = []
    for fps in (24.0, 384.0, 768.0, 1536.0):
        n = int(fps)  # one second; the step between frames n/4 - 1 and n/4
        frames = np.arange(n)
        jump = n // 4
        u = kernel_offsets(np.where(frames >= jump, 1.0, 0.0), fps, zeta)
        t = (frames - (jump - 0.5)) / fps
        later = frames >= jump + 1
        errors.append(np.abs(u[later] - step_offset(t[later], 1.0, 20.0, zeta)).max())
    errors = np.array(errors)
    assert errors[0] < 0.02 and np.all(errors[1:-1] / errors[2:] > 3.0), errors


def test_substeps_do_not_change_the_linear_spring():
    y = np.sin(np.linspace(0, 7, 40)) * 3
    np.testing.assert_allclose(kernel_offsets(y, 24, 0.2, 1), kernel_offsets(y, 24, 0.2, 7),
                               atol=1e-6)


SWING = """
    fps: 24
    frames: "1:40"
    joints:
      - {{name: shoulder}}
      - {{name: elbow, parent: shoulder, translate: [20, 0, 0]}}
      - {{name: wrist, parent: elbow, translate: [20, 0, 0]}}
    meshes:
      - {{name: arm, tube: {{along: [shoulder, elbow, wrist], radius: 3, ringsPerSegment: 3,
                           sides: 8, caps: true}}}}
    deformers:
      - {{type: skinCluster, mesh: arm, influences: [shoulder, elbow, wrist]}}
      - type: jiggle
        name: jig
        mesh: arm
        stiffness: {stiffness}
        damping: {damping}
        preserveVolume: {volume}
        {limit}
    animation:
      shoulder.rotateZ: {{keys: [[10, 0], [12, 180], [40, 180]], tangents: linear}}
"""


@pytest.mark.parametrize("stiffness,damping", [(1e8, 0.0), (50.0, 1.0), (400.0, 20.0)])
@pytest.mark.parametrize("volume", [False, True])
def test_180_degree_swing_in_two_frames_stays_bounded(tmp_path, stiffness, damping, volume):
    """Free springs: |x - g| <= sum over frames of |change of the goal's velocity| / omega
    (energy argument, independent of the scheme), for stiff, soft and damped springs.
    With the volume projection (which spreads motion to every vertex and cannot keep the
    volume of an arm folded by a 70 cm jiggle) it stays finite and below the largest bound."""
    p = spec(tmp_path, SWING.format(stiffness=stiffness, damping=damping,
                                    volume=str(volume).lower(), limit=""))
    frames = np.arange(1.0, 41.0)
    out = p.evaluate(frames).meshes["arm"]
    goal = p.evaluate(frames, {"jig.envelope": 0}).meshes["arm"]
    assert np.isfinite(out).all()
    velocity = np.diff(goal, axis=0) * 24
    kicks = np.linalg.norm(np.diff(velocity, axis=0), axis=-1).sum(axis=0)
    bound = kicks / np.sqrt(stiffness)
    offset = np.linalg.norm(out - goal, axis=-1)
    if volume:
        assert offset.max() <= bound.max()
    else:
        assert np.all(offset <= bound[None] * (1 + 1e-6) + 1e-6)
    assert offset.max() > 0.1 * bound.max()  # it does jiggle


def test_swing_with_limit_and_volume_keeps_the_limit_and_the_volume(tmp_path):
    p = spec(tmp_path, SWING.format(stiffness=200, damping=2, volume="true",
                                    limit="maxDisplacement: 1.5"))
    frames = np.arange(1.0, 41.0)
    out = p.evaluate(frames).meshes["arm"]
    goal = p.evaluate(frames, {"jig.envelope": 0}).meshes["arm"]
    offset = np.linalg.norm(out - goal, axis=-1)
    assert np.isfinite(out).all() and offset.max() <= 1.5 + 1e-5
    assert offset.max() > 1.4  # the limit is reached
    faces = p.meshes[0].faces
    v_out = np.array([trimesh.Trimesh(o, faces, process=False).volume for o in out])
    v_goal = np.array([trimesh.Trimesh(g, faces, process=False).volume for g in goal])
    assert np.abs(v_out - v_goal).max() < 1e-6 * v_goal.min()


def test_belly_keeps_its_volume_every_frame():
    """The shipped spec: enclosed volume (trimesh) with the jiggle vs envelope 0, every frame
    of the range and its pre-roll; the jiggle itself is centimetres."""
    p = load(ROOT / "specs/belly_jiggle.yaml")
    frames = np.arange(-23.0, 49.0)
    out = p.evaluate(frames).meshes["torso"]
    goal = p.evaluate(frames, {"belly_jiggle.envelope": 0}).meshes["torso"]
    faces = p.meshes[0].faces
    assert trimesh.Trimesh(goal[0], faces, process=False).is_watertight
    v_out = np.array([trimesh.Trimesh(o, faces, process=False).volume for o in out])
    v_goal = np.array([trimesh.Trimesh(g, faces, process=False).volume for g in goal])
    assert np.abs(v_out - v_goal).max() < 1e-4 * v_goal.min()  # the target is 1e-2
    moved = np.linalg.norm(out - goal, axis=-1).max(axis=1)
    assert moved.max() > 1.5 and moved.max() <= 3.0 + 1e-5  # visible, within its limit


def test_envelope_blends_linearly_and_zero_is_the_skinned_mesh(tmp_path):
    data = yaml.safe_load((ROOT / "specs/belly_jiggle.yaml").read_text())
    data["deformers"] = [d for d in data["deformers"] if d["type"] != "jiggle"]
    (tmp_path / "no_jiggle.yaml").write_text(yaml.safe_dump(data))
    plain = load(tmp_path / "no_jiggle.yaml")
    p = load(ROOT / "specs/belly_jiggle.yaml")
    frames = np.array([1.0, 7.0, 12.5, 30.0])
    full = p.evaluate(frames).meshes["torso"]
    half = p.evaluate(frames, {"belly_jiggle.envelope": 0.5}).meshes["torso"]
    off = p.evaluate(frames, {"belly_jiggle.envelope": 0}).meshes["torso"]
    np.testing.assert_array_equal(off, plain.evaluate(frames).meshes["torso"])
    np.testing.assert_allclose(half - off, 0.5 * (full - off), atol=1e-9)


def test_gravity_sags_by_g_m_over_k(tmp_path):
    p = spec(tmp_path, """
        fps: 24
        frames: "1:100"
        joints: [{name: root}]
        meshes: [{name: m, grid: {size: [2, 2], divisions: [2, 2]}}]
        deformers:
          - {type: jiggle, mesh: m, stiffness: 300, damping: 60, mass: 1.5,
             gravity: [0, -980, 0], preserveVolume: false}
        """)
    out = p.evaluate([0.0, 1.0, 100.0]).meshes["m"]
    rest = p.meshes[0]
    assert np.all(out[0] == out[1])  # before and at the start frame: the goal
    np.testing.assert_allclose(out[2] - out[0], np.broadcast_to([0, -980 * 1.5 / 300, 0],
                                                                out[0].shape), atol=1e-5)
    assert rest.vertex_count == 9


def test_weight_maps_inline_file_and_falloff(tmp_path):
    np.savez(tmp_path / "w.npz", weights=np.linspace(0, 1, 9))
    body = """
        joints: [{{name: root}}, {{name: ctl, translate: [0.5, 0, 0]}}]
        meshes: [{{name: m, grid: {{size: [2, 2], divisions: [2, 2]}}}}]
        deformers:
          - {{type: jiggle, name: j, mesh: m, preserveVolume: false, weights: {w}}}
    """
    ops = {}
    for key, w in [("pairs", "[[4, 0.5], [8, 1.0]]"), ("file", "{file: w.npz}"),
                   ("falloff", "{falloff: {node: ctl, radius: 1.5, inner: 0.2}}")]:
        p = spec(tmp_path, body.format(w=w))
        ops[key] = next(o for o in p.ops if isinstance(o, JiggleOp))
    assert ops["pairs"].region.tolist() == [4, 8] and ops["pairs"].weights.tolist() == [0.5, 1]
    assert ops["file"].region.tolist() == list(range(1, 9))
    np.testing.assert_allclose(ops["file"].weights, np.linspace(0, 1, 9)[1:])
    grid = np.array([[x, 0.0, z] for z in (-1, 0, 1) for x in (-1, 0, 1)])
    d = np.linalg.norm(grid - [0.5, 0, 0], axis=1)
    t = np.clip((d - 0.2) / 1.3, 0, 1)
    expected = 1 - 3 * t ** 2 + 2 * t ** 3
    falloff = ops["falloff"]
    np.testing.assert_allclose(falloff.weights, expected[expected > 0], atol=1e-12)
    assert falloff.region.tolist() == np.flatnonzero(expected > 0).tolist()


@pytest.mark.parametrize("deformer,message", [
    ("{type: jiggle, mesh: m}", "preserveVolume needs a closed mesh"),
    ("{type: jiggle, mesh: m, preserveVolume: false, weights: 0.0}", "every weight is 0"),
    ("{type: jiggle, mesh: m, preserveVolume: false, weights: 1.5}", "between 0 and 1"),
    ("{type: jiggle, mesh: m, preserveVolume: false, weights: [[99, 1]]}", "out of range"),
    ("{type: jiggle, mesh: m, preserveVolume: false, weights: {falloff: {node: nope, "
     "radius: 1}}}", "unknown node 'nope'"),
    ("{type: jiggle, mesh: m, preserveVolume: false, weights: {file: missing.npz}}",
     "not found"),
    ("{type: jiggle, mesh: m, preserveVolume: false, maxDisplacement: -1}", "0 or more"),
    ("{type: jiggle, mesh: m, stifness: 3}", "unknown key 'stifness'"),
])
def test_bad_jiggle_specs_are_located_errors(tmp_path, deformer, message):
    with pytest.raises(SpecError, match=message) as err:
        spec(tmp_path, f"""
            joints: [{{name: root}}]
            meshes: [{{name: m, grid: {{size: [2, 2], divisions: [2, 2]}}}}]
            deformers:
              - {deformer}
            """)
    assert err.value.mark is not None and err.value.mark.line == 7


def test_same_numbers_every_run_and_whatever_the_chunking(tmp_path, monkeypatch):
    frames = np.arange(-23.0, 49.0)
    first = load(ROOT / "specs/belly_jiggle.yaml").evaluate(frames).meshes["torso"]
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    monkeypatch.setattr(simulation, "CHUNK_FRAMES", 7)
    again = load(ROOT / "specs/belly_jiggle.yaml").evaluate(frames).meshes["torso"]
    np.testing.assert_array_equal(first, again)


def test_cache_key_covers_referenced_files_and_overrides(tmp_path):
    np.savez(tmp_path / "w.npz", weights=np.ones(9))
    body = """
        fps: 24
        joints: [{name: root}]
        meshes: [{name: m, grid: {size: [2, 2], divisions: [2, 2]}}]
        deformers:
          - {type: skinCluster, mesh: m, influences: [root]}
          - {type: jiggle, name: j, mesh: m, preserveVolume: false, weights: {file: w.npz}}
        animation:
          root.ty: {keys: [[1, 0], [5, 3]]}
        """
    a = spec(tmp_path, body).evaluate([8.0]).meshes["m"]
    np.savez(tmp_path / "w.npz", weights=np.full(9, 0.5))
    b = spec(tmp_path, body).evaluate([8.0]).meshes["m"]
    goal = spec(tmp_path, body).evaluate([8.0], {"j.envelope": 0}).meshes["m"]
    np.testing.assert_allclose(b - goal, 0.5 * (a - goal), atol=1e-6)
    assert len(list((tmp_path / "cache" / "sim").iterdir())) == 2  # the envelope: no new key
    spec(tmp_path, body).evaluate([8.0], {"root.translateY": 1.0})  # upstream: a new key
    assert len(list((tmp_path / "cache" / "sim").iterdir())) == 3
    spec(tmp_path, body).evaluate([8.0], {"root.translateX": 1.0})  # its own key too
    assert len(list((tmp_path / "cache" / "sim").iterdir())) == 4


def test_pose_equals_bake_through_the_cli(tmp_path, monkeypatch):
    """Separate processes and separate disk caches (the pose simulates from the start frame
    by itself): pose at N is bake at N, bit for bit."""
    rigc("bake", "specs/belly_jiggle.yaml", "--frames", "1:30", "-o", tmp_path / "b.npz",
         check=True)
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "other"))
    rigc("pose", "specs/belly_jiggle.yaml", "--frame", 13, "-o", tmp_path / "p.npz",
         check=True)
    rigc("pose", "specs/belly_jiggle.yaml", "--frame", 13, "--set", "belly_jiggle.envelope=0",
         "-o", tmp_path / "off.npz", check=True)
    with np.load(tmp_path / "p.npz") as posed, np.load(tmp_path / "b.npz") as baked, \
            np.load(tmp_path / "off.npz") as off:
        np.testing.assert_array_equal(posed["torso"][0], baked["torso"][12])
        assert np.abs(off["torso"][0] - baked["torso"][12]).max() > 0.1
    assert len(list((tmp_path / "other" / "sim").iterdir())) == 1  # the envelope is not
    # simulated: --set on it reuses the simulation


@pytest.mark.parametrize("name", ["belly_jiggle", "beast_sliding"])
def test_compiled_program_round_trip(tmp_path, monkeypatch, name):
    """The .rigc artefact keeps every simulation field (and the cache key: the spec hash);
    simulated afresh from it, the numbers are the spec's."""
    p = load(ROOT / f"specs/{name}.yaml")
    p.save(tmp_path / f"{name}.rigc")
    frames = np.array([1.0, 13.0, 20.5])
    a = p.evaluate(frames).meshes
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "fresh"))
    b = load(tmp_path / f"{name}.rigc").evaluate(frames).meshes
    assert all(np.array_equal(a[k], b[k]) for k in a)
