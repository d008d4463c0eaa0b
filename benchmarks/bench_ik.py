"""IK kernel throughput: 100 two-bone rotate-plane chains (static and
animated FK chains) and a 15-joint spline IK (curve fit + 120 samples + solve),
each over 10,000 frames (target: each under 1 s); the two-bone solve also compiled
(rigc.kernels.ik_jit, the solve without the channels an op writes). frames_per_s counts frames
of the whole batch (all 100 chains). *_cpu_s: the same in process CPU time (one
thread: on a machine busy with other work, what an idle machine's wall clock shows).

Run: python -m benchmarks.bench_ik [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

from rigc.kernels.bspline import BSpline, averaged_knots, chord_params, interpolation_matrix
from rigc.kernels.ik import solve_rotate_plane, solve_spline_ik


def _frames_along_bones(P: np.ndarray) -> np.ndarray:
    """World rotations (1,N,3,3) with X along each bone, Z = world Z-ish."""
    N = P.shape[1]
    Rw = np.empty((1, N, 3, 3))
    for i in range(N):
        x = P[0, min(i + 1, N - 1)] - P[0, min(i, N - 2)]
        x /= np.linalg.norm(x)
        z = np.cross(x, [0.0, 1.0, 0.0]) if abs(x[1]) < 0.9 else np.cross(x, [1.0, 0.0, 0.0])
        z /= np.linalg.norm(z)
        Rw[0, i] = np.stack([x, np.cross(z, x), z], axis=-1)
    return Rw


def bench_two_bone(frames: int, chains: int = 100, animated_fk: bool = False,
                   compiled: bool = False) -> tuple[float, float]:
    """(Seconds, CPU seconds) for `chains` rotate-plane solves over `frames` frames. With
    animated_fk the FK chain itself moves every frame (a swaying root), as in
    a rig whose IK chain hangs under animated joints. compiled: rigc.kernels.ik_jit's
    solve (warmed first) instead of the numpy solver."""
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, frames)
    sway = Rotation.from_rotvec(np.stack([0.3 * np.sin(t), 0.2 * np.cos(t), 0 * t], -1)).as_matrix()
    setups = []
    for _ in range(chains):
        P = np.array([[[0.0, 0, 0], [30, 0, -1], [56, 0, 0]]]) + rng.normal(size=3)
        Rw = _frames_along_bones(P)
        if animated_fk:
            P = np.einsum("fij,fnj->fni", sway, P) + np.stack([0 * t, 5 * np.sin(2 * t), 0 * t], -1)[:, None]
            Rw = sway[:, None] @ Rw
        wave = np.stack([40 * np.cos(t), 20 * np.sin(2 * t), 10 * np.sin(t)], -1)
        setups.append((P, Rw, P[:, 0] + wave, P[:, 0] + [0.0, 0.0, -50.0]))
    solve = solve_rotate_plane
    if compiled:
        from rigc.kernels.ik_jit import rotate_plane

        def solve(P, Rw, target, pole, twist):
            return rotate_plane(P, Rw, target, pole, np.full(1, twist), np.zeros(1, bool),
                                np.zeros(1))

        solve(*setups[0][:4], twist=0.1)  # numba's start-up, not measured
    start, cpu = time.perf_counter(), time.process_time()
    for P, Rw, target, pole in setups:
        solve(P, Rw, target, pole, twist=0.1)
    return time.perf_counter() - start, time.process_time() - cpu


def bench_spline(frames: int, joints: int = 15, samples_per_bone: int = 8) -> tuple[float, float]:
    """Returns (seconds fitting + sampling the curve, seconds solving)."""
    x = np.linspace(0, 30, joints)
    P = np.stack([x, np.zeros(joints), np.zeros(joints)], -1)[None]
    Rw = _frames_along_bones(P)
    params = chord_params(P[0])
    A = interpolation_matrix(params)
    spline = BSpline(averaged_knots(params), 3)
    basis = spline.basis(np.linspace(0, 1, samples_per_bone * joints))
    t = np.linspace(0, 2 * np.pi, frames)[:, None]
    wobble = np.stack([0 * t * x, 3 * np.sin(t + x / 10), 2 * np.cos(t) * x / 30], -1)
    points = P + wobble  # (F, joints, 3): the curve's CVs move every frame
    roll, twist = 0.2 * np.sin(t[:, 0]), 0.8 * np.cos(t[:, 0])
    start = time.perf_counter()
    curve = basis @ (A @ points)
    fitted = time.perf_counter()
    solve_spline_ik(P, Rw, curve, roll, twist)
    return fitted - start, time.perf_counter() - fitted


def run(quick: bool = False) -> dict:
    frames = 1_000 if quick else 10_000
    static_s, static_cpu = bench_two_bone(frames)
    animated_s, animated_cpu = bench_two_bone(frames, animated_fk=True)
    compiled_s, compiled_cpu = bench_two_bone(frames, compiled=True)
    fit_s, spline_s = bench_spline(frames)
    return {
        "frames": frames,
        "two_bone_100_chains_s": static_s,
        "two_bone_100_chains_cpu_s": static_cpu,
        "two_bone_100_chains_animated_fk_cpu_s": animated_cpu,
        "two_bone_frames_per_s": frames / static_s,
        "two_bone_100_chains_compiled_s": compiled_s,
        "two_bone_100_chains_compiled_cpu_s": compiled_cpu,
        "two_bone_100_chains_animated_fk_s": animated_s,
        "two_bone_animated_fk_frames_per_s": frames / animated_s,
        "spline_curve_fit_s": fit_s,
        "spline_ik_15_joints_s": spline_s,
        "spline_ik_frames_per_s": frames / (fit_s + spline_s),
    }


def main() -> None:
    for key, value in run(quick="--quick" in sys.argv).items():
        print(f"{key:36s} {value:,.4g}" if isinstance(value, float) else f"{key:36s} {value}")


if __name__ == "__main__":
    main()
