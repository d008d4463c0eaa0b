"""Start-up: `rigc pose` of an unchanged spec as a process from the shell, and what the
compiled kernels cost a process beyond `import numba` (issue 22): a trivial cached kernel
as numba alone loads it (its registries and BLAS probe), after rigc's load_registries
(registries without the probe), and through rigc's njit (no registries:
rigc.kernels.numba_start), then rigc's own kernels.

Every figure is a fresh process, timed from the parent (wall clock), repeated; the best
and the median are reported. Byte-compiled modules are allowed (PYTHONDONTWRITEBYTECODE is
removed from the children's environment: a user's install has its .pyc files; without
them a pose spends ~0.4 s compiling rigc's sources). The program cache is a temporary
folder warmed by one untimed run.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

NUMBA_TRIVIAL = """
import numba, numpy as np
{prelude}
@{jit}(cache=True)
def add(a):
    return a + 1.0
add(np.zeros(3))
"""

# rigc's compiled kernels, each loaded (from numba's cache) and called once on a tiny mesh
RIGC_KERNELS = """
import numba, numpy as np
from rigc.kernels import skin_fast
index, weight = np.array([[0, 1]] * 600), np.full((600, 2), 0.5)
points, mats = np.ones((600, 3)), np.tile(np.eye(4), (8, 2, 1, 1))
skin_fast.LinearSkinner(index, weight, points, 2, dtype=None, fast=True).skin(mats)
if {every}:
    from rigc.kernels import blendshape_fast, skin_dq_fast
    skin_dq_fast.DualQuaternionSkinner(index, weight, points, 2, fast=True).skin(mats)
    blendshape_fast.ShapeBlender(np.arange(600), np.ones((600, 3)), np.array([0, 600]),
                                 600).apply(points[None], np.ones((8, 1)))
"""

def _time(argv: list[str], env: dict, repeat: int) -> dict:
    """Best and median wall seconds of `repeat` processes, and of their CPU seconds (user +
    system, from os.wait4: steadier than the wall clock on a shared machine)."""
    walls, cpus = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        proc = subprocess.Popen(argv, env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        walls.append(time.perf_counter() - start)
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f"{argv} failed")
        cpus.append(usage.ru_utime + usage.ru_stime)
    return {"best_s": min(walls), "median_s": statistics.median(walls),
            "best_cpu_s": min(cpus), "median_cpu_s": statistics.median(cpus)}


def run(quick: bool = False) -> dict:
    repeat = 1 if quick else 7  # --quick (CI's check that the suite runs): one of each
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env.update(RIGC_CACHE_DIR=str(Path(tmp) / "cache"), NUMBA_CACHE_DIR=str(Path(tmp) / "nb"))
        rigc = [sys.executable, "-m", "rigc.cli"]
        trivial = Path(tmp) / "trivial_kernel.py"  # numba caches only functions in files
        trivial.write_text(NUMBA_TRIVIAL.format(prelude="", jit="numba.njit"))
        trivial_registries = Path(tmp) / "trivial_after_registries.py"
        trivial_registries.write_text(NUMBA_TRIVIAL.format(
            prelude="from rigc.kernels import numba_start; numba_start.load_registries()",
            jit="numba.njit"))
        trivial_rigc = Path(tmp) / "trivial_rigc_njit.py"
        trivial_rigc.write_text(NUMBA_TRIVIAL.format(
            prelude="from rigc.kernels.numba_start import njit", jit="njit"))
        cases = {
            "python -c pass": [sys.executable, "-c", "pass"],
            "import numpy": [sys.executable, "-c", "import numpy"],
            "import numba": [sys.executable, "-c", "import numba"],
            "numba: first call of a trivial cached kernel": [sys.executable, str(trivial)],
            "numba: the same, registries without the BLAS probe": [
                sys.executable, str(trivial_registries)],
            "numba: the same through rigc's njit (no registries)": [
                sys.executable, str(trivial_rigc)],
            "numba + rigc's compiled LBS, first call": [
                sys.executable, "-c", RIGC_KERNELS.format(every=False)],
            "numba + rigc's LBS, DQ and shape kernels": [
                sys.executable, "-c", RIGC_KERNELS.format(every=True)],
            "rigc --help": rigc + ["--help"],
        }
        for spec in ("arm_fk",) if quick else ("arm_fk", "creature"):
            cases[f"rigc pose specs/{spec}.yaml (cached)"] = rigc + [
                "pose", f"specs/{spec}.yaml", "--frame", "5", "-o", str(Path(tmp) / f"{spec}.obj")]
        out = {}
        if quick:
            cases = {k: v for k, v in cases.items()
                     if not k.startswith("numba:") and "help" not in k}
        for name, argv in cases.items():
            _time(argv, env, 1)  # warm: program cache, numba cache, .pyc files
            out[name] = _time(argv, env, repeat)
            print(f"  {name:52} best {out[name]['best_s']:.3f} s  median "
                  f"{out[name]['median_s']:.3f} s  (CPU best {out[name]['best_cpu_s']:.3f} s)",
                  flush=True)
    nb = out["import numba"]["best_s"]
    if quick:
        return out
    trivial = out["numba: first call of a trivial cached kernel"]
    for name, case in (("LBS kernel", "numba + rigc's compiled LBS, first call"),
                       ("LBS, DQ and shape kernels", "numba + rigc's LBS, DQ and shape kernels")):
        for stat in ("best_s", "median_s", "best_cpu_s"):  # the target: ≤ 0.15 s
            out[f"{name} beyond import numba ({stat})"] = (out[case][stat]
                                                          - out["import numba"][stat])
    out["numba's own first-call set-up (s)"] = trivial["best_s"] - nb  # registries, BLAS probe
    out["the same without the BLAS probe (s)"] = (
        out["numba: the same, registries without the BLAS probe"]["best_s"] - nb)
    out["the same through rigc's njit (s)"] = (
        out["numba: the same through rigc's njit (no registries)"]["best_s"] - nb)
    out["load average"] = os.getloadavg()
    return out
