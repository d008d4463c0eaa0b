"""`--workers N`: a bake's tasks shared by this process and N - 1 local worker processes.

Why this shape (issue 23, measured in benchmarks/bench_farm.py): a spawned worker pays
≈ 1.2 s of CPU before its first frame (Python and numpy ≈ 0.2 s, loading the program
≈ 0.15 s, importing numba ≈ 0.3 s, the compiled kernels' first calls ≈ 0.55 s), which is
as much as the whole bake's skinning. So:

* the coordinator is worker 0: it has the program loaded already, and takes tasks from
  the same list as the others (`--workers 1` starts no process at all);
* the other workers are forked from it once it has loaded the program and called the
  bake's kernels on a few frames (`launch`), so they inherit all of it warm. Forking is
  safe only with no thread running: the kernels' thread pool is stopped first
  (rigc.kernels.skin_threads.quiesce), and if any other thread runs (a host application,
  a test runner's), numba's threading layer has started (can_fork), or the platform has
  no fork, the workers are spawned instead and load the rig themselves (`start` spawns
  them early, while the coordinator plans). A rig with simulation ops forks before any
  evaluation: the coordinator simulates span after span, releasing each span to the
  workers once its checkpoints are written (_phase);
* each process, the coordinator included, runs its share of the cores' kernel threads
  (rigc.io.farm_worker.share_cores), so workers x threads never oversubscribes the
  machine.

Tasks are claimed from a shared counter (a phase's tasks are known to every worker), so
a worker slowed by other load takes fewer: the split balances itself. Workers write their
frames straight into the output (rigc.io.npz_stream.NpzRegions) and send back progress
counts and SpanDone (CRCs), never mesh arrays. A worker that dies stops the bake (exit 1,
naming it: WorkerLost), which keeps what it has written, to resume; workers whose
coordinator died exit within POLL seconds.
"""

from __future__ import annotations

import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator

from rigc.errors import RigcError
from rigc.io.bake_job import SIMULATE, BakeJob, WorkerLost, phases
from rigc.io.farm_worker import (WorkerState, restore_cores, share_cores, spec_path,
                                threads_for, warm_kernels)

POLL = 0.5  # seconds between checks that the workers (or, in a worker, its coordinator) live
WAIT_SECONDS = 0.02  # a worker's wait for the coordinator's simulation to release a span


WAIT = -1  # _claim: the phase's next task is not released yet


def _claim(counter, end: int, alive: Callable[[], None] | None = None,
           released=None) -> int | None:
    """The next unclaimed task index below `end` (a phase's tasks are base..end-1 of one
    counter that only grows), None when all are taken, or WAIT when the next one is not
    released yet (index >= `released`, a shared value the coordinator raises as its
    simulation passes each span). A worker still finishing the previous phase cannot
    take one of the next: that phase starts at its `end`. `alive()` (the coordinator's
    check that its workers live, which raises) runs while the lock is busy: a worker
    killed while holding it would otherwise hang the bake."""
    lock = counter.get_lock()
    while not lock.acquire(timeout=POLL):
        if alive is not None:
            alive()
    try:
        if counter.value >= end:
            return None
        if released is not None and counter.value >= released.value:
            return WAIT
        counter.value += 1
        return counter.value - 1
    finally:
        lock.release()


def _pool_worker(threads: int, spec: str, program, tasks, events, counter, released,
                 parent: int) -> None:
    """A worker process: held to its share of kernel threads, with the program it
    inherited (forked) or loads now (spawned), it claims the tasks of each phase sent to
    it until None;
    events get progress counts, SpanDone results, ("done", None) per finished task, or
    the exception that stopped it. It leaves when its coordinator is gone, and ignores
    Ctrl-C (SIGINT reaches the whole process group): the coordinator stops it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    share_cores(threads)
    state = WorkerState()
    if program is not None:
        state.keep(program)
    else:
        state.preload(spec)
    while True:
        try:
            item = tasks.get(timeout=POLL)
        except queue.Empty:
            if os.getppid() != parent:
                return
            continue
        if item is None:
            return
        job, phase, base, pipelined = item
        try:
            while (index := _claim(counter, base + len(phase), None, released)) is not None:
                if index == WAIT:  # the coordinator is still simulating up to it
                    if os.getppid() != parent:
                        return
                    time.sleep(WAIT_SECONDS)
                    continue
                if pipelined:  # read the checkpoints written since this process last did
                    state.forget_simulations(job)
                for span in state.run(job, phase[index - base], events.put):
                    events.put(span)
                events.put(("done", None))
        except BaseException as exc:  # handed to the coordinator, which re-raises it
            events.put(("error", _picklable(exc)))
            return


def _picklable(exc: BaseException) -> BaseException:
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RigcError(f"a bake worker failed: {type(exc).__name__}: {exc}")


def can_fork() -> bool:
    """Whether workers may be forked now: the platform forks, no thread but this one runs
    (a thread holding a lock at the fork would leave it held forever in the child), and
    numba's threading layer (parallel kernels: rigc.kernels.strands_jit) has not started
    its threads (a child of a process that started GNU OpenMP's is killed at once)."""
    import multiprocessing

    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return ("fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1
            and not getattr(parallel, "_is_initialized", False))


class ProcessPoolExecutor:
    """`--workers N`: this process and N - 1 worker processes (see the module docstring).
    `start()` (the CLI calls it before loading the spec) spawns the workers early where
    they cannot be forked; `launch()` (the bake calls it once it has planned, before its
    own threads start) forks them warm. `close()` stops them and gives this process its
    threads back."""

    POLL = POLL

    def __init__(self, spec: str, workers: int):
        self.spec, self.workers = spec_path(spec), workers
        self.procs: list = []
        self.tasks = self.events = self.counter = self.released = None
        self.state = WorkerState()  # the coordinator's own share
        self.shared = False  # whether this process holds only its share of the cores
        self.previous: str | None = None  # its kernel-thread limit before (restore_cores)

    def start(self) -> None:
        """Spawn the workers now, unless they will be forked (the better way: `launch`)."""
        if self.workers > 1 and not self.procs and not can_fork():
            self._start("spawn", None)

    def launch(self, program, job: BakeJob, todo: list[tuple[int, int]]) -> None:
        """Before the bake's first task, with no thread of the bake started yet: fork the
        workers (spawn them if that is not safe, can_fork), then hold this process to its
        own share of the cores. A stateless rig's kernels are called on a few of its frames
        first, so that the workers inherit them loaded; a rig with simulation ops forks at
        once: this process then simulates while the workers wait for spans (_phase), and
        its simulation may start numba's threads, after which forking is unsafe."""
        self.state.keep(program)
        if self.workers > 1 and not self.procs:
            from rigc.kernels import skin_threads

            if phases(program, todo)[0] != [SIMULATE]:
                warm_kernels(program, job, todo)
                skin_threads.quiesce()
            self._start("fork" if can_fork() else "spawn", program)
        self._share_cores()

    def _start(self, method: str, program) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context(method)
        self.tasks, self.events = ctx.Queue(), ctx.Queue()
        self.counter, self.released = ctx.Value("q", 0), ctx.Value("q", 0)
        threads = threads_for(self.workers)
        inherited = program if method == "fork" else None
        sys.stdout.flush()  # a forked child must not write the parent's buffered output again
        sys.stderr.flush()
        self.procs = [ctx.Process(target=_pool_worker, daemon=True,
                                  args=(threads, self.spec, inherited, self.tasks,
                                        self.events, self.counter, self.released,
                                        os.getpid()),
                                  name=f"rigc-bake-worker-{i}")
                      for i in range(1, self.workers)]
        for proc in self.procs:
            proc.start()

    def _share_cores(self) -> None:
        """Hold this process to its share of the cores, as the workers hold theirs."""
        if self.workers > 1 and not self.shared:
            self.previous = share_cores(threads_for(self.workers))
            self.shared = True

    def __call__(self, job: BakeJob, job_phases: list[list]) -> Iterator:
        import multiprocessing

        if self.counter is None:  # a single process (--workers 1, or launch never called)
            ctx = multiprocessing.get_context()
            self.counter, self.released = ctx.Value("q", 0), ctx.Value("q", 0)
        try:
            if len(job_phases) == 2 and job_phases[0] == [SIMULATE]:
                yield from self._phase(job, job_phases[1], simulate=True)
                job_phases = []
            for phase in job_phases:
                yield from self._phase(job, phase)
            for _ in self.procs:
                self.tasks.put(None)
        finally:
            self.close()

    def _phase(self, job: BakeJob, phase: list, simulate: bool = False) -> Iterator:
        """Every task of one phase run, here or by the workers; yields their events.

        `simulate`: the phase's spans follow a simulation (rigc.io.bake_job.phases: one
        simulating task, then the spans from its checkpoints). Rather than simulating the
        whole range while the workers wait, this process simulates span after span
        (continuing in memory, writing the checkpoints), releasing each to the workers as
        soon as its checkpoints are on disk; then it takes spans itself like a worker."""
        base = self.counter.value  # the previous phase's tasks are all claimed and done
        end = base + len(phase)
        self.released.value = base if simulate else end
        for _ in self.procs:
            self.tasks.put((job, phase, base, simulate))
        left = len(phase)
        if simulate:
            for k, task in enumerate(phase):
                self.state.simulate_to(job, task[-1][1])
                self.released.value = base + k + 1
                for event in self._ready():
                    left -= self._handle(event)
                    if not isinstance(event, tuple):
                        yield event
        while left:
            for event in self._ready():
                left -= self._handle(event)
                if not isinstance(event, tuple):
                    yield event
            if not left:
                return
            index = _claim(self.counter, end, self._check_alive, self.released)
            if index is not None:
                counts: list[int] = []
                done = self.state.run(job, phase[index - base], counts.append)
                yield from counts
                yield from done
                left -= 1
                continue
            event = self._next()
            left -= self._handle(event)
            if not isinstance(event, tuple):
                yield event

    @staticmethod
    def _handle(event) -> int:
        """1 for a finished task, 0 for progress or a SpanDone; a worker's error raised."""
        if isinstance(event, tuple) and event[0] == "error":
            raise event[1]
        return 1 if isinstance(event, tuple) else 0

    def _ready(self) -> list:
        """The events already waiting (none without workers), after checking they live."""
        found = []
        while self.events is not None:
            try:
                found.append(self.events.get_nowait())
            except queue.Empty:
                break
        self._check_alive()
        return found

    def _next(self):
        """The next event; a dead worker is noticed within POLL seconds even while the others
        keep the queue busy (its task would never finish, and the rest would run for
        nothing)."""
        while True:
            try:
                event = self.events.get(timeout=self.POLL)
            except queue.Empty:
                event = None
            self._check_alive()
            if event is not None:
                return event

    def _check_alive(self) -> None:
        dead = [p for p in self.procs if p.exitcode not in (None, 0)]
        if dead:
            raise WorkerLost(dead[0].name, dead[0].exitcode) from None

    def close(self) -> None:
        """Stop the workers (also a pool started for a bake that then had nothing to do) and
        give this thread its cores back. Tasks still buffered for workers are dropped: the
        queue's feeder thread would otherwise block the coordinator's exit on a pipe nobody
        reads (after a worker died)."""
        if self.tasks is not None:
            self.tasks.cancel_join_thread()
        for proc in self.procs:
            if proc.is_alive():
                proc.terminate()
            proc.join()
        self.procs = []
        if self.shared:
            restore_cores(self.previous)
            self.shared = False
