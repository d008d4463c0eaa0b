"""`--workers N` as rigc.io.farm_pool builds it: this process is worker 0, the others are
forked warm from it (or spawned when forking is unsafe), and every process runs its share of
the kernel threads. Each way must give the same bytes as the whole range evaluated in one
call (Program.evaluate, no chunks, no workers: a second method), on the bake's path."""

import json
import os
import subprocess
import sys
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, assert_meshes_equal, evaluated_meshes
from rigc.api import load
from rigc.io.bake import bake
from rigc.io.farm_pool import ProcessPoolExecutor, can_fork
from rigc.kernels import skin_threads

pytest.importorskip("numba")

SPEC = ROOT / "specs/walk_cycle.yaml"
FRAMES = np.arange(1, 49, dtype=float)


@pytest.fixture(autouse=True)
def _no_thread_limit(monkeypatch):
    """Independent of the caller's RIGC_KERNEL_THREADS and RIGC_FAST."""
    monkeypatch.delenv(skin_threads.LIMIT, raising=False)
    monkeypatch.delenv("RIGC_FAST", raising=False)


FORKED_BAKE = """
import json, sys
import numpy as np
from rigc.io import program_cache
from rigc.io.bake import bake
from rigc.io.farm_pool import ProcessPoolExecutor
spec, out, kernels = sys.argv[1], sys.argv[2], sys.argv[3] == "compiled"
program = program_cache.lookup(spec)
if program is None:
    from rigc.api import load
    program = load(spec)
pool = ProcessPoolExecutor(spec, 2)
started = []
start = pool._start
pool._start = lambda method, prog: (started.append(method), start(method, prog))
bake(program, np.arange(1, 49, dtype=float), out, chunk=6, executor=pool, progress=False,
     fast=kernels)
print(json.dumps({"started": started, "limit_after": __import__("os").environ.get(
    "RIGC_KERNEL_THREADS")}))
"""


@pytest.mark.parametrize("kernels", ["compiled", "reference"])
def test_forked_workers_give_the_bytes_of_one_evaluation(tmp_path, kernels):
    """A fresh process (no thread but its own: a test runner's would make it spawn) forks
    its worker after warming the kernels; 8 six-frame tasks split between the two."""
    out = tmp_path / "forked.npz"
    env = dict(os.environ, PYTHONPATH=str(ROOT), RIGC_CACHE_DIR=str(tmp_path / "cache"))
    env.pop(skin_threads.LIMIT, None)
    proc = subprocess.run([sys.executable, "-c", FORKED_BAKE, str(SPEC), str(out), kernels],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report == {"started": ["fork"], "limit_after": None}  # limit restored on close
    assert_meshes_equal(out, evaluated_meshes(SPEC, FRAMES, kernels == "compiled"),
                        f"forked, {kernels}")


def test_with_another_thread_running_the_workers_are_spawned(tmp_path):
    """Forking with a thread running could leave a lock held in the child: spawn instead."""
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert not can_fork()
        pool = ProcessPoolExecutor(str(SPEC), 2)
        started = []
        start = pool._start
        pool._start = lambda method, program: (started.append(method), start(method, program))
        try:
            bake(load(SPEC), FRAMES, tmp_path / "spawned.npz", chunk=6, executor=pool,
                 progress=False, fast=True)
        finally:
            pool.close()
    finally:
        stop.set()
        other.join()
    assert started == ["spawn"]
    assert os.environ.get(skin_threads.LIMIT) is None  # given back
    assert_meshes_equal(tmp_path / "spawned.npz", evaluated_meshes(SPEC, FRAMES, True), "spawned")


def test_one_worker_is_this_process_alone(tmp_path):
    pool = ProcessPoolExecutor(str(SPEC), 1)
    pool.start()
    try:
        bake(load(SPEC), FRAMES, tmp_path / "one.npz", chunk=6, executor=pool, progress=False,
             fast=True)
        assert pool.procs == {} and pool.dispatcher is None  # nothing started
    finally:
        pool.close()
    assert_meshes_equal(tmp_path / "one.npz", evaluated_meshes(SPEC, FRAMES, True), "--workers 1")


NUMBA_THREADS = """
import numba, numpy as np
from rigc.io.farm_pool import can_fork
before = can_fork()
@numba.njit(parallel=True)
def total(a):
    s = 0.0
    for i in numba.prange(len(a)):
        s += a[i]
    return s
assert total(np.ones(1000)) == 1000.0
print(before, can_fork())
"""


def test_no_fork_once_numba_started_its_threads():
    """numba's threading layer (GNU OpenMP here) kills a forked child at once."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", NUMBA_THREADS], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "False"]


def test_kernel_thread_limit_caps_the_pool_and_keeps_the_bytes(monkeypatch):
    """RIGC_KERNEL_THREADS=1 (a farm slot): one thread, the ranges run inline, and the
    compiled skinning gives the same bytes as on every core; both agree with the float64
    reference (skin.skin_static) to float32 rounding."""
    from rigc.kernels import skin
    from rigc.kernels.skin_fast import LinearSkinner

    assert skin_threads.threads() == len(os.sched_getaffinity(0))
    rng = np.random.default_rng(3)
    vertices, joints, frames = 3000, 12, 20
    index = rng.integers(0, joints, (vertices, 4))
    weight = rng.random((vertices, 4))
    weight /= weight.sum(axis=1, keepdims=True)
    points = rng.normal(size=(vertices, 3)) * 10
    matrices = np.tile(np.eye(4), (frames, joints, 1, 1))
    matrices[:, :, :3, 3] = rng.normal(size=(frames, joints, 3))
    matrices[:, :, :3, :3] += rng.normal(size=(frames, joints, 3, 3)) * 0.1
    skinner = LinearSkinner(index, weight, points, joints, fast=True)
    everywhere = skinner.skin(matrices)
    monkeypatch.setenv(skin_threads.LIMIT, "1")
    skin_threads.quiesce()
    try:
        assert skin_threads.threads() == 1
        alone = skinner.skin(matrices)
    finally:
        monkeypatch.delenv(skin_threads.LIMIT)
        skin_threads.quiesce()
    assert np.array_equal(alone, everywhere)
    reference = skin.skin_static(skin.lbs_operator(index, weight, joints, points), matrices)
    assert np.allclose(alone, reference, atol=1e-4, rtol=0)


def test_a_dask_worker_process_runs_its_task_threads_worth_of_kernel_threads(monkeypatch):
    """`dask worker --nthreads 1` processes: one kernel thread each (else every process's
    kernels take every core); the bake's own LocalCluster workers leave its pool alone; a
    RIGC_KERNEL_THREADS the farm set wins."""
    pytest.importorskip("distributed")
    from types import SimpleNamespace

    from rigc.io.dask_worker import RigcWorkerPlugin, this_process

    worker = SimpleNamespace(state=SimpleNamespace(nthreads=1))
    RigcWorkerPlugin(this_process()).setup(worker)  # a LocalCluster's, in the bake
    assert skin_threads.LIMIT not in os.environ
    try:
        RigcWorkerPlugin(("render-07", 1)).setup(worker)  # the bake runs elsewhere
        assert os.environ[skin_threads.LIMIT] == "1" and skin_threads.threads() == 1
        monkeypatch.setenv(skin_threads.LIMIT, "2")
        RigcWorkerPlugin(("render-07", 1)).setup(SimpleNamespace(state=SimpleNamespace(
            nthreads=4)))
        assert os.environ[skin_threads.LIMIT] == "2"
    finally:
        monkeypatch.delenv(skin_threads.LIMIT, raising=False)
        skin_threads.quiesce()


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return found


def _streamed(parts: Path) -> int:
    try:
        return json.loads((parts / "manifest.json").read_text())["stream"]["streamed"]
    except (OSError, ValueError, KeyError):
        return 0


def _start_long_bake(tmp_path: Path, out: Path) -> tuple[subprocess.Popen, list[int]]:
    """A 6,000-frame --workers 2 bake in a session of its own, once it has streamed frames:
    (its process, its worker's pid)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), RIGC_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "rigc.cli", "bake", str(SPEC), "--frames",
                             "1:6000", "--chunk", "100", "--workers", "2", "-o", str(out)],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline and _streamed(tmp_path / (out.name + ".parts")) < 100:
        time.sleep(0.01)
    workers = _children(proc.pid)
    assert proc.poll() is None and len(workers) == 1, ("must be stopped part-way", workers)
    return proc, workers


def _gone(pid: int, seconds: float) -> bool:
    deadline = time.time() + seconds
    while time.time() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        if Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z":  # exited, not reaped
            return True
        time.sleep(0.05)
    return False


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_killed_bake_takes_its_workers_with_it_and_resumes(tmp_path):
    """SIGKILL to the bake (a farm's pre-emption): its forked worker leaves within a few
    POLLs instead of holding the output's lock, and the rerun resumes to the bytes of a
    one-process bake."""
    out = tmp_path / "shot.npz"
    proc, workers = _start_long_bake(tmp_path, out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert _gone(workers[0], 10), "the worker outlived its bake"
    rerun = subprocess.run([sys.executable, "-m", "rigc.cli", "bake", str(SPEC), "--frames",
                            "1:6000", "--chunk", "100", "--workers", "2", "-o", str(out)],
                           cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT),
                                              RIGC_CACHE_DIR=str(tmp_path / "cache")),
                           capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert "resumed" in rerun.stdout, rerun.stdout
    single = tmp_path / "single.npz"
    subprocess.run([sys.executable, "-m", "rigc.cli", "bake", str(SPEC), "--frames", "1:6000",
                    "-o", str(single)], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                   check=True, capture_output=True, timeout=300)
    assert out.read_bytes() == single.read_bytes()


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_ctrl_c_stops_a_pool_bake_plainly(tmp_path):
    """SIGINT to the whole process group, as a terminal sends it: exit 130, no traceback
    from the bake or its worker, the folder kept to resume, the worker gone."""
    out = tmp_path / "shot.npz"
    proc, workers = _start_long_bake(tmp_path, out)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert (tmp_path / "shot.npz.parts" / "manifest.json").exists()
    assert _gone(workers[0], 10)


def test_the_task_book_hands_out_released_tasks_and_a_dead_workers_again():
    from rigc.io.farm_dispatch import TaskBook

    book = TaskBook()
    book.start_phase("job", ["t0", "t1", "t2"], pipelined=True)  # nothing released yet
    assert book.claim("w1") is None
    book.release(2)
    assert book.claim("w1") == 0 and book.claim() == 1  # the coordinator's own claim
    assert book.claim("w2") is None  # task 2 is not released
    assert book.lost("w1") == 0  # w1 died running task 0: back in front
    book.release(3)
    assert book.claim("w2") == 0 and book.claim("w2") == 2 and book.claim("w2") is None
    book.finished("w2")
    assert book.lost("w2") is None  # it died idle: nothing to run again
    book.start_phase("job", ["u0"], pipelined=False)
    assert book.serial == 2 and book.claim("w1") == 0 and book.claim("w1") is None


class _FakeProcess:
    """What the dispatcher reads of a worker process: its exit code (None while alive)."""

    def __init__(self):
        self.exitcode = None

    def join(self, timeout=None):
        return None


def _events_until(dispatcher, count, timeout=10.0):
    found, deadline = [], time.monotonic() + timeout
    while len(found) < count and time.monotonic() < deadline:
        try:
            found.append(dispatcher.events.get(timeout=0.1))
        except Exception:
            continue
    return found


def test_the_dispatcher_reruns_a_dead_workers_task_but_not_a_finished_one():
    """Real pipes, workers played by this test: one finishes task 0 and then dies (its
    'done', sent whole before it died, counts: nothing to run again); the other dies
    halfway through task 1 (task 1 goes back to the book, its reported frames with it)."""
    import multiprocessing

    from rigc.io.farm_dispatch import Dispatcher, TaskBook

    book = TaskBook()
    book.start_phase("job", ["t0", "t1", "t2"], pipelined=False)
    ends, workers = {}, {}
    for name in ("w1", "w2"):
        here, there = multiprocessing.Pipe(duplex=True)
        ends[name], workers[name] = there, (here, _FakeProcess())
    dispatcher = Dispatcher(book, workers)
    dispatcher.start()
    try:
        ends["w1"].send(("claim",))
        phase = ("job", ["t0", "t1", "t2"], False)  # sent with each worker's first task
        assert ends["w1"].poll(10) and ends["w1"].recv() == (0, phase)
        ends["w2"].send(("claim",))
        assert ends["w2"].poll(10) and ends["w2"].recv() == (1, phase)
        ends["w1"].send(("done", 0))
        workers["w1"][1].exitcode = -9  # dead (for a real process the dispatcher joins it)
        ends["w1"].close()
        ends["w2"].send(("progress", 5))
        workers["w2"][1].exitcode = -9
        ends["w2"].close()
        events = _events_until(dispatcher, 4)
        assert ("done", 0) in events and 5 in events
        assert ("lost", "w1", -9, None, 0) in events
        assert ("lost", "w2", -9, 1, 5) in events
        assert book.claim() == 1 and book.claim() == 2 and book.claim() is None
    finally:
        dispatcher.stop()


def test_a_failure_of_the_dispatcher_itself_reaches_the_bake():
    """An exception inside the dispatcher's thread becomes an error event, so the bake
    raises it instead of waiting for events that will never come."""
    import multiprocessing

    from rigc.io.farm_dispatch import Dispatcher, TaskBook

    here, there = multiprocessing.Pipe(duplex=True)
    dispatcher = Dispatcher(TaskBook(), {"w1": (here, _FakeProcess())})
    dispatcher._answer = lambda: (_ for _ in ()).throw(RuntimeError("dispatcher bug"))
    dispatcher.start()
    try:
        events = _events_until(dispatcher, 1)
        assert len(events) == 1 and events[0][0] == "error"
        assert str(events[0][1]) == "dispatcher bug"
    finally:
        dispatcher.stop()
        there.close()
