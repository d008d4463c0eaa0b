"""Saving and loading ops (rigc.evaluate.ops): the records of shipped programs are what
the plain recursive encoding gives (written out here again), and programs naming the
modules ops lived in before rigc/ops/ load without the compiler's stack."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rigc.api
from rigc.evaluate import ops as ops_module
from rigc.evaluate.ops import Op

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pydantic", "rigc.spec.base", "rigc.compile.builder")


def recursive_encode(value, key: str, arrays: dict):
    """The encoding before lists of plain values were passed through whole."""
    if isinstance(value, np.ndarray):
        arrays[key] = value
        return {"$array": key}
    if isinstance(value, (list, tuple)):
        return [recursive_encode(v, f"{key}.{i}", arrays) for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {"$dict": [[k, recursive_encode(v, f"{key}.{i}", arrays)]
                          for i, (k, v) in enumerate(value.items())]}
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def recursive_record(op: Op, prefix: str, arrays: dict) -> dict:
    import dataclasses

    rec = {"kind": op.OPCODE, "module": type(op).__module__}
    for f in dataclasses.fields(op):
        rec[f.name] = recursive_encode(getattr(op, f.name), f"{prefix}.{f.name}", arrays)
    return rec


@pytest.mark.parametrize("name", ["creature", "leg_ikfk", "belly_jiggle", "human_to_beast"])
def test_records_of_shipped_programs_are_unchanged(name):
    program = rigc.api.load(ROOT / "specs" / f"{name}.yaml")
    for i, op in enumerate(program.ops):
        got_arrays, want_arrays = {}, {}
        got = op.to_record(f"op{i}", got_arrays)
        want = recursive_record(op, f"op{i}", want_arrays)
        assert repr(got) == repr(want)  # repr: the same values and the same types
        assert json.dumps(got) == json.dumps(want)
        assert got_arrays.keys() == want_arrays.keys()
        assert all(got_arrays[k] is want_arrays[k] for k in got_arrays)


def test_plain_lists_pass_through_and_numpy_scalars_become_python_ones():
    arrays: dict = {}
    plain = ("a.b", 1, 2.5, True, None)
    assert ops_module._encode(plain, "k", arrays) == list(plain)
    mixed = ops_module._encode((np.float64(0.5), np.int64(3), "x"), "k", arrays)
    assert mixed == [0.5, 3, "x"] and [type(v) for v in mixed] == [float, int, str]
    floats = ops_module._encode([np.float64(0.5), 1.0], "k", arrays)  # np.float64 is a float
    assert [type(v) for v in floats] == [float, float]
    nested = ops_module._encode([[1, 2], np.arange(2)], "k", arrays)
    assert nested == [[1, 2], {"$array": "k.1"}] and arrays["k.1"].tolist() == [0, 1]


def test_the_loader_imports_only_op_modules():
    assert ops_module._op_module("rigc.nodes.skin_cluster") == "rigc.ops.skin_cluster"
    assert ops_module._op_module("rigc.compile.hierarchy") == "rigc.ops.transforms"
    assert ops_module._op_module("rigc.compile.sources") == "rigc.ops.sources"
    assert ops_module._op_module("rigc.ops.ik") == "rigc.ops.ik"
    # never a node kind, the compiler, the CLI, a module outside rigc or a dotted escape
    for named in ("rigc.cli", "rigc.compile.compiler", "os", "rigc.ops.x.y", "rigc.ops.", 3, None):
        assert ops_module._op_module(named) is None


LOAD = """
import sys
import numpy as np
from rigc.evaluate.program import Program
program = Program.load(sys.argv[1])
np.savez(sys.argv[2], **program.evaluate([10.0]).meshes)
print(" ".join(sorted(sys.modules)))
"""


def _fresh(code: str, *args) -> set[str]:
    """Run `code` in a fresh interpreter (this one has imported everything); its modules."""
    env = dict(os.environ, RIGC_CACHE_DIR="")
    done = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


def test_a_program_naming_the_old_modules_loads_without_the_compiler(tmp_path):
    compiled = rigc.api.load(ROOT / "specs" / "leg_ikfk.yaml")
    path = tmp_path / "new.rigc"
    compiled.save(path)
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    record = json.loads(bytes(arrays["program.json"]).decode())
    old = {"rigc.ops.transforms": "rigc.compile.hierarchy",
           "rigc.ops.sources": "rigc.compile.sources"}
    for op in record["ops"]:
        op["module"] = old.get(op["module"], op["module"].replace("rigc.ops.", "rigc.nodes."))
    assert "rigc.nodes.ik" in {op["module"] for op in record["ops"]}
    arrays["program.json"] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
    with open(tmp_path / "old.rigc", "wb") as fh:
        np.savez(fh, **arrays)
    modules = _fresh(LOAD, tmp_path / "old.rigc", tmp_path / "pose.npz")
    assert not [m for m in HEAVY if m in modules]
    assert not [m for m in modules if m.startswith(("rigc.nodes", "rigc.compile", "rigc.spec"))]
    expected = compiled.evaluate([10.0]).meshes
    with np.load(tmp_path / "pose.npz") as got:
        for name, points in expected.items():
            np.testing.assert_array_equal(got[name], points)


def test_flesh_ops_import_without_scipy_sparse():
    modules = _fresh("import sys, rigc.ops.jiggle, rigc.ops.sliding\n"
                     "print(' '.join(sorted(sys.modules)))")
    assert "rigc.kernels.flesh" in modules
    assert "scipy.sparse" not in modules


def test_runtime_state_is_built_by_prepare_and_never_saved(tmp_path):
    """Evaluating builds each op's runtime state (the sources' curve bank, the skinner);
    the saved records are byte for byte those of the unevaluated program, and a loaded
    program has no runtime state until it is prepared, then poses the same."""
    fresh = rigc.api.load(ROOT / "specs" / "arm_fk.yaml")
    before = [json.dumps(op.to_record(f"op{i}", {})) for i, op in enumerate(fresh.ops)]
    expected = fresh.evaluate([10.0]).meshes
    sources = next(op for op in fresh.ops if op.OPCODE == "attributeSources")
    skin = next(op for op in fresh.ops if op.OPCODE == "skinCluster")
    assert type(sources.runtime[0]).__name__ == "CurveBank"
    assert type(skin.runtime).__name__ == "LinearSkinner"
    assert [json.dumps(op.to_record(f"op{i}", {})) for i, op in enumerate(fresh.ops)] == before
    fresh.save(tmp_path / "a.rigc")
    loaded = rigc.api.load(tmp_path / "a.rigc")
    assert all(op.runtime is None for op in loaded.ops)
    loaded.prepare()
    assert type(next(op for op in loaded.ops if op.OPCODE == "attributeSources").runtime[0]) \
        is type(sources.runtime[0])
    got = loaded.evaluate([10.0]).meshes
    assert all(np.array_equal(got[k], expected[k]) for k in expected)
