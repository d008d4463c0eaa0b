"""IK kernel throughput: 100 two-bone rotate-plane chains and a 15-joint
spline IK, each over 10,000 frames (target: each under 1 s).

Run: python -m benchmarks.bench_ik [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np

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


def bench_two_bone(frames: int, chains: int = 100) -> float:
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, frames)
    setups = []
    for _ in range(chains):
        P = np.array([[[0.0, 0, 0], [30, 0, -1], [56, 0, 0]]]) + rng.normal(size=3)
        wave = np.stack([40 * np.cos(t), 20 * np.sin(2 * t), 10 * np.sin(t)], -1)
        setups.append((P, _frames_along_bones(P), P[:, 0] + wave, P[:, 0] + [0.0, 0.0, -50.0]))
    start = time.perf_counter()
    for P, Rw, target, pole in setups:
        solve_rotate_plane(P, Rw, target, pole, twist=0.1)
    return time.perf_counter() - start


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
    two_bone_s = bench_two_bone(frames)
    fit_s, spline_s = bench_spline(frames)
    return {
        "frames": frames,
        "two_bone_100_chains_s": two_bone_s,
        "two_bone_frames_per_s": frames / two_bone_s,
        "two_bone_chain_frames_per_s": 100 * frames / two_bone_s,
        "spline_curve_fit_s": fit_s,
        "spline_ik_15_joints_s": spline_s,
        "spline_ik_frames_per_s": frames / (fit_s + spline_s),
    }


def main() -> None:
    for key, value in run(quick="--quick" in sys.argv).items():
        print(f"{key:30s} {value:,.4g}" if isinstance(value, float) else f"{key:30s} {value}")


if __name__ == "__main__":
    main()
