"""Saving and loading ops (rigc.evaluate.ops): the records of shipped programs are what
the plain recursive encoding gives (written out here again); flesh ops import light."""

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

    rec = {"kind": op.OPCODE}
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


def _fresh(code: str, *args) -> set[str]:
    """Run `code` in a fresh interpreter (this one has imported everything); its modules."""
    env = dict(os.environ, RIGC_CACHE_DIR="")
    done = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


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
