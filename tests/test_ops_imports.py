"""Posing a compiled program must not import the compiler's stack (pydantic, the spec
models, the builder): it costs ~200 ms of a ~0.7 s `rigc pose`. Each check runs in a
fresh interpreter, since this test process has imported everything already."""

import json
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


def test_a_program_saved_before_the_ops_moved_still_loads(tmp_path):
    """Older programs name the node module of each op (rigc.nodes.skin_cluster,
    rigc.compile.hierarchy); importing it still registers the op."""
    compiled = rigc.api.load(ROOT / "specs" / "arm_fk.yaml")
    path = tmp_path / "new.rigc"
    compiled.save(path)
    old_names = {"rigc.ops.transforms": "rigc.compile.hierarchy",
                 "rigc.ops.sources": "rigc.compile.sources"}
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    record = json.loads(bytes(arrays["program.json"]).decode())
    for op in record["ops"]:
        op["module"] = old_names.get(op["module"], op["module"].replace("rigc.ops.", "rigc.nodes."))
    assert {op["module"] for op in record["ops"]} == {
        "rigc.compile.sources", "rigc.compile.hierarchy", "rigc.nodes.meshes",
        "rigc.nodes.skin_cluster"}
    arrays["program.json"] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
    old = tmp_path / "old.rigc"
    with open(old, "wb") as fh:
        np.savez(fh, **arrays)
    _run(POSE, old, tmp_path / "pose.npz")
    with np.load(tmp_path / "pose.npz") as got:
        np.testing.assert_array_equal(got["arm_skin"], compiled.evaluate([10.0]).meshes["arm_skin"])
