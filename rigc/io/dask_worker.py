"""The Dask side of a farm bake: a worker plugin giving each Dask worker process one
rigc.io.farm.WorkerState (its programs, loaded once per bake and reused for every task),
and the task that uses it. Imported only when a bake runs on Dask (the `dask` extra)."""

from __future__ import annotations

from distributed import WorkerPlugin, get_worker

from rigc.io.bake_job import BakeJob, SpanDone
from rigc.io.farm_worker import WorkerState, pin

PLUGIN = "rigc-bake"  # the plugin's name in each worker's plugins


class RigcWorkerPlugin(WorkerPlugin):
    """Registered by the bake (Client.register_plugin); workers that join later get it
    too. Its state lives on the worker's copy of the plugin, not in a module global."""

    name = PLUGIN

    def __init__(self, threads: int | None = None):
        self.threads = threads  # cores per worker of a LocalCluster (None: leave them)
        self.state = None

    def setup(self, worker) -> None:
        """Pin a LocalCluster worker (named 0, 1, ...) to its share of the cores before its
        task threads start (they inherit it), then give it its WorkerState."""
        if self.threads and isinstance(worker.name, int):
            pin(worker.name, self.threads)
        self.state = WorkerState()

    def teardown(self, worker) -> None:
        self.state = None


def dask_task(job: BakeJob, task) -> list[SpanDone]:
    """One task on a Dask worker (a list of spans, or SIMULATE): WorkerState.run."""
    return get_worker().plugins[PLUGIN].state.run(job, task)
