"""How a bake scales: with its length, with the mesh's size, and in memory.

`python -m benchmarks.bench_scaling [--quick]`. Targets (issue 22): the cost per frame
stays flat (±20 %) from 100 to 100,000 frames; it is linear in vertices from 10k to 1M;
the peak memory of a 10,000-frame bake of 50k vertices and of a 100,000-frame bake of
~2k vertices stays below 1 GiB. Measurements, never assertions.

- frames: `rigc bake --kernels reference` processes (one path throughout: the default
  switches to the compiled kernels past ~21,000 frames of this mesh) of
  specs/walk_cycle.yaml with 1,640-vertex legs (3,280 vertices; tests/test_farm_identical.py's
  big walk) over N frames, output to /dev/shm; ms/frame = (t(N) − t(10 frames)) / (N − 10), best of the rounds; peak RSS
  of each process (os.wait4's ru_maxrss);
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
from pathlib import Path

import numpy as np

from benchmarks.bench_bake import SHM, rigc_process
from benchmarks.timing import best_of

ROOT = Path(__file__).resolve().parent.parent


def big_walk(folder: Path) -> Path:
    text = (ROOT / "specs/walk_cycle.yaml").read_text()
    text = text.replace("ringsPerSegment: 6, sides: 10", "ringsPerSegment: 20, sides: 40")
    path = folder / "big_walk.yaml"
    path.write_text(text.split("\ntests:")[0] + "\n")
    return path


def bake_series(spec: Path, counts: list[int], rounds: int, first: int = 0,
                kernels: str = "reference") -> list[dict]:
    """ms/frame and peak RSS of bakes of `counts` frames (from `first`), against 10 frames,
    all on one path (`kernels`: the default would switch to the compiled kernels once a bake
    is long enough, which is not what a flatness test measures)."""
    best = {n: (np.inf, 0.0) for n in [10] + counts}
    out = SHM / f"rigc_bench_scaling_{os.getpid()}.npz"
    for _ in range(rounds):
        for n in best:
            out.unlink(missing_ok=True)
            wall, _, rss = rigc_process("bake", spec, "--frames", f"{first}:{first + n - 1}",
                                     "-o", out, "--kernels", kernels)
            out.unlink()
            best[n] = (min(best[n][0], wall), max(best[n][1], rss))
    return [{"frames": n, "seconds": best[n][0],
             "ms_per_frame": (best[n][0] - best[10][0]) / (n - 10) * 1e3,
             "peak_rss_mib": best[n][1]} for n in counts]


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

    rounds = 1 if quick else 2
    load_before = list(os.getloadavg())
    with tempfile.TemporaryDirectory() as tmp:
        walk = big_walk(Path(tmp))
        counts = [100, 1_000] if quick else [100, 1_000, 10_000, 100_000]
        frames = bake_series(walk, counts, rounds, first=1)
        rig, _ = make_rig(Path(tmp), 5_000 if quick else 50_000, 480)
        memory = bake_series(rig, [200 if quick else 10_000], 1)
    sizes = [10_000, 30_000] if quick else [10_000, 100_000, 1_000_000]
    vertices = vertex_series(sizes, 16 if quick else 40, rounds + 1)
    per_frame = [r["ms_per_frame"] for r in frames if r["frames"] >= 1_000] or [0.0]
    return {"frames": frames, "memory_50k": memory, "vertices": vertices,
            "flatness_max_over_min_from_1000": max(per_frame) / max(1e-9, min(per_frame)),
            "loadavg_before": load_before, "loadavg_after": list(os.getloadavg())}


def main() -> None:
    print(json.dumps(run("--quick" in sys.argv), indent=1, default=float))


if __name__ == "__main__":
    main()
