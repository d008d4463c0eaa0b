"""Core throughput: skinning, shipped specs, compile time, pose latency, long bakes.

Every case carries its own baseline: a naive evaluator (one frame at a time,
a plain loop over frames and ops) measured in the same process, reported as
`speedup` = naive time / batched time. Rigs are generated procedurally and
deterministically (seeded); nothing large lives in the repository.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _skin_spec(vertices: int, joints: int, influences: int, method: str, frames: int) -> str:
    """A fan of `joints` joints over a grid of about `vertices` vertices, all animated."""
    side = max(2, int(round(np.sqrt(vertices))) - 1)
    lines = ["rigc: 1", "name: bench_skin", f"frames: \"1:{frames}\"", "joints:"]
    rng = np.random.default_rng(7)
    for j in range(joints):
        x, z = rng.uniform(-50, 50, size=2)
        lines.append(f"  - {{name: j{j}, translate: [{x:.3f}, 0, {z:.3f}]}}")
    lines += ["meshes:", f"  - {{name: skin, grid: {{size: [100, 100], divisions: [{side}, {side}]}}}}",
              "deformers:", f"  - {{type: skinCluster, mesh: skin, method: {method}, "
              f"maxInfluences: {influences}, influences: [{', '.join(f'j{j}' for j in range(joints))}]}}",
              "animation:"]
    for j in range(joints):
        lines.append(f"  j{j}.rotateY: {{keys: [[1, 0], [{frames}, {rng.uniform(-90, 90):.2f}]]}}")
        lines.append(f"  j{j}.translateY: {{keys: [[1, 0], [{frames // 2}, 3], [{frames}, 0]]}}")
    return "\n".join(lines) + "\n"


def _load(text: str, folder: Path, name: str):
    from rigc.api import load

    path = folder / f"{name}.yaml"
    path.write_text(text)
    return load(path), path


def _evaluate_like_a_bake(program, frames: np.ndarray, chunk: int, fast=None) -> None:
    """What a bake evaluates, without writing: the rig part in passes of
    rig_chunk_size frames, meshes in sub-chunks of `chunk` (`fast`: Program.evaluate's)."""
    from rigc.io.bake import rig_chunk_size

    big = max(chunk, rig_chunk_size(program))
    for i in range(0, len(frames), big):
        for _ in program.evaluate_chunks(frames[i:i + big], mesh_chunk=chunk, fast=fast):
            pass


def _time_batched(program, frames: np.ndarray, chunk: int, fast=None) -> tuple[float, int]:
    """Wall time of a chunked evaluation, then (separately: tracemalloc slows numpy
    allocation several-fold) the peak memory of one pass."""
    t = time.perf_counter()
    _evaluate_like_a_bake(program, frames, chunk, fast)
    elapsed = time.perf_counter() - t
    tracemalloc.start()
    _evaluate_like_a_bake(program, frames[:chunk], chunk, fast)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return elapsed, peak


def _time_naive(program, frames: np.ndarray, fast=None) -> float:
    """The baseline: one frame at a time through every op."""
    t = time.perf_counter()
    for f in frames:
        program.evaluate([f], fast=fast)
    return time.perf_counter() - t


def _case(name: str, program, frames: np.ndarray, naive_frames: int = 20, fast=None) -> dict:
    """`fast`: the compiled skinning kernels option of every evaluation (Program.evaluate)."""
    from rigc.io.bake import chunk_size

    program.evaluate(frames[:2], fast=fast)  # warm caches (sparse operators, compiled curves)
    elapsed, peak = _time_batched(program, frames, chunk_size(program, fast), fast)
    naive = _time_naive(program, frames[:naive_frames], fast) / naive_frames * len(frames)
    verts = sum(m.vertex_count for m in program.meshes)
    return {"case": name, "frames": int(len(frames)), "vertices": verts,
            "frames_per_s": len(frames) / elapsed, "ms_per_frame": elapsed / len(frames) * 1e3,
            "mverts_per_s": verts * len(frames) / elapsed / 1e6,
            "peak_mb": peak / 2**20, "speedup": naive / elapsed}


def skinning_cases(quick: bool, folder: Path) -> list[dict]:
    out = []
    sizes = [2_000] if quick else [10_000, 50_000, 200_000]
    frames = 20 if quick else 200
    for vertices in sizes:
        for influences in (4, 8):
            for method in ("linear", "dualQuaternion"):
                if quick and (influences == 8 or method != "linear"):
                    continue
                program, _ = _load(_skin_spec(vertices, 10 if quick else 100, influences, method,
                                              frames), folder, "skin")
                out.append(_case(f"skin {method} {vertices // 1000}k x{influences}", program,
                                 np.arange(1, frames + 1, dtype=float), naive_frames=5))
                if not quick:  # what a bake uses: the compiled kernels, as bakes choose them
                    out.append(_compiled(f"skin {method} {vertices // 1000}k x{influences}, "
                                         "compiled kernels", program, frames))
    return out


def _compiled(name: str, program, frames: int) -> dict:
    return _case(name, program, np.arange(1, frames + 1, dtype=float), naive_frames=5, fast=True)


def spec_cases(quick: bool) -> list[dict]:
    from rigc.api import load

    frames = np.arange(1, (50 if quick else 1000) + 1, dtype=float)
    return [_case(f"spec {p.stem}", load(p), frames, naive_frames=10)
            for p in sorted((ROOT / "specs").glob("*.yaml"))]


def compile_case(quick: bool, folder: Path) -> dict:
    from rigc.compile.compiler import compile_file
    from rigc.spec.loader import load_yaml_file

    count = 500 if quick else 10_000
    lines = ["rigc: 1", "name: big", "joints:", "  - {name: j0}"]
    lines += [f"  - {{name: j{i}, parent: j{(i - 1) // 2}, translate: [1, 0, 0], rotate: [0, 0, 1]}}"
              for i in range(1, count)]
    path = folder / "big.yaml"
    path.write_text("\n".join(lines) + "\n")
    t = time.perf_counter()
    load_yaml_file(path)
    parse = time.perf_counter() - t
    t = time.perf_counter()
    compile_file(path)
    total = time.perf_counter() - t
    return {"case": f"compile {count} nodes", "yaml_parse_s": parse, "compile_total_s": total}


def pose_latency_case(folder: Path) -> dict:
    """Process start to file written: from a compiled program, from the spec the first
    time (compiling), and from the spec again (the program cache); best of 3."""
    subprocess.run([sys.executable, "-m", "rigc.cli", "build", str(ROOT / "specs/arm_fk.yaml"),
                    "-o", str(folder)], check=True, capture_output=True)
    env = dict(os.environ, RIGC_CACHE_DIR=str(folder / "cache"))
    command = ["rigc"] if _has_script() else [sys.executable, "-m", "rigc.cli"]

    def pose(src: Path) -> float:
        t = time.perf_counter()
        subprocess.run([*command, "pose", str(src), "--frame", "10", "-o", str(folder / "p.obj")],
                       check=True, capture_output=True, env=env)
        return time.perf_counter() - t

    out = {"case": "pose latency (arm_fk)"}
    out["program_s"] = min(pose(folder / "arm_fk.rigc") for _ in range(3))
    out["spec_first_s"] = pose(ROOT / "specs/arm_fk.yaml")
    out["spec_cached_s"] = min(pose(ROOT / "specs/arm_fk.yaml") for _ in range(3))
    return out


def _has_script() -> bool:
    import shutil

    return shutil.which("rigc") is not None


def bake_case(quick: bool, folder: Path, frames: int, durable: bool, warm: bool = False) -> dict:
    """A bake streamed to disk, in a child process so its peak RSS is its own; `durable`
    False skips the final fsync (then the file is in the page cache, not yet on disk);
    `warm`: the compiled kernels are loaded (numba's ~1 s start) before the clock starts,
    as in a farm worker that bakes many shots."""
    frames = 200 if quick else frames
    vertices = 2_000 if quick else 50_000
    spec = folder / "long.yaml"
    spec.write_text(_skin_spec(vertices, 10 if quick else 100, 4, "linear", frames))
    warm_up = (f"bake(p, np.arange(1, 61, dtype=float), {str(folder / 'warm.npz')!r}, "
               "progress=False, durable=False, fast=True);") if warm else ""
    code = ("import sys, time, numpy as np;"
            "from rigc.api import load; from rigc.io.bake import bake;"
            "from benchmarks.bench_core import _peak_kb;"
            f"p = load({str(spec)!r}); {warm_up} t = time.perf_counter();"
            f"bake(p, np.arange(1, {frames} + 1, dtype=float), {str(folder / 'long.npz')!r}, "
            f"progress=False, durable={durable});"
            "print(time.perf_counter() - t, _peak_kb())")
    res = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         cwd=ROOT)
    seconds, rss_kb = res.stdout.split()
    size = (folder / "long.npz").stat().st_size
    (folder / "long.npz").unlink()
    return {"case": f"bake {frames} frames x {vertices // 1000}k verts to disk"
                    + ("" if durable else " (no fsync)") + (", kernels loaded" if warm else ""),
            "seconds": float(seconds), "ms_per_frame": float(seconds) / frames * 1e3,
            "peak_rss_mb": int(rss_kb) / 1024, "npz_mb": size / 2**20}


def _peak_kb() -> int:
    """This process's peak RSS (kB) since its exec: VmHWM. Not getrusage's ru_maxrss, which
    Linux carries over from the parent at fork, so a child of a big process reports the
    parent's size."""
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM"))


def disk_case(quick: bool, folder: Path) -> dict:
    """The floor a durable bake cannot beat: this disk's write bandwidth with fsync."""
    block = np.zeros(1 << 24, dtype=np.uint8)
    count = 4 if quick else 64  # 64 MB or 1 GB
    t = time.perf_counter()
    with open(folder / "disk.bin", "wb") as fh:
        for _ in range(count):
            fh.write(block)
        fh.flush()
        os.fsync(fh.fileno())
    seconds = time.perf_counter() - t
    (folder / "disk.bin").unlink()
    mb_s = count * 16 / seconds
    return {"case": "disk write bandwidth with fsync", "mb_per_s": mb_s,
            "floor_ms_per_frame_50k": 50_000 * 12 / 2**20 / mb_s * 1e3}


def scaling_cases(quick: bool, folder: Path) -> list[dict]:
    """Cost should grow linearly with frames and with vertices (evaluated in memory)."""
    out = []
    frame_counts = [100, 1_000] if quick else [1_000, 10_000, 100_000]
    program, _ = _load(_skin_spec(2_000, 20, 4, "linear", 100), folder, "scale_f")
    for n in frame_counts:
        out.append(_case(f"scaling frames {n} x 2k", program, np.arange(1, n + 1, dtype=float), 5))
    for v in ([1_000, 4_000] if quick else [10_000, 50_000, 200_000]):
        program, _ = _load(_skin_spec(v, 20, 4, "linear", 100), folder, "scale_v")
        out.append(_case(f"scaling vertices {v // 1000}k x 1000", program,
                         np.arange(1, (100 if quick else 1000) + 1, dtype=float), 5))
    return out


def run(quick: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = skinning_cases(quick, folder) + spec_cases(quick) + scaling_cases(quick, folder)
        extra = [compile_case(quick, folder), pose_latency_case(folder), disk_case(quick, folder),
                 bake_case(quick, folder, 1_000, durable=False),
                 bake_case(quick, folder, 1_000, durable=False, warm=True),
                 bake_case(quick, folder, 1_000, durable=True, warm=True),
                 bake_case(quick, folder, 10_000, durable=True)]
    return {"cases": cases, "other": extra}


def main() -> None:
    print(json.dumps(run("--quick" in sys.argv), indent=1))


if __name__ == "__main__":
    main()
