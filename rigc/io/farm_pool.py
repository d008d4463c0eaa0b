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

Tasks are handed out one at a time as processes ask (rigc.io.farm_dispatch: one pipe
per worker, served by a thread of this process), so a worker slowed by other load takes
fewer: the split balances itself. Workers write their frames straight into the output
(rigc.io.npz_stream.NpzRegions) and send back progress counts and SpanDone (CRCs), never
mesh arrays. A worker that dies (killed, out of memory) costs only its task, which another
process runs again (the same bytes at the same place: the bake's result does not change);
the bake says so on stderr. Workers whose coordinator died exit within POLL seconds.
"""

from __future__ import annotations

import os
import queue
import signal
import sys
import threading
from collections.abc import Iterator

from rigc.errors import RigcError
from rigc.io.bake_job import SIMULATE, BakeJob, phases
from rigc.io.farm_dispatch import POLL, Dispatcher, TaskBook
from rigc.io.farm_worker import (WorkerState, restore_cores, share_cores, spec_path,
                                threads_for, warm_kernels)


def _pool_worker(threads: int, spec: str, program, conn, parent: int) -> None:
    """A worker process: held to its share of kernel threads, with the program it
    inherited (forked) or loads now (spawned), it asks its pipe for a task, runs it,
    reports, and asks again, until told to stop (None) or its coordinator is gone. It
    ignores Ctrl-C (SIGINT reaches the whole process group): the coordinator stops it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    share_cores(threads)
    state = WorkerState()
    if program is not None:
        state.keep(program)
    else:
        state.preload(spec)
    try:
        _serve_tasks(state, conn, parent)
    except (EOFError, OSError):  # the coordinator's end closed: it stopped, or died
        return


def _serve_tasks(state: WorkerState, conn, parent: int) -> None:
    phase = None
    while True:
        conn.send(("claim",))
        order = _next_order(conn, parent)
        if order is None:
            return
        index, payload = order
        if payload is not None:
            phase = payload
        job, tasks, pipelined = phase
        try:
            if pipelined:  # read the checkpoints written since this process last did
                state.forget_simulations(job)
            for span in state.run(job, tasks[index], lambda n: conn.send(("progress", n))):
                conn.send(("span", span))
        except BaseException as exc:  # handed to the coordinator, which re-raises it
            conn.send(("error", _picklable(exc)))
            return
        conn.send(("done", index))


def _next_order(conn, parent: int):
    """The coordinator's next message (a task, or None: stop); None as well once the
    coordinator is gone (checked every POLL seconds: a forked sibling may hold a copy of
    the coordinator's end of this pipe, so its death does not always end the pipe)."""
    while True:
        try:
            if conn.poll(POLL):
                return conn.recv()
        except (EOFError, OSError):
            return None
        if os.getppid() != parent:
            return None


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

    def __init__(self, spec: str, workers: int):
        self.spec, self.workers = spec_path(spec), workers
        self.procs: dict[str, tuple] = {}  # name -> (this end of its pipe, process)
        self.book = TaskBook()
        self.dispatcher: Dispatcher | None = None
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
        """One process and one pipe per worker, each pipe's far end closed here as soon as
        its process has it (so that a worker's death ends its pipe)."""
        import multiprocessing

        ctx = multiprocessing.get_context(method)
        threads = threads_for(self.workers)
        inherited = program if method == "fork" else None
        sys.stdout.flush()  # a forked child must not write the parent's buffered output again
        sys.stderr.flush()
        for i in range(1, self.workers):
            here, there = ctx.Pipe(duplex=True)
            proc = ctx.Process(target=_pool_worker, daemon=True, name=f"rigc-bake-worker-{i}",
                               args=(threads, self.spec, inherited, there, os.getpid()))
            proc.start()
            there.close()
            self.procs[proc.name] = (here, proc)

    def _share_cores(self) -> None:
        """Hold this process to its share of the cores, as the workers hold theirs."""
        if self.workers > 1 and not self.shared:
            self.previous = share_cores(threads_for(self.workers))
            self.shared = True

    def __call__(self, job: BakeJob, job_phases: list[list]) -> Iterator:
        if self.procs and self.dispatcher is None:  # after the fork: threads are safe now
            self.dispatcher = Dispatcher(self.book, self.procs)
            self.dispatcher.start()
        try:
            if len(job_phases) == 2 and job_phases[0] == [SIMULATE]:
                yield from self._phase(job, job_phases[1], simulate=True)
                job_phases = []
            for phase in job_phases:
                yield from self._phase(job, phase)
        finally:
            self.close()

    def _phase(self, job: BakeJob, phase: list, simulate: bool = False) -> Iterator:
        """Every task of one phase run, here or by the workers; yields their events
        (progress counts and SpanDone).

        `simulate`: the phase's spans follow a simulation (rigc.io.bake_job.phases: one
        simulating task, then the spans from its checkpoints). Rather than simulating the
        whole range while the workers wait, this process simulates span after span
        (continuing in memory, writing the checkpoints), releasing each to the workers as
        soon as its checkpoints are on disk; then it takes spans itself like a worker."""
        self.book.start_phase(job, phase, pipelined=simulate)
        self._wake()
        left = len(phase)
        if simulate:
            for k, task in enumerate(phase):
                self.state.simulate_to(job, task[-1][1])
                self.book.release(k + 1)
                self._wake()
                finished, passed = self._handle(self._ready())
                left -= finished
                yield from passed
        while left:
            finished, passed = self._handle(self._ready())
            left -= finished
            yield from passed
            if not left:
                return
            index = self.book.claim()
            if index is not None:
                counts: list[int] = []
                done = self.state.run(job, phase[index], counts.append)
                yield from counts
                yield from done
                left -= 1
                continue
            finished, passed = self._handle([self._next()])
            left -= finished
            yield from passed

    def _wake(self) -> None:
        if self.dispatcher is not None:
            self.dispatcher.wake()

    @staticmethod
    def _handle(events: list) -> tuple[int, list]:
        """(finished tasks among `events`, what to pass on: progress counts and SpanDone); a
        worker's error raised. A dead worker is reported on stderr, and the frames it had
        reported of the task it was running are taken back off the progress (its task runs
        again)."""
        finished, passed = 0, []
        for event in events:
            if not isinstance(event, tuple):
                passed.append(event)
            elif event[0] == "error":
                raise event[1]
            elif event[0] == "lost":
                _, name, exit_code, index, reported = event
                again = "; its task runs again" if index is not None else ""
                sys.stderr.write(f"rigc: bake worker {name} died (exit code {exit_code})"
                                 f"{again}\n")
                passed += [-reported] if reported else []
            else:  # ("done", index)
                finished += 1
        return finished, passed

    def _ready(self) -> list:
        """The events already waiting (none without workers)."""
        found = []
        while self.dispatcher is not None:
            try:
                found.append(self.dispatcher.events.get_nowait())
            except queue.Empty:
                break
        return found

    def _next(self):
        """The next event (the workers run every task that may start now)."""
        while True:
            try:
                return self.dispatcher.events.get(timeout=POLL)
            except queue.Empty:
                continue

    def close(self) -> None:
        """Stop the workers (also a pool started for a bake that then had nothing to do) and
        give this thread its cores back."""
        if self.dispatcher is not None:
            self.dispatcher.stop()
            self.dispatcher = None
        else:
            for conn, _ in self.procs.values():
                try:
                    conn.send(None)
                except OSError:
                    pass
        for conn, proc in self.procs.values():
            proc.join(timeout=POLL * 4)
            if proc.is_alive():
                proc.terminate()
                proc.join()
            conn.close()
        self.procs = {}
        if self.shared:
            restore_cores(self.previous)
            self.shared = False
