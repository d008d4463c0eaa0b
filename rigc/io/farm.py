"""Executors that run a bake's chunks elsewhere: a local process pool or Dask.

Workers load the spec (or compiled program) themselves from its path — the
farm shares a file system — and write their parts atomically; the
coordinating process records them in the manifest and assembles. The
coordinator decides the evaluation path once for the whole bake
(rigc.io.bake.kernel_choice) and every task takes it, so a part's bytes do not
depend on which worker, how many, or how long its chunk. Rigs with
simulation ops are stateful over time, so all their chunks run in order as
one task. Dask tasks are retried when a worker dies (`retries`).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np


@lru_cache(maxsize=4)
def _program(spec: str):
    """A worker compiles each spec once (bounded: a long-lived Dask worker serves a few
    jobs at a time, and an old job's program is dropped, not kept for the process's life)."""
    from rigc.compile.compiler import program_from_path

    return program_from_path(spec)


def bake_parts_task(spec: str, chunks: list[list[float]], folder: str,
                    overrides: dict[str, float] | None, kernels: bool) -> list[tuple[str, int]]:
    """One task: evaluate chunks in order, on the bake's path `kernels` (decided once by
    the coordinating process: rigc.io.bake.kernel_choice), and write their parts."""
    from rigc.io.bake import write_part

    program = _program(spec)
    return [(str(write_part(program, np.asarray(c), Path(folder), overrides, kernels)),
             len(c)) for c in chunks]


def _is_stateful(program) -> bool:
    from rigc.evaluate.simulation import SimulationOp

    return any(isinstance(op, SimulationOp) for op in program.ops)


def _tasks(program, chunks) -> list[list[list[float]]]:
    as_lists = [c.tolist() for c in chunks]
    if _is_stateful(program):
        return [as_lists] if as_lists else []
    return [[c] for c in as_lists]


class ProcessPoolExecutor:
    """`--workers N`: a local pool of processes."""

    def __init__(self, spec: str, workers: int):
        self.spec, self.workers = spec, workers

    def __call__(self, program, chunks, folder: Path, overrides, kernels: bool):
        import concurrent.futures as cf
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")  # no forked numpy/BLAS state
        with cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx) as pool:
            futures = [pool.submit(bake_parts_task, self.spec, t, str(folder), overrides,
                                   kernels)
                       for t in _tasks(program, chunks)]
            for fut in cf.as_completed(futures):
                for path, count in fut.result():
                    yield Path(path), count


CONNECT_TIMEOUT = 10.0  # seconds to reach a --scheduler before the bake fails (exit 2)


class DaskExecutor:
    """`--scheduler tcp://HOST:PORT`, or `--dask-local N` for an in-process LocalCluster."""

    def __init__(self, spec: str, scheduler: str | None = None, local_workers: int | None = None,
                 retries: int = 3, connect_timeout: float = CONNECT_TIMEOUT):
        self.spec, self.scheduler, self.local_workers = spec, scheduler, local_workers
        self.retries, self.connect_timeout = retries, connect_timeout
        self.client = None

    def _connect(self):
        """A client of the scheduler, or the SpecError (exit 2) naming its address."""
        from distributed import Client

        from rigc.errors import Mark, SpecError

        try:
            return Client(self.scheduler, timeout=self.connect_timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f"cannot reach the Dask scheduler at {self.scheduler} within "
                            f"{self.connect_timeout:g} s ({exc})", Mark("--scheduler")) from None

    def __call__(self, program, chunks, folder: Path, overrides, kernels: bool):
        from distributed import Client, LocalCluster, as_completed

        cluster = None
        if self.client is not None:
            client = self.client
        elif self.scheduler:
            client = self._connect()
        else:
            cluster = LocalCluster(n_workers=self.local_workers or 2, threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        try:
            futures = [client.submit(bake_parts_task, str(Path(self.spec).resolve()), t,
                                     str(folder.resolve()), overrides, kernels, pure=False,
                                     retries=self.retries)
                       for t in _tasks(program, chunks)]
            for fut in as_completed(futures):
                for path, count in fut.result():
                    yield Path(path), count
        finally:
            if self.client is None:
                client.close()
                if cluster is not None:
                    cluster.close()
