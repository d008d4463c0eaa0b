"""The default install's bake of the issue-22 rig, through the real `rigc bake` process.

`python -m benchmarks.bench_bake [--quick]`. The rig (benchmarks/glb_rig.py): 50k
vertices, 100 joints, 4 influences, a random clip, written as a GLB and brought in with
`rigc import`, as a user would. Every figure is a ratio or a difference measured in the
same run, the paths in turn each round (a shared machine's load then hits them alike);
the best of the rounds is reported, with the load average.

- bake ms/frame: (440-frame bake − 40-frame bake) / 400 of a `rigc bake` process with
  output to /dev/shm, so start-up cancels, of wall and (`_cpu_ms`) CPU time; per path:
  `default` (no option: the cost model's choice at each length, reported as
  `default_path` and `default_path_short`), `compiled` (--kernels compiled), `numpy`
  (--kernels reference); `startup_compiled_minus_numpy_s`: the two paths' start-ups
  apart (each short bake less its frames at the path's marginal cost), what
  rigc.io.kernel_cost's NUMBA_STARTUP_S − NUMPY_STARTUP_S estimates;
- savez ms/frame: np.savez of the same output, (440 − 40 frames) / 400;
- eval ms/frame: bake − savez (the issue's definition of a bake's evaluation; the bake's
  own write is cheaper than np.savez, so this understates it), and `eval_inprocess`:
  Program.evaluate_chunks of the 440 frames minus the 40, no write at all;
- usdskel ms/frame: UsdSkel.SkinPointsLBS (C++, TBB over both cores) on the same rest
  points, weights and per-frame skinning matrices (float32 points, float64 matrices);
  the ratios usdskel / eval are the issue's "≥ 3x" target;
- lbs kernels alone, on the same rig's tables and matrices, 440 frames: the plain float32
  CSR product over all frames (S @ M, (V, 3F) result, no layout), the numpy path
  (skin_csr32, (F, V, 3) float32), the compiled kernel, and the float64 reference with the
  old (F, V, 3) float32 copy; `numpy_vs_plain` is the issue's "≤ 1.5x" target;
- dq: the numpy path's DualQuaternionSkinner against skin_dq's plain reference call.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from benchmarks.timing import best_of

SHORT, LONG = 40, 440
SHM = Path("/dev/shm") if Path("/dev/shm").is_dir() else Path(tempfile.gettempdir())


class ProcessTimes(NamedTuple):
    """One `rigc` process: wall seconds, CPU seconds (user + system), peak RSS in MiB, and
    the user CPU alone (rigc's own work: system time is mostly the kernel's pages for the
    output, which on tmpfs varies with the machine's memory state)."""

    wall: float
    cpu: float
    rss_mib: float
    user: float


# `python -c` launcher of the rigc CLI that reports its own peak RSS (VmHWM, kB) on the
# pipe RIGC_BENCH_PEAK_FD names when it exits: os.wait4's ru_maxrss is not the child's
# own on Linux (exec carries over the spawning process's high-water mark, so a child of a
# benchmark process that baked 100,000 frames in process reported 4 GB for a 100-frame
# bake). Forked workers leave it to the process that started.
_LAUNCH = """
import atexit, os, sys
_pid = os.getpid()
def _peak():
    if os.getpid() != _pid:
        return
    try:
        with open('/proc/self/status') as fh:
            kb = next(int(line.split()[1]) for line in fh if line.startswith('VmHWM'))
    except (OSError, StopIteration):
        return
    os.write(int(os.environ['RIGC_BENCH_PEAK_FD']), str(kb).encode())
atexit.register(_peak)
sys.argv[0] = 'rigc'
from rigc.cli import main
main()
"""


def rigc_process(*args, env=None) -> ProcessTimes:
    """Times of one `rigc` process, which must succeed: wall seconds, os.wait4's CPU
    times, and the process's own peak RSS (its VmHWM; os.wait4's ru_maxrss where /proc
    has none)."""
    read, write = os.pipe()
    env = dict(os.environ if env is None else env, RIGC_BENCH_PEAK_FD=str(write))
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", _LAUNCH, *map(str, args)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            pass_fds=(write,))
    os.close(write)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    with os.fdopen(read, "rb") as pipe:
        peak_kb = pipe.read().decode()
    error = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"rigc {' '.join(map(str, args))}: {error}")
    rss_mib = int(peak_kb) / 1024 if peak_kb.isdigit() else usage.ru_maxrss / 1024
    return ProcessTimes(wall, usage.ru_utime + usage.ru_stime, rss_mib, usage.ru_utime)


def make_rig(folder: Path, vertices: int, frames: int) -> tuple[Path, dict]:
    """The GLB, imported: (spec path, the rig's arrays)."""
    from benchmarks.glb_rig import write_glb

    data = write_glb(folder / "rig.glb", vertices=vertices, frames=frames)
    rigc_process("import", folder / "rig.glb", "-o", folder / "rig.yaml")
    return folder / "rig.yaml", data


def bake_times(spec: Path, rounds: int, short: int, long: int) -> dict[str, dict]:
    """Per path, the best wall seconds of the short and the long bake, and (key
    ("cpu", frames)) the best CPU seconds."""
    env = {k: v for k, v in os.environ.items() if k != "RIGC_FAST"}
    paths = {"default": (), "compiled": ("--kernels", "compiled"),
             "numpy": ("--kernels", "reference")}
    best = {p: {n: np.inf for n in (short, long, ("cpu", short), ("cpu", long))} for p in paths}
    for _ in range(rounds):
        for path, extra in paths.items():
            for frames in (short, long):
                out = SHM / f"rigc_bench_bake_{os.getpid()}_{path}_{frames}.npz"
                out.unlink(missing_ok=True)
                wall, cpu, _, _ = rigc_process("bake", spec, "--frames", f"0:{frames - 1}", "-o",
                                            out, *extra, env=env)
                best[path][frames] = min(best[path][frames], wall)
                best[path]["cpu", frames] = min(best[path]["cpu", frames], cpu)
                if path != "default" or frames != long:
                    out.unlink()
    return best


def savez_seconds(arrays: dict, frames: int, rounds: int) -> float:
    """Best wall seconds of np.savez of the first `frames` frames of `arrays`."""
    out = SHM / f"rigc_bench_savez_{os.getpid()}.npz"
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        np.savez(out, **{k: v[:frames] for k, v in arrays.items()})
        times.append(time.perf_counter() - t)
    out.unlink()
    return min(times)


def skin_matrices(data: dict, frames: int) -> np.ndarray:
    """(F, J, 4, 4) float64 world · inverse-bind of the GLB's clip (glTF's TRS, computed
    here from the arrays, independently of rigc)."""
    from scipy.spatial.transform import Rotation

    parent, joints = data["parent"], len(data["parent"])
    local = np.zeros((frames, joints, 4, 4))
    local[..., 3, 3] = 1.0
    rot = data["rotation"][:, :frames].astype(np.float64)  # (J, F, 4) xyzw
    local[..., :3, :3] = Rotation.from_quat(rot.reshape(-1, 4)).as_matrix().reshape(
        joints, frames, 3, 3).transpose(1, 0, 2, 3)
    local[..., :3, 3] = data["rest_local"][None]
    local[:, 0, :3, 3] = data["move"][:frames] + data["rest_local"][0].astype(np.float32)
    world = np.empty_like(local)
    for j in range(joints):  # parents come first
        world[:, j] = local[:, j] if parent[j] < 0 else world[:, parent[j]] @ local[:, j]
    inverse_bind = np.tile(np.eye(4), (joints, 1, 1))
    inverse_bind[:, :3, 3] = -data["rest_world"]
    return world @ inverse_bind


def usdskel_seconds(data: dict, mats: np.ndarray, rounds: int) -> tuple[float, np.ndarray]:
    """Best wall seconds of UsdSkel.SkinPointsLBS over every frame, and the last result."""
    from pxr import Gf, UsdSkel, Vt

    k = data["index"].shape[1]
    index = Vt.IntArray.FromNumpy(data["index"].astype(np.int32).reshape(-1))
    weight = Vt.FloatArray.FromNumpy(data["weight"].reshape(-1))
    xforms = [Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(m.transpose(0, 2, 1)))
              for m in mats]  # UsdSkel's row vectors: p · Mᵀ
    identity = Gf.Matrix4d(1.0)
    best, out = np.inf, None
    for _ in range(rounds):
        outs = [Vt.Vec3fArray.FromNumpy(data["points"]) for _ in mats]
        t = time.perf_counter()
        for x, points in zip(xforms, outs):
            UsdSkel.SkinPointsLBS(identity, x, index, weight, k, points)
        best = min(best, time.perf_counter() - t)
        out = np.stack([np.asarray(p) for p in outs])
    return best, out


def kernel_times(data: dict, mats: np.ndarray, rounds: int) -> dict[str, float]:
    """Best ms/frame of each LBS implementation on the rig's tables, and their errors."""
    from rigc.kernels import skin, skin_csr32, skin_fast

    index, weight = data["index"].astype(np.int64), data["weight"].astype(np.float64)
    points, joints, frames = data["points"].astype(np.float64), len(data["parent"]), len(mats)
    operator = skin.lbs_operator(index, weight, joints, points)
    op32 = operator.astype(np.float32)
    numpy_path = skin_fast.LinearSkinner(index, weight, points, joints, dtype=None, fast=False)
    paths = {"plain_csr32": lambda: op32 @ skin_csr32.matrix_table(mats),
             "numpy_path": lambda: numpy_path.skin(mats),
             "ref_f64_to_f32": lambda: np.asarray(skin.skin_static(operator, mats), np.float32)}
    if skin_fast.numba_available():
        compiled = skin_fast.LinearSkinner(index, weight, points, joints, dtype=None, fast=True)
        compiled.skin(mats[:8])
        paths["compiled"] = lambda: compiled.skin(mats)
    best, cpu = best_of(paths, rounds)
    ref = np.asarray(skin.skin_static(operator, mats))
    result = {f"{n}_ms": best[n] / frames * 1e3 for n in paths}
    result |= {f"{n}_cpu_ms": cpu[n] / frames * 1e3 for n in paths}
    result["numpy_path_max_err"] = float(np.abs(numpy_path.skin(mats) - ref).max())
    result["numpy_vs_plain"] = best["numpy_path"] / best["plain_csr32"]
    result["numpy_vs_plain_cpu"] = cpu["numpy_path"] / cpu["plain_csr32"]
    return result


def dq_times(data: dict, mats: np.ndarray, rounds: int) -> dict[str, float]:
    """The numpy path's DQ skinner against the plain reference call, a few frames."""
    from rigc.kernels import skin_dq, skin_dq_fast

    index, weight = data["index"].astype(np.int64), data["weight"].astype(np.float64)
    points, joints = data["points"].astype(np.float64), len(data["parent"])
    few = mats[:4]
    skinner = skin_dq_fast.DualQuaternionSkinner(index, weight, points, joints, fast=False)
    paths = {"plain": lambda: skin_dq.skin_dual_quaternion(few, points, index, weight),
             "numpy_path": lambda: skinner.skin(few)}
    best, _ = best_of(paths, rounds)
    return {"dq_plain_ms": best["plain"] / len(few) * 1e3,
            "dq_numpy_path_ms": best["numpy_path"] / len(few) * 1e3,
            "dq_numpy_vs_plain": best["numpy_path"] / best["plain"]}


def run(quick: bool = False) -> dict:
    from rigc.api import load
    from rigc.io.bake import kernel_choice, kernel_name

    vertices, rounds = (5_000, 1) if quick else (50_000, 3)
    short, long = (8, 48) if quick else (SHORT, LONG)
    load_before = list(os.getloadavg())
    with tempfile.TemporaryDirectory() as tmp:
        spec, data = make_rig(Path(tmp), vertices, long + 40)
        program = load(spec)
        best = bake_times(spec, rounds, short, long)
        span = long - short
        result = {"vertices": vertices, "joints": len(data["parent"]),
                  "influences": data["index"].shape[1], "frames": [short, long],
                  "default_path": kernel_name(kernel_choice(program, long)),
                  # if the two lengths' paths differ, bake_default_ms holds the start-up
                  # difference / (long − short) too (startup_compiled_minus_numpy_s)
                  "default_path_short": kernel_name(kernel_choice(program, short))}
        for path, t in best.items():
            result[f"bake_{path}_ms"] = (t[long] - t[short]) / span * 1e3
            result[f"bake_{path}_cpu_ms"] = (t["cpu", long] - t["cpu", short]) / span * 1e3
            result[f"bake_{path}_{short}_frames_s"] = t[short]  # start-up + a few frames
        result["startup_compiled_minus_numpy_s"] = (  # the cost model's start-up difference
            _startup(best["compiled"], short, long) - _startup(best["numpy"], short, long))
        out = SHM / f"rigc_bench_bake_{os.getpid()}_default_{long}.npz"
        with np.load(out) as npz:
            arrays = {k: npz[k] for k in npz.files}
        out.unlink()
        savez = (savez_seconds(arrays, long, rounds) - savez_seconds(arrays, short, rounds))
        result["savez_ms"] = savez / span * 1e3
        for path in best:
            result[f"eval_{path}_ms"] = result[f"bake_{path}_ms"] - result["savez_ms"]
        for name, fast in (("numpy", False), ("compiled", True)):
            result[f"eval_inprocess_{name}_ms"] = _inprocess(program, short, long, fast) * 1e3
        mats = skin_matrices(data, long)
        try:
            usd, usd_out = usdskel_seconds(data, mats, rounds)
        except ImportError:
            usd = None
        if usd is not None:
            grid = arrays[program.meshes[0].name]
            result["usdskel_ms"] = usd / long * 1e3
            result["usdskel_vs_rigc_max_diff"] = float(np.abs(usd_out - grid).max())
            for path in ("default", "compiled", "numpy"):
                result[f"usdskel_over_eval_{path}"] = result["usdskel_ms"] / max(
                    1e-9, result[f"eval_{path}_ms"])
            for path in ("numpy", "compiled"):
                result[f"usdskel_over_inprocess_{path}"] = result["usdskel_ms"] / result[
                    f"eval_inprocess_{path}_ms"]
        result |= kernel_times(data, mats, rounds + 2)
        result |= dq_times(data, mats, max(1, rounds - 1))
    result["loadavg_before"], result["loadavg_after"] = load_before, list(os.getloadavg())
    return result


def _startup(times: dict, short: int, long: int) -> float:
    """A path's start-up seconds: its short bake less `short` frames at its marginal cost."""
    return times[short] - short * (times[long] - times[short]) / (long - short)


def _inprocess(program, short: int, long: int, fast: bool) -> float:
    """Seconds per frame of Program.evaluate_chunks (the bake's evaluation, no write):
    best of three (long − short) differences."""
    from rigc.io.bake import chunk_size

    def once(n: int) -> float:
        t = time.perf_counter()
        for _ in program.evaluate_chunks(np.arange(float(n)), None, chunk_size(program),
                                         fast=fast):
            pass
        return time.perf_counter() - t

    once(short)  # tables built, kernels loaded
    return min(once(long) - once(short) for _ in range(3)) / (long - short)


def main() -> None:
    result = run("--quick" in sys.argv)
    print(json.dumps(result, indent=1, default=float))


if __name__ == "__main__":
    main()
