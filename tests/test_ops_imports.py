"""Posing a compiled program must not import the compiler's stack (pydantic, the spec
models, the builder): it costs ~200 ms of a ~0.7 s `rigc pose`. Each check runs in a
fresh interpreter, since this test process has imported everything already."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rigc.api

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pydantic", "rigc.spec.base", "rigc.compile.builder")

POSE = """
import sys
import numpy as np
from rigc.evaluate.program import Program
program = Program.load(sys.argv[1])
result = program.evaluate([10.0])
np.savez(sys.argv[2], **result.meshes)
print(" ".join(sorted(sys.modules)))
"""


def _run(code: str, *args) -> set[str]:
    """Run `code` in a fresh interpreter; the modules it ended with."""
    env = dict(os.environ, RIGC_CACHE_DIR="")  # no simulation cache on disk
    done = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


@pytest.mark.parametrize("spec", ["arm_fk", "creature"])
def test_posing_a_compiled_program_imports_no_compiler(spec, tmp_path):
    compiled = rigc.api.load(ROOT / "specs" / f"{spec}.yaml")
    path = tmp_path / f"{spec}.rigc"
    compiled.save(path)
    modules = _run(POSE, path, tmp_path / "pose.npz")
    assert not [m for m in HEAVY if m in modules]
    assert not [m for m in modules if m.startswith(("rigc.nodes", "rigc.compile", "rigc.spec"))]
    # the loaded program poses exactly as the one compiled from the spec
    expected = compiled.evaluate([10.0]).meshes
    with np.load(tmp_path / "pose.npz") as got:
        assert sorted(got.files) == sorted(expected)
        for name, points in expected.items():
            np.testing.assert_array_equal(got[name], points)


def test_every_op_module_imports_no_compiler():
    code = ("import pkgutil, importlib, sys, rigc.ops\n"
            "for m in pkgutil.iter_modules(rigc.ops.__path__):\n"
            "    importlib.import_module('rigc.ops.' + m.name)\n"
            "print(' '.join(sorted(sys.modules)))")
    modules = _run(code)
    assert "rigc.ops.skin_cluster" in modules and "rigc.ops.transforms" in modules
    assert not [m for m in modules if m.split(".")[0] == "pydantic"
                or m.startswith(("rigc.nodes", "rigc.compile", "rigc.spec"))]


CLI_POSE = """
import sys
from rigc.cli import main
try:
    main(sys.argv[1:])
except SystemExit as done:
    assert not done.code, done.code
print(" ".join(sorted(sys.modules)))
"""


@pytest.mark.parametrize("spec", ["arm_fk", "creature"])
def test_a_cached_rigc_pose_imports_neither_compiler_scipy_nor_numba(spec, tmp_path):
    """`rigc pose` of an unchanged spec (issue 22's pose latency): the program and the
    simulation come from the cache, and the reference path needs only numpy."""
    env = dict(os.environ, RIGC_CACHE_DIR=str(tmp_path / "cache"), RIGC_FAST="0")
    argv = ["pose", str(ROOT / "specs" / f"{spec}.yaml"), "--frame", "5",
            "-o", str(tmp_path / "pose.npz")]
    for attempt in ("compiles and caches", "reuses"):
        done = subprocess.run([sys.executable, "-c", CLI_POSE, *argv], capture_output=True,
                              text=True, cwd=ROOT, env=env, timeout=120)
        assert done.returncode == 0, (attempt, done.stderr)
    modules = set(done.stdout.split())
    assert "rigc.evaluate.program" in modules
    # scipy's sparse kernel alone is allowed (rigc.kernels.csr: 0.2 ms), its packages not
    assert not [m for m in modules if m.split(".")[0] in ("pydantic", "scipy", "numba")
                and m != "scipy.sparse._sparsetools"
                or m.startswith(("rigc.compile", "rigc.nodes", "rigc.spec.base"))]


def test_a_one_process_bake_imports_no_farm_pool(tmp_path):
    """`rigc bake` without --workers/--dask-local/--scheduler never loads the farm's
    process pool (multiprocessing, sockets: ~10 ms of every bake's start-up), and still
    writes the bake: the modules are those of a real, finished bake."""
    env = dict(os.environ, RIGC_CACHE_DIR=str(tmp_path / "cache"), RIGC_FAST="0")
    out = tmp_path / "bake.npz"
    argv = ["bake", str(ROOT / "specs/arm_fk.yaml"), "--frames", "1:3", "-q", "-o", str(out)]
    done = subprocess.run([sys.executable, "-c", CLI_POSE, *argv], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    modules = set(done.stdout.split())
    assert "rigc.io.bake" in modules
    assert not [m for m in modules if m.split(".")[0] == "multiprocessing"
                or m in ("rigc.io.farm", "rigc.io.farm_pool", "rigc.io.farm_dispatch")]
    with np.load(out) as baked:
        assert baked["frames"].tolist() == [1.0, 2.0, 3.0]
