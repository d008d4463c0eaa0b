"""rigc.kernels.numba_start: the compiled kernels' first call skips numba's BLAS probe (no
scipy.linalg, no numpy.f2py), without breaking BLAS for kernels that use it and without
touching a process that already has scipy.linalg. Behaviour only, never a timing."""

import json
import os
import subprocess
import sys
import threading

import pytest

from rigc.kernels import numba_start
from tools import require_module

require_module("numba", "load the compiled kernels")

FIRST_CALL = """
import json, sys
import numpy as np
from rigc.kernels import skin_fast
index, weight = np.array([[0, 1]] * 600), np.full((600, 2), 0.5)
points = np.arange(1800.0).reshape(600, 3)
mats = np.tile(np.eye(4), (8, 2, 1, 1))
mats[:, :, :3, 3] = [1.0, 2.0, 3.0]
out = skin_fast.LinearSkinner(index, weight, points, 2, dtype=None, fast=True).skin(mats)
loaded = {m: m in sys.modules for m in ("numba.np.arraymath", "scipy.linalg", "numpy.f2py")}
import numba, numba.np.arraymath
result = {"loaded": loaded, "blas": numba.np.arraymath._HAVE_BLAS,
          "meta_path": [type(f).__name__ for f in sys.meta_path],
          "err": float(np.abs(out - (points + [1.0, 2.0, 3.0])).max())}
if BLAS_KERNEL:  # a kernel using BLAS, compiled afterwards: np.dot checks scipy itself
    @numba.njit(cache=False)
    def dot(a, b):
        return np.dot(a, b)
    a, b = np.arange(6.0).reshape(2, 3), np.arange(12.0).reshape(3, 4)
    result["dot_diff"] = float(np.abs(dot(a, b) - a @ b).max())
print(json.dumps(result))
"""


def _run(code: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "RIGC_FAST"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_first_kernel_call_imports_neither_scipy_linalg_nor_f2py():
    got = _run(FIRST_CALL.replace("BLAS_KERNEL", "True"))
    assert got["loaded"] == {"numba.np.arraymath": True, "scipy.linalg": False,
                             "numpy.f2py": False}
    assert got["blas"] is False  # the probe was answered without scipy
    assert "_Hide" not in got["meta_path"]  # the finder is gone afterwards
    assert got["err"] < 1e-4  # a pure translation of the bind points, computed in float32
    assert got["dot_diff"] == 0.0  # BLAS still works for the kernels that use it


def test_a_process_with_scipy_linalg_keeps_numbas_blas():
    got = _run("import scipy.linalg\n" + FIRST_CALL.replace("BLAS_KERNEL", "False"))
    assert got["loaded"]["scipy.linalg"] is True
    assert got["blas"] is True  # nothing hidden: the probe found BLAS as numba alone would


def test_first_absent_names_the_outermost_missing_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "pkg_x", object())
    assert numba_start._first_absent("pkg_x.sub.leaf") == "pkg_x.sub"
    monkeypatch.setitem(sys.modules, "pkg_x.sub", object())
    monkeypatch.setitem(sys.modules, "pkg_x.sub.leaf", object())
    assert numba_start._first_absent("pkg_x.sub.leaf") is None


def test_hidden_module_fails_only_in_its_thread_and_only_inside_the_block():
    name = "rigc_numba_start_absent_module"
    before = list(sys.meta_path)
    other: list[object] = []
    with numba_start._hidden(name):
        with pytest.raises(ImportError, match="hidden while numba loads"):
            __import__(name)
        finder = sys.meta_path[0]
        thread = threading.Thread(target=lambda: other.append(finder.find_spec(name, None)))
        thread.start()
        thread.join()
    assert other == [None]  # another thread's import goes on to the real finders
    assert sys.meta_path == before
    with pytest.raises(ModuleNotFoundError):  # an ordinary "not found" again, no hiding
        __import__(name)


def test_hidden_restores_the_finders_when_the_block_raises():
    before = list(sys.meta_path)
    with pytest.raises(RuntimeError), numba_start._hidden("rigc_numba_start_other"):
        raise RuntimeError("boom")
    assert sys.meta_path == before


RIG_FIRST = """
import json, sys
import numpy as np
from rigc.kernels import {module}
loaded = {{m: m in sys.modules for m in ("numba.np.arraymath", "scipy.linalg", "numpy.f2py")}}
print(json.dumps(loaded))
"""


@pytest.mark.parametrize("module", ["xform_jit", "ik_jit", "curve_jit", "strands_jit", "flesh_jit"])
def test_every_jit_module_loads_numba_without_the_probe(module):
    """The rig's and the strands' kernel modules (often a process's first compiled call:
    a rig's curves and transforms run before its skinning) load numba through load_numba."""
    got = _run(RIG_FIRST.format(module=module))
    assert got == {"numba.np.arraymath": True, "scipy.linalg": False, "numpy.f2py": False}
