"""The skinning kernels' threads: a pool per process, and ranges of work spread over it.

Why a module of its own: the compiled kernels (skin_fast, skin_dq_fast, blendshape_fast)
and the numpy path's blocked products (skin_csr32) all release the GIL and split their
vertices over the cores the same way; none of them needs the others to do it.
"""

from __future__ import annotations

import os
from functools import cache
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor


LIMIT = "RIGC_KERNEL_THREADS"  # environment: at most this many kernel threads per process


def threads() -> int:
    """Worker threads: the CPUs this process may use, at most $RIGC_KERNEL_THREADS when it
    is set: a farm slot's share of a machine that other processes share. rigc.io.farm_pool
    sets it in each of its processes, so that processes x threads never exceeds the cores
    while the OS still moves each process to whichever core is free (pinning them to cores
    made a process wait for its core on a loaded machine)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    limit = os.environ.get(LIMIT, "")
    return max(1, min(cpus, int(limit))) if limit.isdigit() and int(limit) > 0 else cpus


@cache
def _pool(pid: int) -> ThreadPoolExecutor:
    """A thread pool per process id: a forked child must not submit to its parent's threads."""
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(threads(), thread_name_prefix="rigc-skin")


def run_parts(kernel, count: int, *args, parts: int | None = None) -> None:
    """kernel(*args, start, stop) over `parts` ranges of [0, count) (default: up to 4 per
    thread) in this process's thread pool; the kernel must release the GIL to gain.

    A few ranges per thread, so a thread that loses its core to another
    process does not hold up the rest.
    """
    parts = min(count, 4 * threads()) if parts is None else parts
    if parts <= 1:
        kernel(*args, 0, count)
        return
    edges = np.linspace(0, count, parts + 1).astype(int)
    if threads() == 1:  # no thread to hand the ranges to (same ranges: same bytes)
        for a, b in zip(edges[:-1], edges[1:]):
            kernel(*args, a, b)
        return
    for done in [_pool(os.getpid()).submit(kernel, *args, a, b)
                 for a, b in zip(edges[:-1], edges[1:])]:
        done.result()


def quiesce() -> None:
    """Stop this process's kernel threads; the next run_parts starts a fresh pool, sized by
    threads() then. Why: a process about to fork must have no threads running (rigc.io.
    farm_pool forks warm workers), and a process whose limit changed (threads()) needs a
    pool of its new size."""
    _pool(os.getpid()).shutdown(wait=True)
    _pool.cache_clear()


PARALLEL_FRAMES = 2048  # frames from which in_frame_ranges hands ranges to the threads


def in_frame_ranges(call, frames: int) -> None:
    """call(a, b) over ranges [a, b) that cover [0, frames): one range per kernel thread
    once a batch has PARALLEL_FRAMES frames (a shorter one is not worth the hand-off), else
    [0, frames) here. For the per-frame kernels (rigc.kernels.xform_jit, ik_jit), which
    release the GIL and compute every frame by the same instructions whatever its range,
    so the split never shows in the bits."""
    run_parts(call, frames, parts=threads() if frames >= PARALLEL_FRAMES else 1)
