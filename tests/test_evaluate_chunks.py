"""Two-stage evaluation (rig part in one pass, meshes in sub-chunks) equals one evaluate()."""

from pathlib import Path

import numpy as np
import pytest

from rigc.api import load

SPECS = sorted(p.name for p in (Path(__file__).parent.parent / "specs").glob("*.yaml"))


@pytest.mark.parametrize("small", [0, None])  # every mesh in the sub-chunked part; the default
@pytest.mark.parametrize("spec", SPECS)
def test_every_shipped_spec_evaluates_the_same_in_sub_chunks(spec, small, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", "")  # simulations really run, in both programs
    program = load(Path(__file__).parent.parent / "specs" / spec)
    frames = np.arange(1.0, 27.0) + 0.5
    whole = program.evaluate(frames, matrices=False).meshes
    pieces = list(load(program.spec_file).evaluate_chunks(frames, mesh_chunk=7, small=small))
    assert [(a, b) for a, b, _ in pieces] == [(0, 7), (7, 14), (14, 21), (21, 26)]
    for name, points in whole.items():
        joined = np.concatenate([m[name] for _, _, m in pieces])
        np.testing.assert_allclose(joined, points, rtol=0, atol=1e-9)


def test_the_split_puts_deformers_in_the_mesh_part():
    program = load(Path(__file__).parent.parent / "specs" / "elbow_corrective.yaml")
    rig, mesh, wanted = program.stages(small=0)
    assert {op.OPCODE for op in rig} >= {"attributeSources"}
    assert not any(".points@" in s for op in rig for s in (*op.inputs, *op.outputs))
    assert {"skinCluster"} <= {op.OPCODE for op in mesh}
    assert wanted and not any(".points@" in s for s in wanted)  # joints, weights: rig slots
    rig, mesh, _ = program.stages(small=10**6)  # every mesh small: everything in one pass
    assert mesh == [] and len(rig) == len(program.ops)
