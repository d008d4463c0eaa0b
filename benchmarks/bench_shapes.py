"""Blend-shape throughput: 50 sparse targets (10% of the vertices each) and 20
correctives (10% each, inverted through a 10-joint skin cluster at build time) on a
50,000-vertex mesh, over 1,000 frames evaluated in bake-sized chunks. Every target
weight is animated; the correctives are driven on by driven keys on the joints.

Reports frames/s of the two shape deformers (blendShape + corrective ops: the
target is >= 200), of the skin cluster under them (per-frame bind-space points) and
of the whole rig, plus the build time (including the 20 inversions).

Run: python -m benchmarks.bench_shapes [--quick]
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from rigc.api import load
from rigc.kernels import skin_fast
from rigc.evaluate.ops import EvalContext
from rigc.io.bake import chunk_size

TARGETS, CORRECTIVES, JOINTS = 50, 20, 10


def _spec(folder: Path, divisions: tuple[int, int], frames: int) -> Path:
    """Write the rig and its delta files; returns the spec path."""
    rng = np.random.default_rng(0)
    vertices = (divisions[0] + 1) * (divisions[1] + 1)
    per = vertices // 10
    lines = ["rigc: 1", "name: bench_shapes", f'frames: "1:{frames}"', "joints:"]
    lines += [f"  - {{name: j{i}{', parent: j%d' % (i - 1) if i else ''}, translate: "
              f"[{0 if i == 0 else 10}, 0, 0]}}" for i in range(JOINTS)]
    lines += ["meshes:", f"  - {{name: m, grid: {{size: [100, 80], divisions: {list(divisions)}, "
              "center: [50, 0, 0]}}", "deformers:", "  - type: blendShape", "    name: bs",
              "    mesh: m", "    targets:"]
    for t in range(TARGETS):
        np.savez(folder / f"t{t}.npz", index=np.sort(rng.choice(vertices, per, replace=False)),
                 delta=rng.normal(size=(per, 3)))
        lines.append(f"      - {{name: t{t}, deltas: {{file: t{t}.npz}}}}")
    lines += ["  - type: corrective", "    name: cr", "    mesh: m", "    targets:"]
    for c in range(CORRECTIVES):
        np.savez(folder / f"c{c}.npz", index=np.sort(rng.choice(vertices, per, replace=False)),
                 delta=rng.normal(size=(per, 3)))
        angle = 60 if c % 2 == 0 else -60
        lines.append(f"      - {{name: c{c}, pose: {{j{c // 2}.rotateZ: {angle}}}, "
                     f"offsets: {{file: c{c}.npz}}}}")
    lines += ["  - {type: skinCluster, mesh: m, influences: "
              f"[{', '.join(f'j{i}' for i in range(JOINTS))}]}}"]
    lines.append("drivenKeys:")
    for c in range(CORRECTIVES):
        angle = 60 if c % 2 == 0 else -60
        lines.append(f"  - {{driven: cr.c{c}, curves: [{{driver: j{c // 2}.rotateZ, "
                     f"keys: [[0, 0], [{angle}, 1]], tangents: linear}}]}}")
    lines.append("animation:")
    for t in range(TARGETS):
        lines.append(f"  bs.t{t}: {{keys: [[1, 0], [{10 + t}, 1], [{40 + 2 * t}, 0]], "
                     "infinity: cycle}")
    for i in range(JOINTS):
        lines.append(f"  j{i}.rotateZ: {{keys: [[1, 0], [{20 + i}, 60], [{60 + i}, -60], "
                     f"[{100 + i}, 0]], infinity: cycle}}")
    path = folder / "bench_shapes.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _timed(program, frames: np.ndarray, wall: dict, cpu: dict, fast: bool) -> None:
    """One evaluation pass over the ops (as Program.evaluate), timing each op kind;
    `fast`: the compiled kernels (the caller has checked that numba is installed)."""
    ctx = EvalContext(frames=frames, fps=program.fps, fast=fast)
    env: dict = {}
    for op in program.ops:
        start, start_cpu = time.perf_counter(), time.process_time()
        op.run(env, ctx)
        wall[op.OPCODE] += time.perf_counter() - start
        cpu[op.OPCODE] += time.process_time() - start_cpu


def run(quick: bool = False) -> dict:
    """Frames/s by wall clock and by this process's CPU time (steadier on a busy machine)."""
    divisions = (99, 99) if quick else (249, 199)  # 10,000 or 50,000 vertices
    count = 100 if quick else 1000
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        program = load(_spec(Path(tmp), divisions, count))
        build = time.perf_counter() - start
    frames = np.arange(1.0, count + 1)
    chunk = chunk_size(program)
    result = {"vertices": program.meshes[0].vertex_count, "frames": count, "chunk": chunk,
              "targets": TARGETS, "correctives": CORRECTIVES, "build_s": round(build, 2),
              "correctives_stored_vertices":
                  sum(program.summary["correctives"]["cr"]["targets"].values()),
              "target_frames_per_s": 200}
    for label, fast in (("", False), ("compiled_", True)):  # reference, then what bakes use
        if fast and not skin_fast.numba_available():
            continue
        wall: dict = defaultdict(float)
        cpu: dict = defaultdict(float)
        _timed(program, frames[:chunk], defaultdict(float), defaultdict(float), fast)  # warm
        for a in range(0, count, chunk):
            _timed(program, frames[a:a + chunk], wall, cpu, fast)
        result.update({
            f"{label}shapes_frames_per_s": round(count / wall["blendShape"], 1),
            f"{label}shapes_frames_per_cpu_s": round(count / cpu["blendShape"], 1),
            f"{label}skin_frames_per_s": round(count / wall["skinCluster"], 1),
            f"{label}skin_frames_per_cpu_s": round(count / cpu["skinCluster"], 1),
            f"{label}rig_frames_per_s": round(count / sum(wall.values()), 1),
            f"{label}rig_frames_per_cpu_s": round(count / sum(cpu.values()), 1)})
    return result


def main() -> None:
    result = run(quick="--quick" in sys.argv[1:])
    for key, value in result.items():
        print(f"{key}: {value}")


if __name__ == "__main__":
    main()
