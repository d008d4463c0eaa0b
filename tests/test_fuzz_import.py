"""Mutated glTF and BVH files only ever fail with rigc's own errors, in bounded time.

The sweep that found the importers' exit-3 cases and the BVH hang (their fixes have tests of
their own) kept as a property: hypothesis replaces numbers, indices, types and names in the
JSON of a glTF that rigc exported (walk_cycle, skinned and animated), and cuts, flips and
zeroes bytes of a GLB and of a BVH capture. Each mutant is imported (glTF) or layered onto a
pose (glTF clip, BVH); only a RigcError may escape, and a clean import is fine too. USD is
fuzzed through its CLI in tests/test_crash_isolated.py's shipped file instead: its crate
reader can crash the process that reads it, which only the CLI's forked child survives.
"""

from __future__ import annotations

import copy
import json
import shutil
import signal
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import rigc
from rigc.api import animation_layer, load
from rigc.errors import RigcError
from rigc.io.gltf_import import import_gltf

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = settings(max_examples=150, deadline=60_000, derandomize=True,  # a hang, not a slow CI
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])
ODD = [None, -1, 0, 1, 2, 3, 7, 10**6, 2**40, -(2**31), 0.5, 1e308, "", "x", "VEC3", "MAT4",
       "SCALAR", "CUBICSPLINE", "rotation", [], [0], {}, True]
BVH = ("HIERARCHY\nROOT shoulder\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition "
       "Zrotation Xrotation Yrotation\n  JOINT elbow\n  {\n    OFFSET 3 0 0\n    CHANNELS 3 "
       "Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 1 0 0\n    }\n  }\n}\n"
       "MOTION\nFrames: 3\nFrame Time: 0.0416667\n" + "0 0 0 0 0 0 0 0 0\n"
       "1 2 3 10 20 30 5 6 7\n" + "0 1 0 -10 0 40 0 0 -5\n")


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("export")
    for suffix in ("gltf", "glb"):
        rigc("export", ROOT / "specs/walk_cycle.yaml", "-o", folder / f"walk.{suffix}",
             check=True)
    return {s: (folder / f"walk.{s}").read_bytes() for s in ("gltf", "glb")}


def _fresh(folder: Path) -> Path:
    """An empty output folder for this example (an import never overwrites a file)."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    return folder


def _leaves(data, prefix=()) -> list[tuple]:
    """Paths to every leaf of the JSON (buffer URIs left alone: they only decode base64)."""
    if isinstance(data, dict):
        return [p for k, v in data.items() if k != "uri" for p in _leaves(v, prefix + (k,))]
    if isinstance(data, list):
        return [p for i, v in enumerate(data) for p in _leaves(v, prefix + (i,))]
    return [prefix]


def _bytes_mutated(data: bytes, draw) -> bytes:
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3), label="mutations")):
        how = draw(st.sampled_from(["cut", "flip", "zero"]), label="how")
        at = draw(st.integers(0, max(0, len(out) - 1)), label="at")
        if how == "cut":
            out = out[:at]
        elif how == "flip" and out:
            out[at] ^= draw(st.integers(1, 255), label="bits")
        else:
            out[at:at + 16] = bytes(len(out[at:at + 16]))
    return bytes(out)


class Hang(Exception):
    """A mutant took longer than HANG_S: a reader looping forever (bvhio once waited at the
    end of a cut file), reported as a failure instead of a CI that never ends."""


HANG_S = 20


def _outcome(run) -> None:
    """Run, within HANG_S seconds (SIGALRM: the readers are Python); only a RigcError may
    escape."""
    def hung(signum, frame):
        raise Hang(f"a reader ran for more than {HANG_S} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, HANG_S)
    try:
        run()
    except RigcError:
        pass
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.slow  # 150 mutants each: 5-15 s; CI's slow step runs them
@SETTINGS
@given(data=st.data())
def test_a_gltf_with_mutated_json_imports_or_is_refused(exported, tmp_path, data):
    doc = json.loads(exported["gltf"])
    leaves = _leaves(doc)
    mutant = copy.deepcopy(doc)
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        *parents, last = data.draw(st.sampled_from(leaves), label="leaf")
        node = mutant
        for key in parents:
            node = node[key]
        node[last] = data.draw(st.sampled_from(ODD), label="value")
    src = tmp_path / "m.gltf"
    src.write_text(json.dumps(mutant))
    _outcome(lambda: import_gltf(src, _fresh(tmp_path / "out") / "m.yaml"))
    _outcome(lambda: load(ROOT / "specs/walk_cycle.yaml", anim=animation_layer(src))
             .evaluate([3.0]))


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_a_damaged_glb_imports_or_is_refused(exported, tmp_path, data):
    src = tmp_path / "m.glb"
    src.write_bytes(_bytes_mutated(exported["glb"], data.draw))
    _outcome(lambda: import_gltf(src, _fresh(tmp_path / "out") / "m.yaml"))


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_a_damaged_bvh_layers_or_is_refused(tmp_path, data):
    src = tmp_path / "m.bvh"
    src.write_bytes(_bytes_mutated(BVH.encode(), data.draw))
    _outcome(lambda: load(ROOT / "specs/arm_fk.yaml", anim=animation_layer(src))
             .evaluate([2.0]))
