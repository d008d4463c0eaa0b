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


@pytest.mark.parametrize("vertices,numpy_frames,compiled_frames", [
    (49_000, 57, 8),  # 64 MiB / (49,000 x 24 B); 5 MiB / (49,000 x 12 B) = 8.9
    (10_000, 279, 43),
    (1_000_000, 2, 2),  # never more than the numpy path's
    (100, 2000, 2000),  # both capped
])
def test_mesh_sub_chunks_by_path(vertices, numpy_frames, compiled_frames, monkeypatch):
    from types import SimpleNamespace

    from rigc.io import bake

    program = SimpleNamespace(meshes=[SimpleNamespace(vertex_count=vertices)])
    monkeypatch.setattr(bake, "chained_deformers", lambda program: True)
    assert bake.chunk_size(program) == bake.chunk_size(program, False) == numpy_frames
    assert bake.chunk_size(program, True) == compiled_frames
    monkeypatch.setattr(bake, "chained_deformers", lambda program: False)
    assert bake.chunk_size(program, True) == numpy_frames  # nothing to keep in the cache


@pytest.mark.parametrize("spec,chained", [("elbow_corrective.yaml", True),  # shapes, skin
                                          ("arm_fk.yaml", False)])  # a skin alone
def test_chained_deformers(spec, chained, monkeypatch):
    from rigc.io.bake import chained_deformers

    program = load(Path(__file__).parent.parent / "specs" / spec)
    assert not chained_deformers(program)  # meshes this small stay in the rig part
    monkeypatch.setattr("rigc.evaluate.program.SMALL_MESH", 0)  # as if they were large
    assert chained_deformers(program) is chained


def test_compiled_kernels_give_the_same_bits_in_cache_sized_sub_chunks():
    """Blend shapes, a corrective and the skin on the compiled kernels: sub-chunks of 8
    frames (a compiled bake's) give exactly the values of one pass over all frames."""
    from tools import require_module

    require_module("numba", "run the compiled kernels")
    program = load(Path(__file__).parent.parent / "specs" / "elbow_corrective.yaml")
    frames = np.arange(1.0, 40.0) + 0.25
    whole = program.evaluate(frames, matrices=False, fast=True).meshes
    pieces = list(program.evaluate_chunks(frames, mesh_chunk=8, small=0, fast=True))
    for name, points in whole.items():
        np.testing.assert_array_equal(np.concatenate([m[name] for _, _, m in pieces]), points)
