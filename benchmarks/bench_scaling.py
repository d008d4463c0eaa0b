"""How a bake scales: with its length, with the mesh's size, and in memory.

`python -m benchmarks.bench_scaling [--quick]`. Targets (issue 22): the cost per frame
stays flat (±20 %) from 100 to 100,000 frames; it is linear in vertices from 10k to 1M;
the peak memory of a 10,000-frame bake of 50k vertices and of a 100,000-frame bake of
~2k vertices stays below 1 GiB. Measurements, never assertions.

- frames: `rigc bake` processes of specs/walk_cycle.yaml with 1,640-vertex legs (3,280
  vertices; tests/test_farm_identical.py's big walk) over N frames, output to /dev/shm,
  on each path in turn (`--kernels reference`, then `compiled`: one path per series, as
  the default switches to the compiled kernels once a bake of this mesh is long enough);
  per N the marginal ms/frame (t(N) − t(10 frames)) / (N − 10) of wall, of CPU time and of
  user CPU time alone (start-up cancels; system time is mostly the kernel allocating the
  output's tmpfs pages, 3.9 GB at 100,000 frames, which varies with the machine's memory
  state, 0.3-1.5 s per GB here), the whole process's t(N) / N (start-up included: what dominated
  short bakes' figures before), best of the rounds; peak RSS of each process (its own
  VmHWM, bench_bake.rigc_process); the storage alone in the same rounds (benchmarks/storage.py: the output
  file's bytes written into a fresh /dev/shm file with no rigc), as a marginal ms/frame
  too, and the bake's wall beyond it (`beyond_write_ms_per_frame`: the issue's "bake
  minus the write of the same npz", here per frame);
- in process: the same bakes through rigc.io.bake.bake of one loaded program, kernels
  warm, the same marginal cost without a process start-up's noise in it, which resolves
  the 100-frame case (in_process_series);
- memory: the same for the issue-22 GLB rig (benchmarks/glb_rig.py, 50k vertices) over
  10,000 frames (its clip holds its last key past frame 479: the work per frame is the
  same);
- vertices: the skinning kernels alone (benchmarks/bench_skin.rig: a grid, 100 joints,
  4 influences) at 10k, 100k and 1M vertices, 40 frames a call: ns per vertex-frame of the
  numpy path's float32 kernel (skin_csr32.BlockedOperator, which LinearSkinner uses from
  16,384 vertices; smaller meshes keep the float64 reference) and of the compiled one.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_bake import SHM, rigc_process
from benchmarks.storage import write_seconds
from benchmarks.timing import best_of

ROOT = Path(__file__).resolve().parent.parent


def big_walk(folder: Path) -> Path:
    text = (ROOT / "specs/walk_cycle.yaml").read_text()
    text = text.replace("ringsPerSegment: 6, sides: 10", "ringsPerSegment: 20, sides: 40")
    path = folder / "big_walk.yaml"
    path.write_text(text.split("\ntests:")[0] + "\n")
    return path


def _marginal_ms(seconds: float, at_base: float, n: int, base: int) -> float:
    """The marginal cost per frame in ms: (t(n) − t(base)) / (n − base)."""
    return (seconds - at_base) / (n - base) * 1e3


def bake_series(spec: Path, counts: list[int], rounds: int, first: int = 0,
                kernels: str = "reference", base: int = 10) -> list[dict]:
    """Per bake length N of `counts` (frames from `first`), all on one path (`kernels`: the
    default would switch paths once a bake is long enough, and the switch's start-up would
    show as a per-frame cost): the marginal cost per frame, (t(N) − t(base)) / (N − base),
    of wall and of CPU seconds (start-up cancels: the issue's definition of a frame's
    cost), the whole process's seconds per frame t(N) / N (start-up included), and the
    peak RSS; best of `rounds` (rounds alternate the lengths)."""
    best = {n: [np.inf, np.inf, 0.0, np.inf] for n in [base] + counts}  # wall, CPU, RSS, user
    out = SHM / f"rigc_bench_scaling_{os.getpid()}.npz"
    rigc_process("bake", spec, "--frames", f"{first}:{first + base - 1}", "-o", out,
                 "--kernels", kernels)  # untimed: the program cache, numba's cache
    out.unlink()
    write = {n: np.inf for n in best}  # the storage alone: the same bytes, no rigc
    for _ in range(rounds):
        for n, row in best.items():
            out.unlink(missing_ok=True)
            wall, cpu, rss, user = rigc_process("bake", spec, "--frames",
                                                f"{first}:{first + n - 1}", "-o", out,
                                                "--kernels", kernels)
            size = out.stat().st_size
            out.unlink()
            row[:] = [min(row[0], wall), min(row[1], cpu), max(row[2], rss), min(row[3], user)]
            write[n] = min(write[n], write_seconds(SHM, size))
    (wall0, cpu0, _, user0) = best[base]

    return [{"frames": n, "kernels": kernels, "seconds": best[n][0], "cpu_seconds": best[n][1],
             "ms_per_frame": _marginal_ms(best[n][0], wall0, n, base),
             "cpu_ms_per_frame": _marginal_ms(best[n][1], cpu0, n, base),
             "user_cpu_ms_per_frame": _marginal_ms(best[n][3], user0, n, base),
             "write_ms_per_frame": _marginal_ms(write[n], write[base], n, base),
             "beyond_write_ms_per_frame": _marginal_ms(best[n][0] - write[n], wall0 - write[base],
                                                       n, base),
             "whole_process_ms_per_frame": best[n][0] / n * 1e3,
             "peak_rss_mib": best[n][2]} for n in counts]


def in_process_series(spec: Path, counts: list[int], rounds: int, first: int = 0,
                      kernels: str = "reference", base: int = 10) -> list[dict]:
    """Per bake length N of `counts`: rigc.io.bake.bake of one loaded program in this
    process, its kernels warm, and the marginal cost per frame (T(N) − T(base)) / (N − base)
    as for the processes, but without a process start-up whose variation (tens of ms)
    buries the ~1-5 ms that 90 more frames cost: the 100-frame case is resolved here. Short
    bakes repeat (3,000 frames' worth a round), best of all runs; wall seconds, and user CPU
    seconds of all this process's threads (a round's mean: getrusage counts in ticks); the
    storage alone for the same bytes, and the wall beyond it."""
    import resource

    from rigc.api import load
    from rigc.io.bake import bake

    program = load(spec)
    fast = kernels == "compiled"
    out = SHM / f"rigc_bench_scaling_inproc_{os.getpid()}.npz"

    def one(n: int) -> tuple[float, float, int]:
        user, start = resource.getrusage(resource.RUSAGE_SELF).ru_utime, time.perf_counter()
        bake(program, np.arange(first, first + float(n)), out, progress=False, fast=fast)
        wall = time.perf_counter() - start
        user = resource.getrusage(resource.RUSAGE_SELF).ru_utime - user
        size = out.stat().st_size
        out.unlink()
        return wall, user, size

    one(base)  # warm: tables, kernels
    best = {n: [np.inf, np.inf, np.inf] for n in [base] + counts}  # wall, user CPU, storage
    for _ in range(rounds):
        for n, row in best.items():
            runs = [one(n) for _ in range(max(1, 3000 // n))]
            storage = write_seconds(SHM, runs[0][2])
            mean_user = sum(u for _, u, _ in runs) / len(runs)  # getrusage ticks: ~1 ms
            row[:] = [min(row[0], *(w for w, _, _ in runs)), min(row[1], mean_user),
                      min(row[2], storage)]
    wall0, user0, storage0 = best[base]

    return [{"frames": n, "kernels": kernels, "seconds": best[n][0],
             "ms_per_frame": _marginal_ms(best[n][0], wall0, n, base),
             "user_cpu_ms_per_frame": _marginal_ms(best[n][1], user0, n, base),
             "write_ms_per_frame": _marginal_ms(best[n][2], storage0, n, base),
             "beyond_write_ms_per_frame": _marginal_ms(best[n][0] - best[n][2], wall0 - storage0,
                                                       n, base)}
            for n in counts]


def flatness(rows: list[dict], key: str, shortest: int) -> float:
    """max / min of `key` over the rows of at least `shortest` frames (1.2 / 0.8 = 1.5 is
    the ±20 % target's widest spread)."""
    values = [r[key] for r in rows if r["frames"] >= shortest] or [0.0]
    return max(values) / max(1e-9, min(values))


def vertex_series(sizes: list[int], frames: int, rounds: int) -> list[dict]:
    from benchmarks.bench_skin import JOINTS, rig
    from rigc.kernels import skin_csr32, skin_fast

    rows = []
    for v in sizes:
        index, weight, points, mats = rig(v, 4, frames)
        blocked = skin_csr32.BlockedOperator(index, weight, JOINTS, points)
        paths = {"numpy": lambda: blocked.skin(mats, np.empty((frames, v, 3), np.float32))}
        if skin_fast.numba_available():
            compiled = skin_fast.LinearSkinner(index, weight, points, JOINTS, dtype=None,
                                               fast=True)
            compiled.skin(mats[:8])  # tables, kernels
            paths["compiled"] = lambda: compiled.skin(mats)
        best, _ = best_of(paths, rounds)
        rows.append({"vertices": v, "frames": frames}
                    | {f"{n}_ns_per_vertex_frame": best[n] / (v * frames) * 1e9 for n in best})
    return rows


def run(quick: bool = False) -> dict:
    from benchmarks.bench_bake import make_rig
    from rigc.kernels.skin_fast import numba_available

    rounds = 1 if quick else 3
    load_before = list(os.getloadavg())
    with tempfile.TemporaryDirectory() as tmp:
        walk = big_walk(Path(tmp))
        counts = [100, 1_000] if quick else [100, 1_000, 10_000, 100_000]
        paths = ("reference", "compiled")[:2 if numba_available() else 1]
        frames = {k: bake_series(walk, counts, rounds, first=1, kernels=k) for k in paths}
        in_process = {k: in_process_series(walk, counts, rounds, first=1, kernels=k)
                      for k in paths}
        rig, _ = make_rig(Path(tmp), 5_000 if quick else 50_000, 480)
        memory = bake_series(rig, [200 if quick else 10_000], 1)
    sizes = [10_000, 30_000] if quick else [10_000, 100_000, 1_000_000]
    vertices = vertex_series(sizes, 16 if quick else 40, rounds + 1)
    spread = {f"flatness_{k}_{key}_from_{n}": flatness(rows, key, n)
              for k, rows in frames.items() for key in ("ms_per_frame", "cpu_ms_per_frame", "user_cpu_ms_per_frame",
                          "beyond_write_ms_per_frame")
              for n in (counts[0], 1_000)}
    spread |= {f"flatness_in_process_{k}_{key}": flatness(rows, key, counts[0])
               for k, rows in in_process.items()
               for key in ("ms_per_frame", "user_cpu_ms_per_frame", "beyond_write_ms_per_frame")}
    return {"frames": frames, "in_process": in_process, "memory_50k": memory,
            "vertices": vertices} | spread | {
        "loadavg_before": load_before, "loadavg_after": list(os.getloadavg())}


def main() -> None:
    print(json.dumps(run("--quick" in sys.argv), indent=1, default=float))


if __name__ == "__main__":
    main()
