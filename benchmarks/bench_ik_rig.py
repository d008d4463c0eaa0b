"""Rig-level IK throughput: compiled rigs evaluated over 10,000 frames.

* 100 two-bone legs, each a rotate-plane handle (animated) with its pole
  vector constrained to an animated locator;
* one 15-joint spline-IK chain whose curve (through the chain) is skinned to
  two animated joints, with an animated twist;
* the shipped specs/leg_ikfk.yaml and specs/shoulder.yaml (skinning included).

For each, on the numpy path and on the compiled kernels (rigc.kernels.xform_jit, ik_jit,
curve_jit; EvalContext.fast False / True, each warmed first): seconds for the whole
program (matrices only, no meshes unless stated), frames per second, the share spent in the IK ops themselves (IK ops fused
per topological level: RotatePlaneBatchOp), and the program's process CPU time
(one thread: what an idle machine's wall clock shows when the machine is busy). The
100 legs also run in a bake's short chunks (55 frames, 2,000 frames in all), where
fusing is what pays.
The rigs are generated here (deterministic, seeded).

Run: python -m benchmarks.bench_ik_rig [--quick]
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
IK_KINDS = ("ikRotatePlane", "ikRotatePlaneBatch", "ikSpline", "poleVectorConstraint")


def _legs_spec(count: int) -> str:
    rng = np.random.default_rng(3)
    lines = ["rigc: 1", "name: bench_legs", "frames: \"1:100\"", "joints:"]
    ik, anim, locs = ["ik:"], ["animation:"], ["transforms:"]
    for i in range(count):
        x, z = rng.uniform(-200, 200, size=2)
        lines += [f"  - {{name: hip{i}, translate: [{x:.2f}, 95, {z:.2f}], jointOrient: [0, 0, -90]}}",
                  f"  - {{name: knee{i}, parent: hip{i}, translate: [45, 0, 0], jointOrient: [0, 0, 8]}}",
                  f"  - {{name: ankle{i}, parent: knee{i}, translate: [42, 0, 0]}}"]
        locs.append(f"  - {{name: pole{i}, type: locator, translate: [{x:.2f}, 50, {z + 40:.2f}]}}")
        ik.append(f"  - {{type: rotatePlane, name: ik{i}, startJoint: hip{i}, endJoint: ankle{i}, "
                  f"poleVector: pole{i}}}")
        anim += [f"  ik{i}.translateY: {{keys: [[1, 10], [50, {rng.uniform(20, 60):.1f}], [100, 10]]}}",
                 f"  ik{i}.translateZ: {{keys: [[1, {z:.2f}], [50, {z + rng.uniform(-30, 30):.2f}], "
                 f"[100, {z:.2f}]]}}",
                 f"  pole{i}.translateX: {{keys: [[1, {x:.2f}], [100, {x + 20:.2f}]]}}"]
    return "\n".join(lines + locs + ik + anim) + "\n"


def _spline_spec(joints: int) -> str:
    lines = ["rigc: 1", "name: bench_spline", "frames: \"1:100\"", "joints:",
             "  - {name: root}", "  - {name: driver, parent: root, translate: [30, 0, 0]}"]
    lines.append("  - {name: s0, parent: root, jointOrient: [0, 0, 2]}")
    for j in range(1, joints):
        lines.append(f"  - {{name: s{j}, parent: s{j - 1}, translate: [2.2, 0, 0], "
                     f"jointOrient: [0, {(-1) ** j * 1.5}, 1]}}")
    lines += ["ik:", "  - type: spline", "    name: spine_ik", "    startJoint: s0",
              f"    endJoint: s{joints - 1}",
              "    curve: {through: chain, skin: {influences: [root, driver], weights: auto}}",
              "animation:",
              "  driver.rotateZ: {keys: [[1, 0], [50, 60], [100, -30]]}",
              "  driver.rotateY: {keys: [[1, 0], [50, -40], [100, 20]]}",
              "  driver.translateY: {keys: [[1, 0], [50, 5], [100, 0]]}",
              "  spine_ik.twist: {keys: [[1, 0], [50, 90], [100, -45]]}"]
    return "\n".join(lines) + "\n"


def _profile(program, frames: np.ndarray, ops=None, fast: bool | None = None):
    """(seconds for the whole program, seconds in the IK ops, CPU seconds, seconds per op
    kind), matrices only; `ops`: the program's ops, or a replacement list of them; `fast`:
    the evaluation path (EvalContext.fast)."""
    from rigc.evaluate.ops import EvalContext

    ctx = EvalContext(frames=frames, fps=program.fps, program=program, fast=fast)
    env: dict = {}
    spent: dict[str, float] = defaultdict(float)
    mesh_slots = {m.slot for m in program.meshes}
    start, cpu = time.perf_counter(), time.process_time()
    with np.errstate(all="ignore"):
        for op in program.ops if ops is None else ops:
            if any(s in mesh_slots or ".points@" in s for s in op.outputs):
                continue
            t = time.perf_counter()
            op.run(env, ctx)
            spent[op.OPCODE] += time.perf_counter() - t
    total, total_cpu = time.perf_counter() - start, time.process_time() - cpu
    return total, sum(v for k, v in spent.items() if k in IK_KINDS), total_cpu, dict(spent)


def _case(name: str, program, frames: np.ndarray, chunk: int | None = None,
          unfused: bool = False, fast: bool | None = None, rounds: int = 1) -> dict:
    """The program over `frames` in one batch, or in batches of `chunk` frames; unfused:
    with its IK ops one by one (the comparison for fusing); fast: the path (True compiled,
    False numpy, None each op by its size), warmed first (numba's start-up not counted);
    the best of `rounds` runs."""
    program.evaluate(frames[:10], meshes=False, fast=fast)  # warm caches and kernels
    step = chunk or len(frames)
    from rigc.evaluate.ops import unfused as unfused_ops

    ops = unfused_ops(program.ops) if unfused else None
    best = None
    for _ in range(rounds):
        parts = [_profile(program, frames[a:a + step], ops, fast)
                 for a in range(0, len(frames), step)]
        total, ik, cpu = (sum(p[k] for p in parts) for k in range(3))
        if best is None or total < best["seconds"]:
            kinds: dict[str, float] = defaultdict(float)
            for part in parts:
                for kind, seconds in part[3].items():
                    kinds[kind] += seconds
            best = {"case": name, "frames": len(frames), "seconds": total,
                    "frames_per_s": len(frames) / total, "ik_seconds": ik, "cpu_seconds": cpu,
                    "op_seconds": dict(kinds)}
    return best


def run(quick: bool = False) -> dict:
    from rigc.api import load

    count = 1_000 if quick else 10_000
    frames = np.linspace(1.0, 100.0, count)
    cases = []
    paths = (("numpy", False), ("compiled", True))
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in (("100 two-bone rotate-plane legs", _legs_spec(100)),
                           ("15-joint spline IK, skinned curve", _spline_spec(15))):
            path = Path(tmp) / f"{name.split()[0]}.yaml"
            path.write_text(text)
            program = load(path)
            for label, fast in paths:
                cases.append(_case(f"{name} ({label})", program, frames, fast=fast, rounds=2))
            if name.startswith("100"):
                for unfused in (False, True):
                    for label, fast in paths:
                        cases.append(_case(name + (", unfused IK" if unfused else "")
                                           + f", 55-frame chunks ({label})", load(path),
                                           np.linspace(1.0, 100.0, 2_000), 55, unfused, fast))
    for stem in ("leg_ikfk", "shoulder"):
        program = load(ROOT / "specs" / f"{stem}.yaml")
        for label, fast in paths:
            cases.append(_case(f"specs/{stem}.yaml (matrices, {label})", program, frames,
                               fast=fast))
        start = time.perf_counter()
        program.evaluate(frames)
        seconds = time.perf_counter() - start
        cases.append({"case": f"specs/{stem}.yaml (with meshes)", "frames": count,
                      "seconds": seconds, "frames_per_s": count / seconds})
    return {"cases": cases}


def main() -> None:
    for c in run(quick="--quick" in sys.argv)["cases"]:
        ik = (f"  IK ops {c['ik_seconds']:.3f} s  CPU {c['cpu_seconds']:.3f} s"
              if "ik_seconds" in c else "")
        print(f"{c['case']:58s} {c['frames']:6d} frames  {c['seconds']:7.3f} s  "
              f"{c['frames_per_s']:10,.0f} frames/s{ik}")
        if "op_seconds" in c and c["frames"] >= 10_000:
            print("    " + "  ".join(f"{k} {v:.3f} s" for k, v in sorted(c["op_seconds"].items())))


if __name__ == "__main__":
    main()
