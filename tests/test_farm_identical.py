"""One bake, one result: the mesh arrays of a bake are byte-identical whatever the executor
(one process, a process pool, a Dask LocalCluster, farm jobs plus assembly), the worker
count or --chunk, because the evaluation path is decided once for the whole bake.

The expected arrays come from a second method: the whole range evaluated in this process
in one call (Program.evaluate, no chunks, no parts, no files) on the path the bake must
take, cast to float32 as the bake's layout is."""

import importlib.util
import os
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, assert_meshes_equal, evaluated_meshes, rigc_in_process
from rigc.api import load
from rigc.io.bake import read_part_meta
from rigc.kernels import skin_fast

pytest.importorskip("numba")  # the compiled path is what this file is about

HAVE_DASK = importlib.util.find_spec("distributed") is not None
BIG_FRAMES = (1, 60)
BIG_VERTICES = 2 * 1640  # two 41-ring x 40-side tubes (see big_spec)
EXECUTORS = {"single": (), "single --chunk 7": ("--chunk", "7"),
             "--workers 2": ("--workers", "2", "--chunk", "20"),
             "--dask-local 2": ("--dask-local", "2", "--chunk", "20")}


@pytest.fixture(autouse=True)
def _no_rigc_fast(monkeypatch):
    """Independent of the caller's RIGC_FAST: the bake's own choice is under test."""
    monkeypatch.delenv("RIGC_FAST", raising=False)


def _run(*args):
    """The CLI in this process (numba and numpy loaded once for the whole file; pool and
    Dask workers are still separate processes): the click result, which must succeed."""
    from click.testing import CliRunner

    from rigc.cli import main

    old = os.getcwd()
    os.chdir(ROOT)
    try:
        result = CliRunner().invoke(main, [str(a) for a in args])
    finally:
        os.chdir(old)
    assert result.exit_code == 0, (result.stderr, result.exception)
    return result


@pytest.fixture(scope="module")
def big_spec(tmp_path_factory) -> Path:
    """The walk cycle with 1,640-vertex legs over 60 frames: 196,800 vertex-frames, large
    enough for the compiled path once its threshold is lowered for the test."""
    text = (ROOT / "specs/walk_cycle.yaml").read_text()
    text = text.replace("ringsPerSegment: 6, sides: 10", "ringsPerSegment: 20, sides: 40")
    text = text.replace('frames: "1:49"', 'frames: "%d:%d"' % BIG_FRAMES)
    path = tmp_path_factory.mktemp("big") / "big_walk.yaml"
    path.write_text(text.split("\ntests:")[0] + "\n")
    return path


def _bakes(spec: Path, frame_range: str, chunks: list[str], tmp_path: Path,
           extra: tuple[str, ...] = (), executors=tuple(EXECUTORS)) -> dict[str, Path]:
    """The same bake on `executors` and as farm jobs (`chunks`) plus assembly:
    {how: output}."""
    outs = {}
    for how, args in EXECUTORS.items():
        if how not in executors or ("dask" in how and not HAVE_DASK):
            continue
        out = tmp_path / (how.replace(" ", "_").replace("-", "") + ".npz")
        _run("bake", spec, "--frames", frame_range, "-o", out, *args, *extra)
        outs[how] = out
    farm = tmp_path / "farm.npz"
    for part in chunks:
        _run("bake", spec, "--frames", part, "--part-of", farm, *extra)
    parts = sorted((tmp_path / "farm.npz.parts").glob("part_*.npz"))
    assert len(parts) == len(chunks)
    assembled = _run("bake", spec, "--frames", frame_range, "-o", farm, *extra)
    assert "resumed from finished parts" in assembled.stdout, assembled.stdout
    outs["--part-of + assembly"] = farm
    return outs


def test_compiled_path_forced_is_identical_on_every_executor(big_spec, tmp_path):
    frames = np.arange(BIG_FRAMES[0], BIG_FRAMES[1] + 1, dtype=float)
    expected = evaluated_meshes(big_spec, frames, compiled=True)
    reference = evaluated_meshes(big_spec, frames, compiled=False)
    # the two paths round differently (so agreeing on one is what makes the bytes equal),
    # by a few float32 steps of these ~100 cm positions
    assert not all(np.array_equal(expected[n], reference[n]) for n in expected)
    assert all(np.allclose(expected[n], reference[n], atol=1e-3, rtol=0) for n in expected)
    outs = _bakes(big_spec, "1:60", ["1:20", "21:40", "41:60"], tmp_path,
                  extra=("--kernels", "compiled"))
    for how, out in outs.items():
        assert_meshes_equal(out, expected, how)


def test_automatic_choice_above_the_threshold_is_made_once(big_spec, tmp_path, monkeypatch):
    """The threshold is lowered (tests-only variable) to 100,000 vertex-frames: the whole
    bake (196,800) is above it, each 20-frame part (65,600) below. Every executor, and farm
    jobs without --kernels (which judge on the spec's 60 frames), take the compiled path."""
    monkeypatch.setenv("RIGC_BAKE_COMPILED_WORK", "100000")
    assert 20 * BIG_VERTICES < 100_000 <= 60 * BIG_VERTICES
    frames = np.arange(BIG_FRAMES[0], BIG_FRAMES[1] + 1, dtype=float)
    expected = evaluated_meshes(big_spec, frames, compiled=True)
    _run("bake", big_spec, "--frames", "1:20", "--part-of", tmp_path / "job.npz")
    meta = read_part_meta(next((tmp_path / "job.npz.parts").glob("part_*.npz")))
    assert meta["kernels"] == "compiled"
    outs = _bakes(big_spec, "1:60", ["1:20", "21:40", "41:60"], tmp_path)
    for how, out in outs.items():
        assert_meshes_equal(out, expected, how)


def test_small_bake_is_identical_on_every_executor(tmp_path):
    """walk_cycle's 2 x 62 vertices over 48 frames: far below the threshold, the reference
    path everywhere."""
    spec = ROOT / "specs/walk_cycle.yaml"
    expected = evaluated_meshes(spec, np.arange(1, 49, dtype=float), compiled=False)
    outs = _bakes(spec, "1:48", ["1:20", "21:48"], tmp_path)
    for how, out in outs.items():
        assert_meshes_equal(out, expected, how)


def test_parts_made_on_the_other_path_are_recomputed(tmp_path):
    spec = ROOT / "specs/walk_cycle.yaml"
    out = tmp_path / "shot.npz"
    _run("bake", spec, "--frames", "1:24", "--part-of", out, "--kernels", "reference")
    proc = _run("bake", spec, "--frames", "1:24", "-o", out, "--kernels", "compiled")
    assert "resumed" not in proc.stdout
    assert "1 parts made with the reference kernels were recomputed with the compiled" \
        in proc.stderr
    assert_meshes_equal(out, evaluated_meshes(spec, np.arange(1, 25, dtype=float), compiled=True),
                         "assembled on the compiled path")


def test_kernels_compiled_without_numba_is_exit_2(tmp_path, monkeypatch):
    monkeypatch.setattr(skin_fast, "numba_available", lambda: False)
    code, err = rigc_in_process("bake", "specs/walk_cycle.yaml", "--frames", "1:4",
                                "-o", tmp_path / "x.npz", "--kernels", "compiled")
    assert code == 2
    assert "--kernels compiled needs numba" in err
    assert not list(tmp_path.iterdir())


def test_unreachable_scheduler_is_exit_2_within_the_timeout(tmp_path):
    pytest.importorskip("distributed")
    with socket.socket() as probe:  # a port that was free a moment ago: nobody listens
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    start = time.monotonic()
    code, err = rigc_in_process("bake", "specs/walk_cycle.yaml", "--frames", "1:8",
                                "-o", tmp_path / "x.npz", "--scheduler", address,
                                "--connect-timeout", "1.5")
    elapsed = time.monotonic() - start
    assert code == 2, err
    assert f"cannot reach the Dask scheduler at {address} within 1.5 s" in err
    assert elapsed < 1.5 + 5  # the timeout, plus loading the spec and Dask
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())  # nothing left on disk


def test_automatic_choice_is_the_cost_model_and_overrides_win(monkeypatch):
    """kernel_choice takes the cost model's answer (rigc.io.kernel_cost; its cases are in
    tests/test_kernel_cost.py); the caller's choice (--kernels, RIGC_FAST) overrides; no
    numba, no compiled path."""
    from rigc.io import kernel_cost
    from rigc.io.bake import kernel_choice

    linear = load(ROOT / "specs/walk_cycle.yaml")
    for frames in (1, 48, 10**6, 10**8):
        assert kernel_choice(linear, frames) is kernel_cost.compiled_is_faster(linear, frames)
    assert (kernel_choice(linear, 48), kernel_choice(linear, 10**8)) == (False, True)
    assert kernel_choice(linear, 10**8, fast=False) is False
    assert kernel_choice(linear, 1, fast=True) is True
    monkeypatch.setattr(skin_fast, "numba_available", lambda: False)
    assert kernel_choice(linear, 10**8) is False
    assert kernel_choice(linear, 1, fast=True) is False


def test_parts_in_threads_of_one_worker_keep_the_bake_path(big_spec, tmp_path, monkeypatch):
    """A `dask worker` runs tasks in several threads of one process, on one WorkerState.
    Two threads run 5-frame spans (16,400 vertex-frames each: the per-call rule would take
    the reference) at once, on the compiled path, writing straight into one output: every
    span must be the compiled evaluation. A pause before each span's evaluation lets the
    other thread finish one meanwhile (with the path a process-wide setting that a part
    set and restored, this failed 2 runs in 3)."""
    from concurrent.futures import ThreadPoolExecutor

    from rigc.io import bake as baking
    from rigc.io.bake_job import BakeJob
    from rigc.io.farm_worker import WorkerState
    from rigc.io.npz_stream import NpzStream

    evaluate = baking.evaluate_float32

    def paused(*args):
        time.sleep(0.03)
        yield from evaluate(*args)

    monkeypatch.setattr(baking, "evaluate_float32", paused)

    frames = np.arange(1, 61, dtype=float)
    expected = evaluated_meshes(big_spec, frames, compiled=True)
    program = load(big_spec)
    members = baking._members(program, frames)
    path = tmp_path / "bake.npz.tmp"
    stream = NpzStream(path, members)
    stream.write("frames", frames)
    job = BakeJob(str(big_spec), program.spec_hash, str(path), tuple(members),
                  tuple(frames.tolist()), (), True)
    spans = [(i, i + 5) for i in range(0, 60, 5)]
    state = WorkerState()
    with ThreadPoolExecutor(2) as pool:
        tasks = [pool.submit(state.run, job, spans[k::2]) for k in range(2)]
        written = {done.start: done for task in tasks for done in task.result()}
    assert sorted(written) == [a for a, _ in spans]
    for a, _ in spans:  # folded in frame order, as the coordinator does
        for name, nbytes, crc in written[a].crcs:
            stream.advance(name, nbytes, crc)
    stream.finish(durable=False)
    stream.close()
    assert_meshes_equal(path, expected, "two threads of one worker")


def test_stateful_rig_runs_spans_in_parallel_from_the_checkpoints(tmp_path):
    """belly_jiggle's simulated torso over 1:120 (past the spec's 48: the simulation runs on)
    with --chunk 30: one task simulates the whole range (its checkpoints in the disk cache),
    then four spans run in parallel from them. Every executor, and farm jobs plus assembly,
    give the whole range evaluated in one call, byte for byte."""
    from rigc.io.bake_job import SIMULATE, phases

    spec = ROOT / "specs/belly_jiggle.yaml"
    program = load(spec)
    assert phases(program, [(0, 30), (30, 60)]) == [[SIMULATE], [[(0, 30)], [(30, 60)]]]
    expected = evaluated_meshes(spec, np.arange(1, 121, dtype=float), compiled=False)
    outs = _bakes(spec, "1:120", ["1:60", "61:120"], tmp_path,
                  extra=("--kernels", "reference", "--chunk", "30"),
                  executors=("single", "--workers 2", "--dask-local 2"))
    for how, out in outs.items():
        assert_meshes_equal(out, expected, how)


def test_stateful_rig_without_a_disk_cache_runs_in_one_task(monkeypatch):
    from rigc.io.bake_job import phases

    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    program = load(ROOT / "specs/belly_jiggle.yaml")
    assert phases(program, [(0, 30), (30, 60)]) == [[[(0, 30), (30, 60)]]]
