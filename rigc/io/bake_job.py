"""What travels through a farm's scheduler for one bake: paths, hashes and counts.

A BakeJob is the same for every task of a bake: where the rig is (the worker loads it
itself from the shared file system), the program hash it must have, the output being
filled (workers write their frames straight into it, rigc.io.npz_stream.NpzRegions),
its layout, the frames, the --set values and the evaluation path. A task is a list of
spans (start, stop: indexes into the job's frames) or SIMULATE; a worker answers with
one SpanDone per span (CRCs and byte counts, never mesh arrays) and progress counts.
"""

from __future__ import annotations

from dataclasses import dataclass

from rigc.cache_paths import cache_root
from rigc.evaluate.simulation import SimulationOp
from rigc.io.npz_stream import Member

SIMULATE = "simulate"  # a task: run the bake's simulations to its last frame (checkpoints)


@dataclass(frozen=True)
class BakeJob:
    """Everything a worker needs for any part of one bake (small: no mesh data).

    `frames`: the whole bake's frames (F,), float64 values; `members`: the output's
    layout (its meshes then `frames`); `kernels`: the bake's evaluation path
    (rigc.io.bake.kernel_choice)."""

    spec: str
    program_hash: str
    stream: str
    members: tuple[Member, ...]
    frames: tuple[float, ...]
    overrides: tuple[tuple[str, float], ...]
    kernels: bool


@dataclass(frozen=True)
class SpanDone:
    """A span written into the output: frames[start:stop], and per mesh member the
    (bytes, CRC-32 of those bytes alone) the coordinator folds in (NpzStream.advance)."""

    start: int
    stop: int
    crcs: tuple[tuple[str, int, int], ...]  # (member, nbytes, crc)


def phases(program, spans: list[tuple[int, int]]) -> list[list]:
    """The tasks of a bake, in phases that run one after the other (each phase's tasks in
    parallel). Stateless rigs: one task per span. Rigs with simulation ops: first one task
    that simulates the whole range, writing the simulation's checkpoints to the shared
    disk cache (rigc.evaluate.simulation), then the spans in parallel, each reading those
    checkpoints; without a disk cache (RIGC_CACHE_DIR=) all spans in order in one task.
    (`--workers` overlaps the two phases: rigc.io.farm_pool releases each span as soon as
    the simulation has passed it.)"""
    if not spans:
        return []
    if not any(isinstance(op, SimulationOp) for op in program.ops):
        return [[[span] for span in spans]]
    if cache_root("sim") is None:
        return [[list(spans)]]
    return [[SIMULATE], [[span] for span in spans]]
