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

from collections.abc import Iterator
from pathlib import Path

from rigc.errors import Mark, SpecError
from rigc.io.bake_job import BakeJob
from rigc.io.farm_pool import ProcessPoolExecutor
from rigc.io.farm_worker import spec_path, threads_for

__all__ = ["DaskExecutor", "ProcessPoolExecutor", "spec_path"]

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
