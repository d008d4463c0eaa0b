"""The compiled jiggle kernel (rigc.kernels.flesh_jit) against the numpy float64 reference
(rigc.kernels.flesh.JiggleKernel): random closed meshes with limits, gravity, partial
regions and weights, and the shipped jiggle specs; and its own determinism."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import ROOT
from rigc.api import load
from rigc.evaluate import simulation
from rigc.kernels import flesh
from rigc.nodes.jiggle import JiggleOp

pytest.importorskip("numba")


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))


def random_case(seed: int, volume: bool, partial: bool, limit: float, subdivisions: int = 2,
                frames: int = 60):
    """A jiggle kernel on a subdivided icosahedron and a goal (frames, V, 3) float32: a smooth
    wobble with two jumps, so springs ring, limits clamp and the volume is corrected."""
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=5.0)
    verts, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    region = np.flatnonzero(verts[:, 0] > -1.0) if partial else np.arange(len(verts))
    t = np.arange(float(frames))[:, None, None]
    wobble = 2.0 * np.sin(0.7 * t + rng.uniform(0, 6, (1, len(verts), 3)))
    jumps = 3.0 * (t >= 20) - 4.0 * (t >= 41)
    goal = (verts[None] + wobble * (verts[None, :, :1] > 0) + jumps).astype(np.float32)
    kernel = flesh.JiggleKernel(
        phi=flesh.oscillator_transition(600.0, 4.0, 1.0, 1.0 / 24 / 3), substeps=3,
        weights=rng.uniform(0.3, 1.0, len(region)),
        u_limit=np.full(len(region), limit),
        gravity_offset=np.array([0.0, -980.0, 0.0]) / 600.0,
        region=None if not partial else region,
        volume=flesh.VolumePatch.build(faces, region, len(verts)) if volume else None,
        volume_scale=float(mesh.volume))
    return kernel, goal


@pytest.mark.parametrize("volume, partial, limit", [
    (True, True, 0.8), (True, False, 0.5), (True, True, np.inf), (False, True, 0.6),
    (False, False, np.inf)])
def test_compiled_kernel_equals_the_reference_on_random_meshes(volume, partial, limit):
    kernel, goal = random_case(7, volume, partial, limit)
    start = flesh.JiggleKernel.initial(len(kernel.weights))
    ref, ref_state = kernel.advance(start, goal, 24.0)
    first, mid = kernel.advance(start, goal[:23], 24.0, compiled=True)
    rest, fast_state = kernel.advance(mid, goal[23:], 24.0, compiled=True)
    fast = np.concatenate([first, rest])
    scale = np.abs(ref).max()
    assert scale > 0.3  # the springs really moved
    if np.isfinite(limit):  # the limit was reached, and holds on both paths
        r = np.linalg.norm(ref.astype(np.float64), axis=-1)
        assert r.max() > 0.99 * limit
        assert np.linalg.norm(fast.astype(np.float64), axis=-1).max() <= limit * (1 + 1e-6)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-6 * scale)
    for name in flesh.JiggleKernel.STATE:
        np.testing.assert_allclose(fast_state[name], ref_state[name], rtol=0,
                                   atol=1e-9 * max(1.0, np.abs(ref_state[name]).max()))
    np.testing.assert_array_equal(fast_state["flags"], ref_state["flags"])


def test_compiled_kernel_keeps_the_volume_as_the_reference():
    kernel, goal = random_case(3, True, True, np.inf)
    vp = kernel.volume
    out, _ = kernel.advance(flesh.JiggleKernel.initial(len(kernel.weights)), goal, 24.0,
                            compiled=True)
    moved = goal.astype(np.float64)
    moved[:, kernel.region] += kernel.weights[None, :, None] * out
    # the exact volume of the patch: the same in the jiggled and the goal mesh
    change = [vp.change(np.ascontiguousarray(m[vp.patch].T), np.ascontiguousarray(
        g[vp.patch].T.astype(np.float64)))[0] for m, g in zip(moved, goal)]
    assert np.abs(out).max() > 0.3
    assert np.abs(change).max() <= 1e-3 * kernel.volume_scale


def test_compiled_kernel_is_the_same_in_any_chunks():
    kernel, goal = random_case(11, True, True, 0.7)
    state = flesh.JiggleKernel.initial(len(kernel.weights))
    whole, end = kernel.advance(state, goal, 24.0, compiled=True)
    parts = []
    for a, b in ((0, 1), (1, 8), (8, 9), (9, 60)):
        out, state = kernel.advance(state, goal[a:b], 24.0, compiled=True)
        parts.append(out)
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    for name in end:
        np.testing.assert_array_equal(state[name], end[name])


@pytest.mark.parametrize("partial", [False, True])
def test_compiled_kernel_is_the_same_on_one_thread_and_two(partial):
    """10,242 vertices: 6 blocks of flesh_jit.BLOCK, shared by the threads however they
    like; every sum goes by block, so the bits do not depend on the thread count. And the
    block sums agree with the reference's pairwise ones to round-off."""
    import numba

    from rigc.kernels import flesh_jit

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one thread only")
    kernel, goal = random_case(5, True, partial, 0.8, subdivisions=5, frames=24)
    assert len(kernel.weights) > 2 * flesh_jit.BLOCK
    start = flesh.JiggleKernel.initial(len(kernel.weights))
    before = numba.get_num_threads()
    try:
        runs = []
        for threads in (1, 2):
            numba.set_num_threads(threads)
            runs.append(kernel.advance(start, goal, 24.0, compiled=True))
    finally:
        numba.set_num_threads(before)
    (one, one_state), (two, two_state) = runs
    np.testing.assert_array_equal(one, two)
    for name in one_state:
        np.testing.assert_array_equal(one_state[name], two_state[name])
    ref, _ = kernel.advance(start, goal, 24.0)
    assert np.abs(ref).max() > 0.3
    # float32 output of float64 states that differ by sums' round-off (~1e-16 relative,
    # grown over 24 frames of projections): far below the output's own float32 step
    np.testing.assert_allclose(one, ref, rtol=0, atol=1e-6 * np.abs(ref).max())


@pytest.mark.parametrize("name", ["belly_jiggle", "creature"])
def test_compiled_kernel_equals_the_reference_on_shipped_specs(name):
    program = load(ROOT / f"specs/{name}.yaml")
    ops = [op for op in program.ops if isinstance(op, JiggleOp)]
    assert ops
    for op in ops:
        frames = op.start_frame + np.arange(120.0)
        env = program.evaluate_slots(frames, op.stepped_inputs(), {}, False)
        goal = np.broadcast_to(env[op.inputs[0]], (len(frames),) + env[op.inputs[0]].shape[1:])
        kernel = op._kernel(1.0 / program.fps)
        start = flesh.JiggleKernel.initial(len(op.region))
        ref, _ = kernel.advance(start, goal, program.fps)
        fast, _ = kernel.advance(start, goal, program.fps, compiled=True)
        assert np.abs(ref).max() > 0.1
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-6 * np.abs(ref).max())


def test_a_compiled_evaluation_runs_the_compiled_kernel_whatever_the_chunking(monkeypatch):
    frames = np.arange(-3.0, 49.0)
    calls = []
    original = flesh.JiggleKernel._advance_compiled

    def counted(self, *args):
        calls.append(1)
        return original(self, *args)

    monkeypatch.setattr(flesh.JiggleKernel, "_advance_compiled", counted)
    first = load(ROOT / "specs/belly_jiggle.yaml").evaluate(frames, fast=True).meshes["torso"]
    assert calls
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    monkeypatch.setattr(simulation, "CHUNK_FRAMES", 7)
    again = load(ROOT / "specs/belly_jiggle.yaml").evaluate(frames, fast=True).meshes["torso"]
    np.testing.assert_array_equal(first, again)
    calls.clear()
    load(ROOT / "specs/belly_jiggle.yaml").evaluate(frames, fast=False)
    assert not calls  # the reference path never runs the compiled kernel
