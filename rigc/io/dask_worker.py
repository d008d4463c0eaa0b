"""The Dask side of a farm bake: a worker plugin giving each Dask worker process one
rigc.io.farm.WorkerState (its programs, loaded once per bake and reused for every task),
and the task that uses it. Imported only when a bake runs on Dask (the `dask` extra)."""

from __future__ import annotations

from distributed import WorkerPlugin, get_worker

from rigc.io.bake_job import BakeJob, SpanDone
from rigc.io.farm_worker import WorkerState

PLUGIN = "rigc-bake"  # the plugin's name in each worker's plugins


class RigcWorkerPlugin(WorkerPlugin):
    """Registered by the bake (Client.register_plugin); workers that join later get it
    too. Its state lives on the worker's copy of the plugin, not in a module global."""

    name = PLUGIN

    def __init__(self):
        self.state = None

    def setup(self, worker) -> None:
        """Give the worker its WorkerState (a LocalCluster's, inside the bake's process, is
        then handed the bake's loaded program: rigc.io.farm.DaskExecutor)."""
        self.state = WorkerState()

    def teardown(self, worker) -> None:
        self.state = None


def dask_task(job: BakeJob, task) -> list[SpanDone]:
    """One task on a Dask worker (a list of spans, or SIMULATE): WorkerState.run."""
    return get_worker().plugins[PLUGIN].state.run(job, task)
