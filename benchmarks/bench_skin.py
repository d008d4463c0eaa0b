"""Skinning kernels alone: the numpy/scipy references against the compiled fast paths.

`python -m benchmarks.bench_skin [--quick]`. One call skins a chunk of
frames (as a bake does) of a procedural rig: a grid mesh (vertex order
spatially coherent, as real meshes are), 100 joints scattered over it,
the K nearest joints with inverse-distance weights, random rigid matrices.
Every timing is repeated, the paths of a case in turn each round (so a
shared machine's load hits them alike): best and median wall time in ms
per frame, the best CPU time of all threads per frame (robust to other
processes taking the cores: on an idle machine a 2-thread path's wall time
approaches CPU/2), and M vertices·frames per second. `max_err` is the
largest coordinate difference to the float64 reference (coordinates within
±100, translations ±50). Outputs are allocated per call, as the op does
(page faults included), except `fast f32 out=` (a reused buffer).

Paths:
- lbs ref: skin.skin_static (scipy CSR, float64), the (F, V, 3) view it returns
- lbs ref -> f32: the same made contiguous float32, as the bake stores it
- lbs csr32: the scipy operator in float32 (view)
- lbs csr32 blocked: the numpy path (skin_csr32: float32 blocks stored into (F, V, 3))
- lbs fast f64 / f32: skin_fast.LinearSkinner, contiguous output of that dtype
- dq ref: skin_dq.skin_dual_quaternion (timed on a few frames only: it is slow)
- dq fast / dq fast f64: skin_dq_fast.DualQuaternionSkinner, float32 / float64 blend
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

JOINTS = 100


def rig(vertices: int, influences: int, frames: int, seed: int = 7, shuffle: bool = False):
    """(index, weight, points, skin matrices): deterministic, seeded."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(vertices)))
    u = np.linspace(-100.0, 100.0, side)
    grid = np.stack(np.meshgrid(u, u, indexing="ij"), -1).reshape(-1, 2)[:vertices]
    points = np.c_[grid[:, 0], rng.uniform(-5, 5, vertices), grid[:, 1]]
    if shuffle:
        points = points[rng.permutation(vertices)]
    joints = np.c_[rng.uniform(-100, 100, JOINTS), np.zeros(JOINTS), rng.uniform(-100, 100, JOINTS)]
    index = np.empty((vertices, influences), np.int64)
    weight = np.empty((vertices, influences))
    for s in range(0, vertices, 20_000):  # bounded temporaries
        d = np.linalg.norm(points[s:s + 20_000, None] - joints[None], axis=-1)
        index[s:s + 20_000] = np.argsort(d, axis=1)[:, :influences]
        weight[s:s + 20_000] = 1.0 / (np.take_along_axis(d, index[s:s + 20_000], 1) ** 2 + 1.0) ** 2
    weight /= weight.sum(axis=1, keepdims=True)
    mats = np.zeros((frames, JOINTS, 4, 4))
    mats[..., :3, :3] = Rotation.random(frames * JOINTS, random_state=seed).as_matrix().reshape(
        frames, JOINTS, 3, 3)
    mats[..., :3, 3] = rng.uniform(-50, 50, (frames, JOINTS, 3))
    mats[..., 3, 3] = 1.0
    return index, weight, points, mats


def _rounds(paths: dict, repeats: int) -> dict[str, tuple[list[float], list[float], np.ndarray]]:
    """Every path once per round, in turn (a shared machine's load then hits them alike).

    Returns per path (wall seconds, CPU seconds of all threads, last result).
    """
    times = {name: ([], [], None) for name in paths}
    for _ in range(repeats):
        for name, fn in paths.items():
            walls, cpus, _ = times[name]
            times[name] = (walls, cpus, None)  # free the previous result first
            t, c = time.perf_counter(), time.process_time()
            out = fn()
            walls.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
            times[name] = (walls, cpus, out)
    return times


def _rows(case: str, vertices: int, frames: int, times: dict, ref: np.ndarray | None) -> list[dict]:
    rows = []
    for path, (walls, cpus, out) in times.items():
        err = None if ref is None or path.startswith("ref") else float(np.abs(out - ref).max())
        rows.append({"case": case, "path": path, "vertices": vertices, "frames": frames,
                     "ms_per_frame_best": min(walls) / frames * 1e3,
                     "ms_per_frame_median": float(np.median(walls)) / frames * 1e3,
                     "cpu_ms_per_frame": min(cpus) / frames * 1e3,
                     "mverts_per_s_best": vertices * frames / min(walls) / 1e6, "max_err": err})
    return rows


def lbs_cases(vertices: int, influences: int, frames: int, repeats: int, fast: bool,
              shuffle: bool = False) -> list[dict]:
    from rigc.kernels import skin, skin_csr32, skin_fast

    index, weight, points, mats = rig(vertices, influences, frames, shuffle=shuffle)
    operator = skin.lbs_operator(index, weight, JOINTS, points)
    op32, m32 = operator.astype(np.float32), mats.astype(np.float32)
    blocked = skin_csr32.BlockedOperator(index, weight, JOINTS, points)
    paths = {"ref": lambda: skin.skin_static(operator, mats),
             "ref -> f32": lambda: np.asarray(skin.skin_static(operator, mats), np.float32),
             "csr32": lambda: skin.skin_static(op32, m32),
             "csr32 blocked": lambda: blocked.skin(mats, np.empty((frames, vertices, 3),
                                                                    np.float32))}
    if fast:
        f64 = skin_fast.LinearSkinner(index, weight, points, JOINTS, fast=True)
        f32 = skin_fast.LinearSkinner(index, weight, points, JOINTS, dtype=np.float32, fast=True)
        buffer = np.empty((frames, vertices, 3), np.float32)
        f32.skin(mats[:8]), f64.skin(mats[:8])  # tables built, kernels loaded
        paths |= {"fast f64": lambda: f64.skin(mats), "fast f32": lambda: f32.skin(mats),
                  "fast f32 out=": lambda: f32.skin(mats, out=buffer)}
    ref = skin.skin_static(operator, mats)
    case = f"lbs {vertices // 1000}k x{influences}" + (" shuffled" if shuffle else "")
    return _rows(case, vertices, frames, _rounds(paths, repeats), ref)


def dq_cases(vertices: int, influences: int, frames: int, repeats: int, fast: bool) -> list[dict]:
    from rigc.kernels import skin_dq, skin_dq_fast

    index, weight, points, mats = rig(vertices, influences, frames)
    case = f"dq {vertices // 1000}k x{influences}"
    few = min(frames, 4)
    ref_paths = {"ref": lambda: skin_dq.skin_dual_quaternion(mats[:few], points, index, weight)}
    ref_times = _rounds(ref_paths, max(1, min(repeats, 2)))
    rows = _rows(case, vertices, few, ref_times, None)
    if fast:
        paths, errors = {}, {}
        for precision, name in ((np.float32, "fast"), (np.float64, "fast f64")):
            skinner = skin_dq_fast.DualQuaternionSkinner(index, weight, points, JOINTS, fast=True,
                                                         precision=precision)
            errors[name] = float(np.abs(skinner.skin(mats[:few]) - ref_times["ref"][2]).max())
            paths[name] = lambda skinner=skinner: skinner.skin(mats)
        rows += _rows(case, vertices, frames, _rounds(paths, repeats), None)
        for row in rows[1:]:
            row["max_err"] = errors[row["path"]]
    return rows


def startup() -> dict:
    """Seconds a fresh process spends before its first fast call: numba import, cached kernels."""
    code = ("import time; t = time.perf_counter(); import numba; a = time.perf_counter() - t;"
            "from rigc.kernels import skin_fast, skin_dq_fast; t = time.perf_counter();"
            "skin_fast._kernels(); skin_dq_fast._kernels();"
            "import numpy as np; s = skin_fast.LinearSkinner(np.zeros((600, 1), int),"
            " np.ones((600, 1)), np.ones((600, 3)), 1, fast=True);"
            "s.skin(np.tile(np.eye(4), (8, 1, 1, 1))); print(a, time.perf_counter() - t)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    numba_import, first_call = map(float, res.stdout.split())
    return {"numba_import_s": numba_import, "first_fast_call_s": first_call}


def run(quick: bool = False) -> dict:
    from rigc.kernels import skin_fast

    fast = skin_fast.numba_available()
    repeats = 2 if quick else 7
    frames = 20 if quick else 100
    cases: list[dict] = []
    sizes = [2_000] if quick else [10_000, 50_000, 200_000]
    for vertices in sizes:
        for influences in ((4,) if quick else (4, 8)):
            cases += lbs_cases(vertices, influences, frames, repeats, fast)
            cases += dq_cases(vertices, influences, frames, repeats, fast)
    if not quick:
        cases += lbs_cases(50_000, 4, frames, repeats, fast, shuffle=True)
    return {"cases": cases, "fast_available": fast, "threads": skin_fast.threads(),
            "loadavg": list(os.getloadavg()), **(startup() if fast and not quick else {})}


def _table(result: dict) -> None:
    print(f"{'case':20} {'path':13} {'frames':>6} {'ms/frame best':>13} {'median':>8} "
          f"{'cpu ms':>7} {'Mverts/s':>9} {'max err':>8}")
    for c in result["cases"]:
        err = "" if c["max_err"] is None else f"{c['max_err']:.1e}"
        print(f"{c['case']:20} {c['path']:13} {c['frames']:6d} {c['ms_per_frame_best']:13.3f} "
              f"{c['ms_per_frame_median']:8.3f} {c['cpu_ms_per_frame']:7.3f} "
              f"{c['mverts_per_s_best']:9.1f} {err:>8}")


def main() -> None:
    result = run("--quick" in sys.argv)
    _table(result)
    print(json.dumps({k: v for k, v in result.items() if k != "cases"}))


if __name__ == "__main__":
    main()
