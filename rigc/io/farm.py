"""Executors that run a bake's spans elsewhere: a local process pool or Dask.

Workers load the rig themselves from its path — the farm shares a file system — once
per process (WorkerState, keyed by program hash), and write their frames straight into
the output the coordinating bake is filling (rigc.io.npz_stream.NpzRegions): through
the scheduler travel only a BakeJob (paths, hashes, counts) and, back, each span's
CRCs (SpanDone), never mesh arrays. The coordinator decides the evaluation path once
for the whole bake (rigc.io.bake.kernel_choice) and every task takes it, so the bytes
do not depend on which worker, how many, or how long a span. Local workers are pinned
to their share of the cores (pin), so that workers x threads fits the machine.
Rigs with simulation ops run in phases (rigc.io.bake_job.phases). Dask tasks are
retried when a worker dies (`retries`); a task run twice writes the same bytes.
"""

from __future__ import annotations

import queue
from collections.abc import Iterator
from pathlib import Path

from rigc.errors import Mark, RigcError, SpecError
from rigc.io.bake_job import BakeJob
from rigc.io.farm_worker import WorkerState, pin, threads_for



def _pool_worker(slot: int, threads: int, spec: str, tasks, events) -> None:
    """A pool process: pinned to its cores, it loads the rig at once (while the
    coordinator still plans), then runs tasks until None; events get progress counts,
    SpanDone results, ("done", None) per finished task, or the exception that stopped it."""
    pin(slot, threads)
    state = WorkerState()
    state.preload(spec)
    for item in iter(tasks.get, None):
        job, task = item
        try:
            for span in state.run(job, task, events.put):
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


class ProcessPoolExecutor:
    """`--workers N`: N local processes (spawned: no forked numpy/BLAS/numba state), each
    pinned to its share of the cores, loading the rig once and serving tasks from a queue;
    progress comes back per mesh sub-chunk. `start()` (the CLI calls it before loading the
    spec itself) lets the workers load while the coordinator plans. A worker that dies
    fails the bake (exit 1, naming it)."""

    POLL = 0.5  # seconds between checks that the workers are alive

    def __init__(self, spec: str, workers: int):
        self.spec, self.workers = spec_path(spec), workers
        self.procs: list = []
        self.tasks = self.events = None

    def start(self) -> None:
        import multiprocessing

        if self.procs:
            return
        ctx = multiprocessing.get_context("spawn")
        self.tasks, self.events = ctx.Queue(), ctx.Queue()
        threads = threads_for(self.workers)
        self.procs = [ctx.Process(target=_pool_worker, daemon=True,
                                  args=(i, threads, self.spec, self.tasks, self.events),
                                  name=f"rigc-bake-worker-{i}") for i in range(self.workers)]
        for proc in self.procs:
            proc.start()

    def __call__(self, job: BakeJob, phases: list[list]) -> Iterator:
        self.start()
        try:
            for phase in phases:
                for task in phase:
                    self.tasks.put((job, task))
                left = len(phase)
                while left:
                    event = self._next(self.events, self.procs)
                    if isinstance(event, tuple) and event[0] == "error":
                        raise event[1]
                    if isinstance(event, tuple):
                        left -= 1
                    else:
                        yield event
            for _ in self.procs:
                self.tasks.put(None)
        finally:
            self.close()

    def close(self) -> None:
        """Stop the workers (also a pool started for a bake that then had nothing to do).
        Tasks still buffered for them are dropped: the queue's feeder thread would otherwise
        block the coordinator's exit on a pipe nobody reads (after a worker died)."""
        if self.tasks is not None:
            self.tasks.cancel_join_thread()
        for proc in self.procs:
            if proc.is_alive():
                proc.terminate()
            proc.join()
        self.procs = []

    def _next(self, events, procs):
        """The next event; a dead worker is noticed within POLL seconds even while the others
        keep the queue busy (its task would never finish, and the rest would run for
        nothing)."""
        while True:
            try:
                event = events.get(timeout=self.POLL)
            except queue.Empty:
                event = None
            dead = [p for p in procs if p.exitcode not in (None, 0)]
            if dead:
                raise RigcError(f"bake worker {dead[0].name} died (exit code "
                                f"{dead[0].exitcode})") from None
            if event is not None:
                return event


CONNECT_TIMEOUT = 10.0  # seconds to reach a --scheduler before the bake fails (exit 2)


class DaskExecutor:
    """`--scheduler tcp://HOST:PORT`, or `--dask-local N` for an in-process LocalCluster
    of N single-threaded worker processes without nannies (a nanny process per worker
    doubled the cluster's start-up: 3.8 s of CPU against 1.7 s for a 48-frame bake; a
    worker that dies still has its tasks retried on the others)."""

    def __init__(self, spec: str, scheduler: str | None = None, local_workers: int | None = None,
                 retries: int = 3, connect_timeout: float = CONNECT_TIMEOUT):
        self.spec, self.scheduler, self.local_workers = spec_path(spec), scheduler, local_workers
        self.retries, self.connect_timeout = retries, connect_timeout
        self.client = None

    def close(self) -> None:
        """Nothing to stop: the client and cluster live only inside a bake's call."""

    def _connect(self):
        """A client of the scheduler, or the SpecError (exit 2) naming its address."""
        from distributed import Client

        try:
            return Client(self.scheduler, timeout=self.connect_timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f"cannot reach the Dask scheduler at {self.scheduler} within "
                            f"{self.connect_timeout:g} s ({exc})", Mark("--scheduler")) from None

    def __call__(self, job: BakeJob, phases: list[list]) -> Iterator:
        from distributed import Client, LocalCluster, Worker, as_completed

        cluster = None
        if self.client is not None:
            client = self.client
        elif self.scheduler:
            client = self._connect()
        else:
            cluster = LocalCluster(n_workers=self.local_workers or 2, threads_per_worker=1,
                                   processes=True, dashboard_address=None, worker_class=Worker)
            client = Client(cluster)
        try:
            from rigc.io.dask_worker import PLUGIN, RigcWorkerPlugin, dask_task

            # a LocalCluster's workers share this machine: each gets its share of the cores
            threads = None if self.scheduler or self.client is not None else \
                threads_for(self.local_workers or 2)
            client.register_plugin(RigcWorkerPlugin(threads), name=PLUGIN)
            for phase in phases:
                futures = [client.submit(dask_task, job, task, pure=False,
                                         retries=self.retries) for task in phase]
                for fut in as_completed(futures):
                    yield from fut.result()
        finally:
            if self.client is None:
                client.close()
                if cluster is not None:
                    cluster.close()


def spec_path(spec: str | Path) -> str:
    """The rig's path as workers on other machines of a shared file system see it."""
    return str(Path(spec).resolve())
