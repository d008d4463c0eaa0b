"""Timing helpers the benchmark suites share."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Callable, Iterator


def best_of(paths: dict[str, Callable[[], object]],
            rounds: int) -> tuple[dict[str, float], dict[str, float]]:
    """(best wall seconds, best CPU seconds) per path, every path once per round in turn
    (so a shared machine's load hits them alike)."""
    wall = {name: float("inf") for name in paths}
    cpu = dict(wall)
    for _ in range(rounds):
        for name, fn in paths.items():
            t, c = time.perf_counter(), time.process_time()
            fn()
            wall[name] = min(wall[name], time.perf_counter() - t)
            cpu[name] = min(cpu[name], time.process_time() - c)
    return wall, cpu


@contextmanager
def timed_method(cls: type, name: str) -> Iterator[tuple[list[float], list[float]]]:
    """Patch `cls.name` to record each call's wall and CPU seconds into the yielded lists;
    the original method is back when the block ends, however it ends."""
    original = getattr(cls, name)
    walls: list[float] = []
    cpus: list[float] = []

    def timed(self, *args, **kwargs):
        t, c = time.perf_counter(), time.process_time()
        out = original(self, *args, **kwargs)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        return out

    setattr(cls, name, timed)
    try:
        yield walls, cpus
    finally:
        setattr(cls, name, original)
