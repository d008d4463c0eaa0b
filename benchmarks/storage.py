"""The storage's own cost: writing a bake's bytes into a fresh file, without rigc.

Why: on tmpfs the write of a bake's output is the kernel allocating and filling pages,
and on this VM that costs 0.3-1.5 s per GB depending on the machine's memory state (the
same 4 GB `dd` into /dev/shm took 1.4 s and 5.9 s in two runs). It is part of every
bake's wall time and none of rigc's work, so the scaling and farm suites time it in the
same round, the way issue 22 takes "the bake minus the write of the same npz".

`write_seconds(folder, nbytes, processes, one_file)`: `nbytes` written with os.pwrite in
4 MiB blocks (the size of a bake's chunk writes) into a new file in `folder`, split in
equal contiguous regions over `processes` forked processes, into one file (as `--workers`
writes its output) or one file each; wall seconds from the first fork to the last exit,
the files removed afterwards.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

BLOCK = 4 << 20


def write_seconds(folder: Path, nbytes: int, processes: int = 1, one_file: bool = True) -> float:
    block = memoryview(np.ones(BLOCK, dtype=np.uint8))
    share = -(-nbytes // processes)
    paths = [folder / f"rigc_bench_storage_{os.getpid()}_{i}" for i in range(processes)]
    if one_file:
        paths = paths[:1] * processes
    for path in set(paths):
        path.unlink(missing_ok=True)
    start = time.perf_counter()
    children = []
    for i, path in enumerate(paths):
        begin, end = i * share, min(nbytes, (i + 1) * share)
        pid = os.fork()
        if pid == 0:  # the child writes its region and leaves without Python's clean-up
            code = 0
            try:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
                at, to = (begin, end) if one_file else (0, end - begin)  # its region
                while at < to:
                    at += os.pwrite(fd, block[:min(BLOCK, to - at)], at)
                os.close(fd)
            except BaseException:
                code = 1
            os._exit(code)
        children.append(pid)
    failed = [pid for pid in children if os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])]
    seconds = time.perf_counter() - start
    for path in set(paths):
        path.unlink(missing_ok=True)
    if failed:
        raise RuntimeError(f"a storage writer failed in {folder}")
    return seconds
