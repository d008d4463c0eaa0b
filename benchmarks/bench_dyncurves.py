"""Dynamic-curves throughput (issue 21). Targets: 1,000 strands x 16 points with 4
substeps at >= 200 frames/s; an 8-joint driven tail at >= 2,000 frames/s.

Cases, each simulated through the compiled program and its simulation cache
(memory + disk), frames on the simulation grid:
* strands: 1,000 strands of 15 segments grown on a skinned grid, a sphere
  collider, bending on, 4 substeps and 2 iterations. Segments are 8 cm: the
  stability bound (rigc.kernels.strands.StrandKernel.stable_substeps) keeps 4
  substeps down to 6.8 cm segments at 980 cm/s^2; 1 cm hair segments need 10;
* strands_1cm: the same with 12 cm strands (the bound takes 10 substeps);
* tail: an 8-joint chain driven by its curve (FK in, rotate channels out).

frames_per_s counts the whole simulation (upstream evaluation on the frame
grid, the solver, float32 storage, disk checkpoints) in wall-clock time;
kernel_frames_per_s the solver's step alone; *_cpu_* the same in process CPU
time. solver: "numba" (rigc[fast]) or "numpy" (the reference, RIGC_FAST=0).
loadavg: /proc/loadavg's 1-minute figure when the case started (the machine is
shared: CPU figures say what an idle machine's wall clock would show, for one
thread; the numba solver uses both cores when they are free).

Run: python -m benchmarks.bench_dyncurves [--quick]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.timing import timed_method

STRANDS = """\
rigc: 1
name: bench_strands
fps: 24
frames: "1:{last}"
joints:
  - {{name: head, translate: [0, 150, 0]}}
meshes:
  - {{name: scalp, grid: {{size: [40, 40], divisions: [20, 20], center: [0, 160, 0]}}}}
deformers:
  - {{type: skinCluster, mesh: scalp, influences: [head]}}
dynamicCurves:
  - name: hair
    on: {{mesh: scalp, count: 1000, length: {length}, segments: 15, seed: 2}}
    stiffness: 50
    damping: 1
    substeps: 4
    iterations: 2
    colliders: [{{sphere: {{node: head, radius: 12, offset: [0, -5, 0]}}}}]
animation:
  head.rotateY: {{keys: [[1, 0], [12, 40], [24, -40], [36, 0]], infinity: cycle}}
  head.translateY: {{keys: [[1, 150], [6, 154], [12, 150]], infinity: cycle}}
"""

TAIL = """\
rigc: 1
name: bench_tail
fps: 24
frames: "1:{last}"
joints:
  - {{name: hips, translate: [0, 60, 0]}}
  - {{name: tail_1, parent: hips, translate: [0, 0, -8], jointOrient: [0, 90, 0]}}
  - {{name: tail_2, parent: tail_1, translate: [6, 0, 0]}}
  - {{name: tail_3, parent: tail_2, translate: [6, 0, 0]}}
  - {{name: tail_4, parent: tail_3, translate: [6, 0, 0]}}
  - {{name: tail_5, parent: tail_4, translate: [6, 0, 0]}}
  - {{name: tail_6, parent: tail_5, translate: [6, 0, 0]}}
  - {{name: tail_7, parent: tail_6, translate: [6, 0, 0]}}
  - {{name: tail_8, parent: tail_7, translate: [6, 0, 0]}}
dynamicCurves:
  - name: tail_dyn
    chain: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    drive: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    stiffness: 400
    damping: 2
animation:
  hips.rotateY: {{keys: [[1, 0], [12, 40], [24, -40], [36, 0]], infinity: cycle}}
  hips.translateY: {{keys: [[1, 60], [4, 57], [7, 61], [10, 58], [13, 60]], infinity: cycle}}
"""


def _case(text: str, frames: int) -> dict:
    from rigc.api import load
    from rigc.kernels import strands_fast
    from rigc.ops.dynamic_curves import DynamicCurvesOp

    load_1min = float(Path("/proc/loadavg").read_text().split()[0]) \
        if Path("/proc/loadavg").exists() else float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench.yaml"
        spec.write_text(text)
        old = os.environ.get("RIGC_CACHE_DIR")
        os.environ["RIGC_CACHE_DIR"] = ""  # the warm-up leaves nothing on disk
        try:
            program = load(spec)
            op = next(o for o in program.ops if isinstance(o, DynamicCurvesOp))
            op.prepare()  # a fresh runtime state: no simulated frames in memory
            program.evaluate([2.0])  # loads (or compiles) the solver: not part of the rate
            op.prepare()  # a fresh runtime state: no simulated frames in memory
            os.environ["RIGC_CACHE_DIR"] = str(Path(tmp) / "cache")
            with timed_method(DynamicCurvesOp, "step") as (kernel_s, kernel_cpu):
                start, cpu = time.perf_counter(), time.process_time()
                result = program.evaluate([float(frames)])
                total, total_cpu = time.perf_counter() - start, time.process_time() - cpu
            used = int(op._kernel().per_frame(
                np.array([[0.0, -980.0, 0.0, 0.0, 0.0, 0.0, 0.0, op.substeps, 2.0]]),
                1.0 / 24.0)[5][0])
            op.prepare()  # a fresh runtime state: no simulated frames in memory
        finally:
            if old is None:
                os.environ.pop("RIGC_CACHE_DIR", None)
            else:
                os.environ["RIGC_CACHE_DIR"] = old
    assert all(np.isfinite(m).all() for m in result.meshes.values())
    strands, points = op.rest_points.shape[:2]
    return {
        "strands": int(strands), "points": int(points), "substeps_used": used,
        "solver": "numba" if strands_fast.wanted() else "numpy", "frames": frames,
        "loadavg": load_1min, "simulate_s": total, "frames_per_s": frames / total,
        "frames_per_cpu_s": frames / total_cpu,
        "kernel_frames_per_s": frames / sum(kernel_s),
        "kernel_frames_per_cpu_s": frames / sum(kernel_cpu),
    }


def run(quick: bool = False) -> dict:
    strand_frames = 48 if quick else 500
    tail_frames = 200 if quick else 5_000
    return {
        "strands": _case(STRANDS.format(last=strand_frames, length=120), strand_frames),
        "strands_1cm": _case(STRANDS.format(last=strand_frames, length=15), strand_frames),
        "tail": _case(TAIL.format(last=tail_frames), tail_frames),
    }


def main() -> None:
    for case, values in run(quick="--quick" in sys.argv).items():
        print(f"== {case}")
        for key, value in values.items():
            print(f"  {key:24s} {value:,.4g}" if isinstance(value, float) else
                  f"  {key:24s} {value}")


if __name__ == "__main__":
    main()
