"""Executors that run a bake's spans elsewhere: a local process pool or Dask.

Workers load the rig themselves from its path — the farm shares a file system — once
per process (WorkerState, keyed by program hash), and write their frames straight into
the output the coordinating bake is filling (rigc.io.npz_stream.NpzRegions): through
the scheduler travel only a BakeJob (paths, hashes, counts) and, back, each span's
CRCs (SpanDone), never mesh arrays. The coordinator decides the evaluation path once
for the whole bake (rigc.io.bake.kernel_choice) and every task takes it, so the bytes
do not depend on which worker, how many, or how long a span. `--workers` is
rigc.io.farm_pool (this process is one of the workers, the others forked from it warm).
Rigs with simulation ops run in phases (rigc.io.bake_job.phases). Dask tasks are
retried when a worker dies (`retries`); a task run twice writes the same bytes.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator

from rigc.errors import Mark, RigcError, SpecError
from rigc.io.bake_job import BakeJob
from rigc.io.farm_pool import ProcessPoolExecutor
from rigc.io.farm_worker import spec_path, warm_kernels

__all__ = ["DaskExecutor", "ProcessPoolExecutor", "spec_path"]

CONNECT_TIMEOUT = 10.0  # seconds to reach a --scheduler before the bake fails (exit 2)


class DaskExecutor:
    """`--scheduler tcp://HOST:PORT`, or `--dask-local N` for a LocalCluster of N
    single-threaded workers inside this process (threads: rigc's kernels release the GIL,
    and the workers use the program this process loaded and the kernels it loaded, so a
    local cluster costs only Dask's import, ≈ 0.9 s of CPU, and its start, ≈ 0.1 s;
    worker processes would each pay ≈ 1.2 s to load rigc, the rig and the kernels again,
    a nanny per worker more). The kernels' one thread pool per process keeps the local
    workers' threads within the cores. Tasks of a worker that dies are retried on the
    others (`retries`)."""

    def __init__(self, spec: str, scheduler: str | None = None, local_workers: int | None = None,
                 retries: int = 3, connect_timeout: float = CONNECT_TIMEOUT):
        self.spec, self.scheduler, self.local_workers = spec_path(spec), scheduler, local_workers
        self.retries, self.connect_timeout = retries, connect_timeout
        self.client = None
        self.program = None  # the coordinator's, for workers inside this process
        self.local = None  # (cluster, client) started by launch for --dask-local

    def launch(self, program, job: BakeJob, todo: list[tuple[int, int]]) -> None:
        """Before the bake's first task: for `--dask-local`, start the cluster (Dask's
        import is most of its cost) in a thread while this one calls the bake's kernels on
        a few frames, so that the workers, threads of this process using its program, find
        them loaded (two workers loading them at once took ≈ 5 s, not 1); a --scheduler's
        workers load their own."""
        self.program = program
        if self.client is not None or self.scheduler or self.local is not None:
            return
        started: list = []
        thread = threading.Thread(target=lambda: started.append(self._local_cluster()),
                                  name="rigc-dask-start", daemon=True)
        thread.start()
        try:
            warm_kernels(program, job, todo)
        finally:
            thread.join()
        if not started:
            raise RigcError("the Dask LocalCluster did not start")
        self.local = started[0]

    def _local_cluster(self):
        """(cluster, client) of N single-threaded workers inside this process."""
        from distributed import Client, LocalCluster, Worker

        cluster = LocalCluster(n_workers=self.local_workers or 2, threads_per_worker=1,
                               processes=False, dashboard_address=None, worker_class=Worker)
        return cluster, Client(cluster)

    def close(self) -> None:
        """Stop a local cluster that launch started and no bake used (a bake's own call
        stops it when it ends)."""
        if self.local is not None:
            cluster, client = self.local
            self.local = None
            client.close()
            cluster.close()

    def _connect(self):
        """A client of the scheduler, or the SpecError (exit 2) naming its address."""
        from distributed import Client

        try:
            return Client(self.scheduler, timeout=self.connect_timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f"cannot reach the Dask scheduler at {self.scheduler} within "
                            f"{self.connect_timeout:g} s ({exc})", Mark("--scheduler")) from None

    def __call__(self, job: BakeJob, phases: list[list]) -> Iterator:
        from distributed import as_completed

        cluster = None
        if self.client is not None:
            client = self.client
        elif self.scheduler:
            client = self._connect()
        else:
            cluster, client = self.local or self._local_cluster()
            self.local = None  # stopped below, when this bake ends
        try:
            from rigc.io.dask_worker import PLUGIN, RigcWorkerPlugin, dask_task, this_process

            client.register_plugin(RigcWorkerPlugin(this_process()), name=PLUGIN)
            progress: queue.Queue = queue.Queue()
            if cluster is not None:  # its workers are threads of this process: ours
                for worker in cluster.workers.values():
                    plugin = worker.plugins[PLUGIN]
                    plugin.report = progress.put  # frames per mesh sub-chunk
                    if self.program is not None:
                        plugin.state.keep(self.program)
            for phase in phases:
                futures = as_completed([client.submit(dask_task, job, task, pure=False,
                                                      retries=self.retries)
                                        for task in phase])
                yield from _collect(futures, progress)
        finally:
            if self.client is None:
                client.close()
                if cluster is not None:
                    cluster.close()


def _collect(futures, progress: queue.Queue, poll: float = 0.1) -> Iterator:
    """The SpanDone results of `futures` (distributed.as_completed) as they finish, and
    between them the progress counts that in-process workers put in `progress`: all of a
    task's counts before its results (the bar counts a part's frames once: rigc.io.bake).
    A --scheduler's workers report nothing there; their progress is per part."""
    while not futures.is_empty():
        if futures.has_ready():
            done = next(futures).result()
            yield from _drain(progress)
            yield from done
            continue
        try:
            yield progress.get(timeout=poll)
        except queue.Empty:
            pass
    yield from _drain(progress)


def _drain(progress: queue.Queue) -> Iterator[int]:
    while True:
        try:
            yield progress.get_nowait()
        except queue.Empty:
            return

