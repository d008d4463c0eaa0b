"""glTF round trips of every shipped spec: export (deformers baked, the lossless choice),
import, bake. At every exported frame the re-imported rig equals the original bake to
1e-5 × the model's size (its rest bounding-box diagonal); between exported frames it
equals the glTF rules' interpolation of the exported keys, evaluated by the numpy
reference (tests/gltf_reference.py), not rigc's original curves (which are not linear
between the samples). A few frames per spec keep this fast."""

from __future__ import annotations

import numpy as np
import pytest

from gltf_reference import Gltf
from helpers import ROOT
from rigc.api import load
from rigc.io.gltf_export import export_gltf
from rigc.io.gltf_import import import_gltf
from rigc.io.rigview import rig_export

SPECS = sorted((ROOT / "specs").glob("*.yaml"))
SLOW = {"creature"}  # ~12 s: compile, simulate and export a whole creature
METRES = {"m": 1.0, "cm": 0.01}
REL_TOL = 1e-5
EXPORTED = 5  # frames per spec, spread over its frame range


def _params():
    return [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW else [])
            for p in SPECS]


@pytest.mark.parametrize("path", _params())
def test_export_import_bake_reproduces_the_spec_and_the_glTF_rules(path, tmp_path):
    program = load(path)
    a, b = program.frame_range
    frames = np.unique(np.round(np.linspace(a, b, EXPORTED)))
    out = tmp_path / f"{path.stem}.gltf"
    export_gltf(rig_export(program, frames, bake_deformers=True), out)
    report = import_gltf(out, tmp_path / "back.yaml", fps=program.fps)
    assert "rotateInterpolation: quaternion" in report.spec.read_text()
    back = load(report.spec)
    unit = METRES[program.units]
    original = {m: v * unit for m, v in program.evaluate(frames).meshes.items()}
    rest = np.concatenate([v[0] for v in original.values()])
    size = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    again = back.evaluate(frames).meshes
    assert sorted(again) == sorted(original)
    worst = max(float(np.abs(again[m] - original[m]).max()) for m in original)
    assert worst < REL_TOL * size, (worst, size)

    g = Gltf(out)
    middles = (frames[:-1] + frames[1:]) / 2
    between = back.evaluate(middles).meshes
    for node, n in enumerate(g.doc.nodes):
        if n.mesh is None:
            continue
        rule = g.skinned_points if n.skin is not None else g.rigid_points
        for k, f in enumerate(middles):
            want = rule(node, f / program.fps, 0)[0]
            assert np.abs(between[n.name][k] - want).max() < REL_TOL * size, (n.name, f)
