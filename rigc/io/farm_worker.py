"""A farm worker's side of a bake, whatever runs it (a pool process, a Dask worker):
its loaded programs (WorkerState: once per process, by program hash, reused for every
span) and its share of the cores (share_cores).

A task writes its spans' frames straight into the output the coordinating bake is
filling (rigc.io.npz_stream.NpzRegions) and answers with their CRCs (SpanDone).
"""

from __future__ import annotations

import os
import sys
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.evaluate.simulation import SimulationOp
from rigc.io.bake_job import SIMULATE, BakeJob, SpanDone

PROGRAMS = 4  # programs a worker keeps (a long-lived Dask worker serves a few bakes)


def spec_path(spec: str | Path) -> str:
    """The rig's path as workers on other machines of a shared file system see it."""
    return str(Path(spec).resolve())


def cores() -> int:
    """Cores this process may use (the affinity mask, not the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def threads_for(workers: int) -> int:
    """Compiled-kernel threads per worker process so that workers x threads <= cores."""
    return max(1, cores() // max(1, workers))


def share_cores(threads: int) -> str | None:
    """Hold this process to `threads` compiled-kernel threads (rigc.kernels.skin_threads:
    $RIGC_KERNEL_THREADS), its share of the cores, and stop the kernels' pool so that the
    next one has that size; returns the variable's previous value (restore_cores). A
    count, not a set of cores: pinned to its core, a process waited for it while the
    other was free (measured at load 4.5: --workers 2 best 4.52 s pinned, 3.74 s not)."""
    from rigc.kernels import skin_threads

    previous = os.environ.get(skin_threads.LIMIT)
    os.environ[skin_threads.LIMIT] = str(threads)
    skin_threads.quiesce()
    _numba_threads(threads)
    return previous


def _numba_threads(threads: int | None) -> None:
    """Numba's parallel kernels (rigc.kernels.strands_jit) in this thread: at most
    `threads` (None: all numba has). Their OpenMP threads spin between a simulation's
    steps, taking the core another worker needs. Only where numba is loaded already."""
    numba = sys.modules.get("numba")
    if numba is not None:
        limit = numba.config.NUMBA_NUM_THREADS
        numba.set_num_threads(limit if threads is None else min(threads, limit))


def restore_cores(previous: str | None) -> None:
    """Undo share_cores: the variable as it was, and a pool of the old size next time."""
    from rigc.kernels import skin_threads

    if previous is None:
        os.environ.pop(skin_threads.LIMIT, None)
    else:
        os.environ[skin_threads.LIMIT] = previous
    skin_threads.quiesce()
    _numba_threads(None)


WARM_FRAMES = 8  # frames evaluated to load a bake's compiled kernels before its tasks


def warm_kernels(program, job: BakeJob, todo: list[tuple[int, int]]) -> None:
    """Evaluate the first WARM_FRAMES frames still to do on the bake's path (job.kernels)
    and drop the values: the compiled kernels' first calls (≈ 0.55 s of CPU: numba loads
    each from its cache) are then paid once in this process, before the workers that
    share or inherit it start. Numba compiles per type signature, not per size, so a few
    frames load what the whole bake calls."""
    a, b = todo[0]
    program.evaluate(np.asarray(job.frames[a:min(b, a + WARM_FRAMES)]),
                     dict(job.overrides) or None, fast=job.kernels)


class WorkerState:
    """One worker process's loaded programs, by program hash (the last PROGRAMS): a
    worker loads a bake's rig (and prepares its ops' runtime state, compiled kernels
    included) once, and reuses it for every span it runs."""

    def __init__(self):
        self.programs: OrderedDict = OrderedDict()

    def preload(self, spec: str) -> None:
        """Load the rig at `spec` ahead of its first task (a worker starting alongside the
        coordinator); a rig that fails to load here fails in its first task, worded."""
        try:
            program = self._load(spec)
        except Exception:  # noqa: BLE001 - reported by the task that needs it
            return
        self.keep(program)

    @staticmethod
    def _load(spec: str):
        from rigc.io import program_cache

        program = program_cache.lookup(spec) if spec.endswith((".yaml", ".yml")) else None
        if program is None:
            from rigc.compile.compiler import program_from_path

            program = program_from_path(spec)
        program.prepare()
        return program

    def keep(self, program) -> None:
        """Hold `program` (loaded here, or inherited by a forked worker) for its bake's tasks."""
        self.programs[program.spec_hash] = program
        self.programs.move_to_end(program.spec_hash)
        while len(self.programs) > PROGRAMS:
            self.programs.popitem(last=False)

    def program(self, job: BakeJob):
        """The job's program; a SpecError if the rig at job.spec is no longer the one the
        bake planned (edited mid-bake)."""
        if job.program_hash in self.programs:
            self.programs.move_to_end(job.program_hash)
            return self.programs[job.program_hash]
        program = self._load(job.spec)
        if program.spec_hash != job.program_hash:
            raise SpecError(f"'{job.spec}' (or a file it reads) changed after the bake "
                            "started; rerun the bake", Mark(job.spec))
        self.keep(program)
        return program

    def simulate_to(self, job: BakeJob, stop: int) -> None:
        """Run the job's simulations through frames[stop - 1], writing their checkpoints
        (what the SIMULATE task does for the whole range, in steps)."""
        frames = np.asarray(job.frames[stop - 1:stop], dtype=np.float64)
        self.program(job).evaluate(frames, dict(job.overrides) or None, fast=job.kernels)

    def forget_simulations(self, job: BakeJob) -> None:
        """Drop the job's simulated states held in memory (its simulation ops' runtime
        state), so that its next span reads the checkpoints on disk again, including those
        another process wrote since (it would otherwise simulate past the last ones it
        read itself)."""
        for op in self.program(job).ops:
            if isinstance(op, SimulationOp):
                op.prepare()

    def run(self, job: BakeJob, task, report: Callable[[int], None] | None = None
            ) -> list[SpanDone]:
        """Run one task (a list of spans, or SIMULATE): write each span's frames into the
        output; `report(frames)` after each mesh sub-chunk (progress)."""
        from rigc.io.bake import evaluate_float32
        from rigc.io.npz_stream import NpzRegions

        program = self.program(job)
        frames = np.asarray(job.frames, dtype=np.float64)
        overrides = dict(job.overrides) or None
        if task == SIMULATE:  # fills the simulations' checkpoints up to the last frame
            program.evaluate(frames[-1:], overrides, fast=job.kernels)
            return []
        done = []
        with NpzRegions(job.stream, list(job.members)) as out:
            for a, b in task:
                crcs: dict[str, int] = {}
                sizes: dict[str, int] = {}
                for start, stop, meshes in evaluate_float32(program, frames[a:b], overrides,
                                                            job.kernels):
                    for name, points in meshes.items():
                        crcs[name] = out.write_rows(name, a + start, points, crcs.get(name, 0))
                        sizes[name] = sizes.get(name, 0) + points.nbytes
                    if report is not None:
                        report(stop - start)
                done.append(SpanDone(a, b, tuple((n, sizes[n], crcs[n]) for n in crcs)))
        return done
