"""The Dask side of a farm bake: a worker plugin giving each Dask worker process one
rigc.io.farm.WorkerState (its programs, loaded once per bake and reused for every task),
and the task that uses it. Imported only when a bake runs on Dask (the `dask` extra)."""

from __future__ import annotations

import os
import socket

from distributed import WorkerPlugin, get_worker

from rigc.io.bake_job import BakeJob, SpanDone
from rigc.io.farm_worker import WorkerState

PLUGIN = "rigc-bake"  # the plugin's name in each worker's plugins


class RigcWorkerPlugin(WorkerPlugin):
    """Registered by the bake (Client.register_plugin); workers that join later get it
    too. Its state lives on the worker's copy of the plugin, not in a module global."""

    name = PLUGIN

    def __init__(self, bake_process: tuple[str, int] | None = None):
        self.bake_process = bake_process  # (host, pid) of the bake: a LocalCluster's home
        self.state = None
        self.report = None  # progress(frames) of a LocalCluster's workers (the bake sets it)

    def setup(self, worker) -> None:
        """Give the worker its WorkerState. A worker in a process of its own (`dask worker`)
        runs as many compiled-kernel threads as it has task threads (`--nthreads`), unless
        $RIGC_KERNEL_THREADS says otherwise: the farm gave the process that many cores, so
        processes x threads stays within the host's cores (each process's kernels would
        otherwise take every core). A LocalCluster's workers, threads of the bake's own
        process, share its kernels' pool; their states are then handed the bake's loaded
        program (rigc.io.farm.DaskExecutor)."""
        from rigc.kernels import skin_threads

        if this_process() != self.bake_process and skin_threads.LIMIT not in os.environ:
            os.environ[skin_threads.LIMIT] = str(max(1, int(worker.state.nthreads)))
            skin_threads.quiesce()
        self.state = WorkerState()

    def teardown(self, worker) -> None:
        self.state = None


def this_process() -> tuple[str, int]:
    """(host, pid): which process a plugin's copy runs in, across hosts."""
    return socket.gethostname(), os.getpid()


def dask_task(job: BakeJob, task) -> list[SpanDone]:
    """One task on a Dask worker (a list of spans, or SIMULATE): WorkerState.run."""
    plugin = get_worker().plugins[PLUGIN]
    return plugin.state.run(job, task, plugin.report)
