"""USD export contracts: prim names that cannot collide, and an honest lossy report."""

from __future__ import annotations

import re

import numpy as np
import pytest

from helpers import ROOT, spec
from rigc.api import load
from rigc.io.rigview import rig_export
from rigc.io.usd_export import export_usd
from tools import require_module

require_module("pxr", "read back USD exports (usd-core, the interchange extra)")
from pxr import Usd, UsdGeom, UsdSkel  # noqa: E402
from test_usd import usdskel_points  # noqa: E402

SKELETON_MESH = """
fps: 24
frames: "1:5"
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: Skeleton, tube: {along: [a, b], radius: 1, ringsPerSegment: 4, sides: 8}}
  - {name: Animation, tube: {along: [a, b], radius: 2, ringsPerSegment: 4, sides: 8}}
deformers:
  - {type: skinCluster, mesh: Skeleton, influences: [a, b]}
  - {type: skinCluster, mesh: Animation, influences: [a, b]}
animation:
  a.rotateZ: {keys: [[1, 0], [5, 40]]}
  b.rotateY: {keys: [[1, 0], [5, -30]]}
"""


def test_a_mesh_named_like_the_skeleton_keeps_both_prims(tmp_path):
    """A mesh named `Skeleton` once replaced the Skeleton prim (the stage lost its joints)."""
    program = spec(tmp_path, SKELETON_MESH)
    frames = np.arange(1.0, 6.0)
    out = tmp_path / "skel.usda"
    export_usd(rig_export(program, frames), out)
    stage = Usd.Stage.Open(str(out))
    skeletons = [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    meshes = sorted(p.GetName() for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    assert len(skeletons) == 1 and meshes == ["Animation", "Skeleton"]
    assert list(UsdSkel.Skeleton(skeletons[0]).GetJointsAttr().Get()) == ["a", "a/b"]
    got = usdskel_points(out, frames)
    result = program.evaluate(frames)
    assert set(got) == {"Skeleton", "Animation"}
    for name in got:
        assert np.abs(got[name] - result.meshes[name]).max() < 1e-4
    assert np.abs(result.meshes["Skeleton"][-1] - result.meshes["Skeleton"][0]).max() > 1.0


HALF_SCALE = """
fps: 24
frames: "1:3"
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0], segmentScaleCompensate: false}
meshes:
  - {name: m, tube: {along: [a, b], radius: 1, ringsPerSegment: 4, sides: 8}}
deformers:
  - {type: skinCluster, mesh: m, influences: [a]}
animation:
  a.scaleX: {keys: [[1, 1.0001], [3, 1.0001]]}
"""


def _numbers(line: str) -> tuple[float, float]:
    rel, moved = re.search(r"up to ([0-9.e+-]+) relative .*points up to ([0-9.e+-]+) cm",
                           line).groups()
    return float(rel), float(moved)


def test_half_float_scales_are_reported_with_their_cost(tmp_path):
    """scaleX = 1.0001 is stored as half 1.0 (half spacing above 1 is 2^-10): relative
    1e-4 / 1.0001 (b, not compensated, keeps scale 1: only `a` loses); every vertex is weighted to `a` (at the origin, bind = identity), so a
    vertex at x moves 1e-4 · x, the farthest (x = 10, the tube's end) 1e-3 cm."""
    program = spec(tmp_path, HALF_SCALE)
    rig = rig_export(program, np.arange(1.0, 4.0))
    export_usd(rig, tmp_path / "s.usda")
    lines = [line for line in rig.lossy if line.startswith("joint scales")]
    assert len(lines) == 1 and "node 'a'" in lines[0]
    rel, moved = _numbers(lines[0])
    assert rel == pytest.approx(1e-4 / 1.0001, rel=1e-2)
    assert moved == pytest.approx(1e-3, rel=1e-2)


def test_unit_scales_are_not_reported(tmp_path):
    rig = rig_export(load(ROOT / "specs" / "arm_fk.yaml"), np.arange(1.0, 49.0))
    export_usd(rig, tmp_path / "arm.usda")
    assert rig.lossy == []


def test_unskinned_meshes_are_written_not_left_out(tmp_path):
    """bicep_influence's muscle mesh has no skin: USD writes rigc's points per time code,
    so the report does not call it left out, and the stage's points are rigc's."""
    program = load(ROOT / "specs" / "bicep_influence.yaml")
    frames = np.arange(1.0, 49.0)
    rig = rig_export(program, frames)
    assert any("'bicep_mesh'" in line for line in rig.lossy)  # before: what glTF would lose
    out = tmp_path / "bicep.usdc"
    export_usd(rig, out)
    assert not any("'bicep_mesh'" in line for line in rig.lossy)
    got = usdskel_points(out, frames)["bicep_mesh"]
    want = program.evaluate(frames).meshes["bicep_mesh"]
    assert np.abs(got - want).max() < 1e-4
    assert np.abs(want[23] - want[0]).max() > 1.0  # it really moves
