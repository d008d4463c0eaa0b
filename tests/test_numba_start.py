"""rigc.kernels.numba_start: cached kernels load without numba's registries (and give the
bits they give with them), a cache miss loads the registries without numba's BLAS probe
(no scipy.linalg, no numpy.f2py) and without breaking BLAS for kernels that use it, and a
process that already has scipy.linalg is left alone. Behaviour only, never a timing."""

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from rigc.kernels import numba_start
from tools import require_module

ROOT = Path(__file__).resolve().parent.parent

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


def _run(code: str, cache: Path | None = None) -> dict:
    """`code` in a fresh process (its last line of output, JSON); `cache`: numba's cache
    folder for it (NUMBA_CACHE_DIR), else rigc's kernels' own."""
    env = {k: v for k, v in os.environ.items() if k != "RIGC_FAST"}
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_a_miss_loads_the_registries_without_the_probe_a_hit_loads_none(tmp_path):
    """An empty cache: numba compiles the kernel, after rigc loaded the registries with the
    BLAS probe hidden (no scipy.linalg, no numpy.f2py). The next process loads the kernel
    from the cache the first one wrote, with no registries at all (numba's first dispatch
    would have loaded every one), and gets the same result."""
    first = _run(FIRST_CALL.replace("BLAS_KERNEL", "True"), cache=tmp_path)
    assert first["loaded"] == {"numba.np.arraymath": True, "scipy.linalg": False,
                               "numpy.f2py": False}
    assert first["blas"] is False  # the probe was answered without scipy
    assert "_Hide" not in first["meta_path"]  # the finder is gone afterwards
    assert first["err"] < 1e-4  # a pure translation of the bind points, computed in float32
    assert first["dot_diff"] == 0.0  # BLAS still works for the kernels that use it
    again = _run(FIRST_CALL.replace("BLAS_KERNEL", "False"), cache=tmp_path)
    assert again["loaded"] == {"numba.np.arraymath": False, "scipy.linalg": False,
                               "numpy.f2py": False}
    assert again["err"] == first["err"]


def test_a_process_with_scipy_linalg_keeps_numbas_blas():
    got = _run("import scipy.linalg\n" + FIRST_CALL.replace("BLAS_KERNEL", "False"))
    assert got["loaded"]["scipy.linalg"] is True
    assert got["blas"] is True  # nothing hidden: the probe found BLAS as numba alone would


EVALUATE = """
import hashlib, json, sys
import numpy as np
from rigc.api import load
from rigc.kernels import numba_start, skin_dq_fast
if {registries}:
    numba_start.load_registries()
program = load("{spec}")
frames = program.frame_range[0] + np.arange(8.0)
meshes = program.evaluate(frames, fast=True).meshes
digest = hashlib.sha256()
for name in sorted(meshes):
    digest.update(np.ascontiguousarray(meshes[name]).tobytes())
rng = np.random.default_rng(3)
mats = np.tile(np.eye(4), (6, 3, 1, 1))
mats[:, :, :3, 3] = rng.normal(size=(6, 3, 3))
dq = skin_dq_fast.DualQuaternionSkinner(rng.integers(0, 3, (4000, 2)), np.full((4000, 2), 0.5),
                                        rng.normal(size=(4000, 3)), 3, fast=True).skin(mats)
digest.update(np.ascontiguousarray(dq).tobytes())
print(json.dumps({{"digest": digest.hexdigest(),
                   "registries": "numba.np.arraymath" in sys.modules}}))
"""


@pytest.mark.parametrize("spec", ["belly_jiggle", "hair_strands", "creature", "leg_ikfk", "tail"])
def test_kernels_loaded_without_the_registries_give_the_same_bits(spec):
    """Every kernel family (LBS, DQ, blend shapes, jiggle, strands, transforms, IK, curves)
    first in a fresh process, loaded from the kernels' cache (the first process fills it
    where it is cold) without numba's registries, against a process that loaded them
    first: the same bytes out."""
    path = ROOT / "specs" / f"{spec}.yaml"
    loaded = _run(EVALUATE.format(registries=True, spec=path))
    lazy = _run(EVALUATE.format(registries=False, spec=path))
    assert loaded["registries"] is True and lazy["registries"] is False
    assert lazy["digest"] == loaded["digest"]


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
    a rig's curves and transforms run before its skinning) load numba through load_numba:
    importing them loads neither numba's registries nor scipy."""
    got = _run(RIG_FIRST.format(module=module))
    assert got == {"numba.np.arraymath": False, "scipy.linalg": False, "numpy.f2py": False}
