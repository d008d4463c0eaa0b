"""Start-up: `rigc pose` of an unchanged spec as a process from the shell, and what the
compiled kernels cost a process beyond `import numba` (issue 22).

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
@numba.njit(cache=True)
def add(a):
    return a + 1.0
add(np.zeros(3))
"""

RIGC_KERNELS = """
import numba
from rigc.api import load
load({spec!r}, cached=True).evaluate([1.0, 2.0], fast=True)
"""


def _time(argv: list[str], env: dict, repeat: int) -> dict:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(argv, env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return {"best_s": min(times), "median_s": statistics.median(times)}


def run(quick: bool = False) -> dict:
    repeat = 1 if quick else 7  # --quick (CI's check that the suite runs): one of each
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env.update(RIGC_CACHE_DIR=str(Path(tmp) / "cache"), NUMBA_CACHE_DIR=str(Path(tmp) / "nb"))
        rigc = [sys.executable, "-m", "rigc.cli"]
        trivial = Path(tmp) / "trivial_kernel.py"  # numba caches only functions in files
        trivial.write_text(NUMBA_TRIVIAL)
        cases = {
            "python -c pass": [sys.executable, "-c", "pass"],
            "import numpy": [sys.executable, "-c", "import numpy"],
            "import numba": [sys.executable, "-c", "import numba"],
            "numba: first call of a trivial cached kernel": [sys.executable, str(trivial)],
            "numba + rigc's compiled skinning, first call": [
                sys.executable, "-c", RIGC_KERNELS.format(spec=str(ROOT / "specs/arm_fk.yaml"))],
            "rigc --help": rigc + ["--help"],
        }
        for spec in ("arm_fk",) if quick else ("arm_fk", "creature"):
            cases[f"rigc pose specs/{spec}.yaml (cached)"] = rigc + [
                "pose", f"specs/{spec}.yaml", "--frame", "5", "-o", str(Path(tmp) / f"{spec}.obj")]
        out = {}
        if quick:
            cases = {k: v for k, v in cases.items() if "trivial" not in k and "help" not in k}
        for name, argv in cases.items():
            _time(argv, env, 1)  # warm: program cache, numba cache, .pyc files
            out[name] = _time(argv, env, repeat)
            print(f"  {name:52} best {out[name]['best_s']:.3f} s  median "
                  f"{out[name]['median_s']:.3f} s", flush=True)
    nb = out["import numba"]["best_s"]
    if quick:
        return out
    trivial = out["numba: first call of a trivial cached kernel"]["best_s"]
    rigc_kernels = out["numba + rigc's compiled skinning, first call"]["best_s"]
    out["kernels beyond import numba (s)"] = rigc_kernels - nb
    out["numba's own first-call set-up (s)"] = trivial - nb  # its target context, BLAS check
    out["rigc's kernels beyond numba's set-up (s)"] = rigc_kernels - trivial
    out["load average"] = os.getloadavg()
    return out
