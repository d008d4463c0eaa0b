"""Every stateful deformer (jiggle, skin sliding) under both skinning paths.

The compiled skinning kernels (rigc.kernels.skin_fast / skin_dq_fast) hand the
simulation float32 goal points; the reference hands it float64. The simulation
must run in float64 either way (a float32 goal once made the jiggle's volume
patch fail with "Cannot cast array data from dtype('float64') to
dtype('float32')", exit 3 from `RIGC_FAST=1 rigc bake specs/belly_jiggle.yaml`),
and the two paths must agree within the skinning kernels' documented float32
tolerance: 1e-4 for points within ±100 (tests/test_skin_fast.py), that is
1e-6 of the mesh's extent, which is what is asserted here. Measured over the
specs' frame ranges: 2.0e-5 (belly_jiggle, extent 136), 6.3e-5 (beast_sliding,
extent 180).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from helpers import ROOT
from rigc.api import load
from tools import require_module

require_module("numba", "run the stateful deformers with the compiled skinning path")

RELATIVE_TOL = 1e-6  # skin_fast: 1e-4 for points within ±100


@pytest.fixture(autouse=True)
def no_simulation_cache(monkeypatch):
    """Each path simulates from scratch (the disk cache's key does not name the path)."""
    monkeypatch.setenv("RIGC_CACHE_DIR", "")


def both_paths(spec_path) -> tuple[dict, dict]:
    """(reference meshes, compiled-kernel meshes) over the spec's frame range; a program
    each, so neither reuses the other's simulation (it lives in the program's ops)."""
    out = []
    for fast in (False, True):
        program = load(spec_path)
        a, b = program.frame_range
        frames = np.arange(a, b + 1, dtype=np.float64)
        out.append(program.evaluate(frames, matrices=False, fast=fast).meshes)
    return out[0], out[1]


def with_method(tmp_path, name: str, method: str):
    """A copy of specs/NAME.yaml (with the files it reads) whose skin clusters use `method`."""
    for f in [ROOT / "specs" / f"{name}.yaml", *(ROOT / "specs").glob("*.obj")]:
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / f"{name}.yaml"
    text = path.read_text()
    edited = text.replace("{type: skinCluster,", f"{{type: skinCluster, method: {method},")
    edited = edited.replace("  - type: skinCluster\n",
                            f"  - type: skinCluster\n    method: {method}\n")
    assert edited != text, "the spec has no skin cluster to edit"
    path.write_text(edited)
    return path


@pytest.mark.parametrize("name,method", [
    ("belly_jiggle", "linear"),
    ("belly_jiggle", "dualQuaternion"),
    ("beast_sliding", "linear"),
    ("beast_sliding", "dualQuaternion"),
])
def test_stateful_deformer_agrees_on_both_skinning_paths(tmp_path, name, method):
    reference, fast = both_paths(with_method(tmp_path, name, method))
    assert reference.keys() == fast.keys()
    for mesh, ref in reference.items():
        got = fast[mesh]
        assert got.shape == ref.shape and np.isfinite(got).all()
        extent = float(np.abs(ref).max())
        err = float(np.abs(got - ref).max())
        assert err <= RELATIVE_TOL * extent, f"{mesh}: {err:.3g} over extent {extent:.3g}"


def test_fast_jiggle_moves_the_belly(tmp_path):
    """The compiled path really simulates: its jiggle offset is the reference's (not zero)."""
    reference, fast = both_paths(ROOT / "specs" / "belly_jiggle.yaml")
    program = load(ROOT / "specs" / "belly_jiggle.yaml")
    a, b = program.frame_range
    frames = np.arange(a, b + 1, dtype=np.float64)
    still = program.evaluate(frames, {"belly_jiggle.envelope": 0.0}, matrices=False, fast=True)
    offset_ref = reference["torso"] - still.meshes["torso"]
    offset_fast = fast["torso"] - still.meshes["torso"]
    assert np.abs(offset_ref).max() > 0.1  # cm: the belly moves
    assert np.abs(offset_fast - offset_ref).max() <= RELATIVE_TOL * np.abs(reference["torso"]).max()
