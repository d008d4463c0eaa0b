"""Jiggle throughput and cache size: a 50,000-vertex jiggle region (a capped
capsule, every vertex weighted, volume preserved, displacement limited) over
1,000 frames with 2 substeps, simulated through the compiled program and its
simulation cache (memory + disk), on the kernel path a bake of that length
takes (rigc.io.bake.kernel_choice: the compiled rigc.kernels.flesh_jit when numba
is installed, else the numpy reference; `--reference` forces the reference).
Targets: >= 150 simulated frames/s (issue 22); the cache under 1 GiB in memory
and on disk.

frames_per_s counts the whole simulation (upstream skinning on the frame
grid, the kernel, float32 storage, disk checkpoints) in wall-clock time;
kernel_frames_per_s the jiggle kernel alone; *_cpu_* the same in process CPU
time (all threads': for the single-threaded numpy reference, on a machine busy
with other work, that is what an idle machine's wall clock would show).
threads: the compiled kernel's threads (numba's; `--threads N` sets them, the
result's bits do not depend on it).

Run: python -m benchmarks.bench_flesh [--quick] [--reference] [--threads N]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.timing import timed_method

SPEC = """\
rigc: 1
name: bench_flesh
fps: 24
frames: "1:{last}"
joints:
  - {{name: root, translate: [0, 100, 0]}}
  - {{name: tip, parent: root, translate: [40, 0, 0]}}
meshes:
  - name: body
    capsule: {{radius: 10, length: 40, axis: x, center: [20, 100, 0], rings: {rings}, sides: 200}}
deformers:
  - {{type: skinCluster, mesh: body, influences: [root]}}
  - {{type: jiggle, name: flesh, mesh: body, stiffness: 600, damping: 10,
     maxDisplacement: 2.0, substeps: 2}}
animation:
  root.translateY: {{keys: [[1, 100], [4, 96], [7, 101], [10, 98], [13, 100]], infinity: cycle}}
  root.rotateZ: {{keys: [[1, 0], [13, 10], [25, 0]], infinity: cycle}}
"""


def run(quick: bool = False, reference: bool = False, threads: int | None = None) -> dict:
    from rigc.api import load
    from rigc.io.bake import kernel_choice, kernel_name
    from rigc.nodes.jiggle import JiggleOp

    frames = 200 if quick else 1_000
    rings = 246  # 253 rings of 200 vertices + 2 poles = 50,602 vertices
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench_flesh.yaml"
        spec.write_text(SPEC.format(last=frames, rings=rings))
        old = os.environ.get("RIGC_CACHE_DIR")
        os.environ["RIGC_CACHE_DIR"] = str(Path(tmp) / "cache")
        try:
            program = load(spec)
            fast = False if reference else kernel_choice(program, frames)
            if fast:  # flesh_jit first: it sets the threads' wait policy before they start
                import numba

                import rigc.kernels.flesh_jit  # noqa: F401

                if threads is not None:
                    numba.set_num_threads(threads)
                threads = numba.get_num_threads()
            op = next(o for o in program.ops if isinstance(o, JiggleOp))
            with timed_method(JiggleOp, "step") as (kernel_s, kernel_cpu):
                start, cpu = time.perf_counter(), time.process_time()
                result = program.evaluate([float(frames)], fast=fast)
                total, total_cpu = time.perf_counter() - start, time.process_time() - cpu
            cache = next(iter(op.state().caches.values()))  # the op's one override set
            memory = sum(a.nbytes for c in cache.chunks for a in c.values())
            memory += sum(np.asarray(a).nbytes for a in (cache.state or {}).values())
            disk = sum(f.stat().st_size for f in (Path(tmp) / "cache").rglob("*") if f.is_file())
        finally:
            if old is None:
                os.environ.pop("RIGC_CACHE_DIR", None)
            else:
                os.environ["RIGC_CACHE_DIR"] = old
    assert np.isfinite(result.meshes["body"]).all()
    return {
        "kernels": kernel_name(fast),
        "threads": threads if fast else 1,
        "vertices": len(op.region),
        "frames": frames,
        "substeps": op.substeps,
        "simulate_s": total,
        "frames_per_s": frames / total,
        "frames_per_cpu_s": frames / total_cpu,
        "kernel_frames_per_s": frames / sum(kernel_s),
        "kernel_frames_per_cpu_s": frames / sum(kernel_cpu),
        "cache_memory_MiB": memory / 2**20,
        "cache_disk_MiB": disk / 2**20,
    }


def main() -> None:
    threads = int(sys.argv[sys.argv.index("--threads") + 1]) if "--threads" in sys.argv else None
    for key, value in run(quick="--quick" in sys.argv, reference="--reference" in sys.argv,
                          threads=threads).items():
        print(f"{key:24s} {value:,.4g}" if isinstance(value, float) else f"{key:24s} {value}")


if __name__ == "__main__":
    main()
