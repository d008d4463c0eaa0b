"""Farm bakes (issue 23): is parallel faster than one process?

`python -m benchmarks farm` (or `python -m benchmarks.bench_farm [--quick]`).

The stateless rig of the issue: a 100-joint chain, a 49,550-vertex tube skinned to all
of it, every joint keyed; 2,000 frames, `--chunk 250`, output to /dev/shm (tmpfs, so
the disk is not what is measured). Each case is the real command (`python -m rigc.cli
bake ... -q`) in a subprocess, so process start-up, imports and the workers' spawning
count, as a user sees them. Cases, in turn each round (a shared machine's load then hits
them alike), best and median of the rounds:

* single: one process, the compiled kernels on both cores;
* workers2 / dask2: `--workers 2` / `--dask-local 2` (each worker pinned to one core);
* single_1t / workers1_1t: one process / `--workers 1` (which is this process alone:
  the coordinator is worker 0), the whole command held to one core (sched_setaffinity
  before exec; the kernels size their threads by it): one thread per process. workers2
  (two processes of one kernel thread each) against workers1_1t is the scaling a farm of
  single-core slots sees;
* creature / creature_workers2: specs/creature.yaml over 600 frames (its jiggle: one
  simulating task, then the spans in parallel from the checkpoints), its simulation cache
  emptied before each run (the program cache kept).

* write_1p / write_2p_one_file / write_2p_two_files: the output's bytes written with no
  rigc (benchmarks/storage.py) by one process, by two processes into one file (as
  `--workers 2` writes), by two into a file each: what the storage itself allows two
  processes (tmpfs fills one file's pages one writer at a time).

Targets: workers2 and dask2 no slower than single; workers1_1t / workers2 >= 1.7;
creature_workers2 no slower than creature. `cpu_s` is the user+system time of the
command and all its children (what the machine paid); `loadavg` the 1-minute load when
each round started (other engineers' work shares the 2 cores: a loaded machine stretches
wall times, ratios within a round stay comparable).
"""

from __future__ import annotations

import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.storage import write_seconds

ROOT = Path(__file__).resolve().parent.parent
JOINTS = 100
# the storage's own scaling, in the same rounds (benchmarks/storage.py): the output's bytes
# written by (processes, into one file?) with no rigc at all
STORAGE = {"write_1p": (1, True), "write_2p_one_file": (2, True),
           "write_2p_two_files": (2, False)}


def stateless_spec(folder: Path, frames: int, rings: int = 10, sides: int = 50) -> Path:
    """The issue's rig: JOINTS joints in a chain, one tube along all of them (99 segments
    x rings x sides vertices: 49,550 by default), skinned to every joint, each keyed."""
    names = [f"j{i}" for i in range(JOINTS)]
    lines = ["rigc: 1", "name: farm_bench", "units: cm", "fps: 24", f'frames: "1:{frames}"',
             "joints:", "  - {name: j0, translate: [0, 0, 0]}"]
    lines += [f"  - {{name: j{i}, parent: j{i - 1}, translate: [2, 0, 0]}}"
              for i in range(1, JOINTS)]
    lines += ["meshes:", "  - name: body",
              f"    tube: {{along: [{', '.join(names)}], radius: [{', '.join(['3'] * JOINTS)}],"
              f" ringsPerSegment: {rings}, sides: {sides}}}",
              "deformers:",
              f"  - {{type: skinCluster, mesh: body, influences: [{', '.join(names)}]}}",
              "animation:"]
    lines += [f"  j{i}.rotateZ: {{keys: [[1, 0], [{20 + i % 7}, {5 + i % 11}], [48, 0]], "
              "infinity: cycle}" for i in range(1, JOINTS)]
    path = folder / "farm_bench.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _one_core():
    """preexec_fn: the command (and every process it starts) on this process's first core."""
    first = min(os.sched_getaffinity(0))
    return lambda: os.sched_setaffinity(0, {first})


def _timed(argv: list[str], env: dict, one_core: bool = False) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the command and its children)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, preexec_fn=_one_core() if one_core else None)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _bake(spec: Path, frames: str, chunk: int, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "rigc.cli", "bake", str(spec), "--frames", frames,
            "--chunk", str(chunk), "-q", "-o", str(out), *extra]


def run(quick: bool = False) -> dict:
    rounds = 1 if quick else 3
    frames, chunk = (200, 50) if quick else (2000, 250)
    scratch = Path("/dev/shm") if Path("/dev/shm").is_dir() else Path(tempfile.gettempdir())
    work = Path(tempfile.mkdtemp(prefix="rigc-bench-farm-", dir=scratch))
    cache = Path(tempfile.mkdtemp(prefix="rigc-bench-farm-cache-"))
    env = dict(os.environ, RIGC_CACHE_DIR=str(cache))
    env.pop("RIGC_FAST", None)
    try:
        rings, sides = (4, 25) if quick else (10, 50)
        spec = stateless_spec(work, frames, rings, sides)
        creature = ROOT / "specs/creature.yaml"
        last = 120 if quick else 600
        out = work / "out.npz"
        kernels = ("--kernels", "compiled") if _have_numba() else ()
        cases = {
            "single": (_bake(spec, f"1:{frames}", chunk, out, *kernels), False),
            "workers2": (_bake(spec, f"1:{frames}", chunk, out, "--workers", "2", *kernels),
                         False),
            "dask2": (_bake(spec, f"1:{frames}", chunk, out, "--dask-local", "2", *kernels),
                      False),
            "single_1t": (_bake(spec, f"1:{frames}", chunk, out, *kernels), True),
            "workers1_1t": (_bake(spec, f"1:{frames}", chunk, out, "--workers", "1",
                                  *kernels), True),
            "creature": (_bake(creature, f"1:{last}", 100, out), False),
            "creature_workers2": (_bake(creature, f"1:{last}", 100, out, "--workers", "2"),
                                  False),
        }
        if not _have_dask():
            del cases["dask2"]
        for argv in (_bake(spec, "1:2", chunk, work / "warm.npz", *kernels),
                     _bake(creature, "1:2", 100, work / "warm.npz")):  # program + numba caches
            subprocess.run(argv, cwd=ROOT, env=env, check=True, capture_output=True)
        subprocess.run(cases["single"][0], cwd=ROOT, env=env, check=True, capture_output=True)
        output_bytes = out.stat().st_size
        out.unlink()
        times = {name: [] for name in cases} | {name: [] for name in STORAGE}
        loads = []
        for _ in range(rounds):
            loads.append(os.getloadavg()[0])
            for name, (argv, one_core) in cases.items():
                shutil.rmtree(cache / "sim", ignore_errors=True)
                times[name].append(_timed(argv, env, one_core))
                out.unlink(missing_ok=True)
            for name, (processes, one_file) in STORAGE.items():
                times[name].append((write_seconds(work, output_bytes, processes, one_file), 0.0))
        result = {"machine": _machine(), "frames": frames, "chunk": chunk,
                  "vertices": ((JOINTS - 1) * rings + 1) * sides, "output_bytes": output_bytes,
                  "loadavg": loads, "cases": {}}
        for name, samples in times.items():
            walls = [w for w, _ in samples]
            result["cases"][name] = {"best_s": min(walls), "median_s": statistics.median(walls),
                                     "cpu_s": min(c for _, c in samples), "walls": walls}
        result["ratios"] = _ratios(times)
        return result
    finally:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(cache, ignore_errors=True)


def _ratios(times: dict) -> dict:
    """Each target's ratio two ways: the median over rounds of the ratio within a round (same
    load), and best over best. > 1 means the first is slower."""
    def ratio(a: str, b: str) -> dict | None:
        if a not in times or b not in times:
            return None
        walls_a, walls_b = [x[0] for x in times[a]], [y[0] for y in times[b]]
        return {"median_per_round": statistics.median(x / y for x, y in zip(walls_a, walls_b)),
                "best": min(walls_a) / min(walls_b)}

    return {"workers2_over_single (target <= 1)": ratio("workers2", "single"),
            "dask2_over_single (target <= 1)": ratio("dask2", "single"),
            "workers1_1t_over_workers2 (target >= 1.7)": ratio("workers1_1t", "workers2"),
            "single_1t_over_workers2": ratio("single_1t", "workers2"),
            "creature_workers2_over_creature (target <= 1)":
                ratio("creature_workers2", "creature"),
            "storage: write_1p_over_write_2p_one_file": ratio("write_1p", "write_2p_one_file"),
            "storage: write_1p_over_write_2p_two_files": ratio("write_1p", "write_2p_two_files")}


def _have_numba() -> bool:
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def _have_dask() -> bool:
    import importlib.util

    return importlib.util.find_spec("distributed") is not None


def _machine() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model or platform.processor(), "cores": len(os.sched_getaffinity(0)),
            "python": platform.python_version()}


def main() -> None:
    import json

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1, default=float))


if __name__ == "__main__":
    main()
