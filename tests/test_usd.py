"""USD export: UsdSkel's own skinning of the exported stage reproduces rigc's
linear-blend output, and the stage passes pxr.UsdValidation."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import ROOT, spec
from rigc.api import load
from rigc.io.rigview import rig_export
from rigc.io.usd_export import export_usd
from tools import require_module

pxr = require_module("pxr", "read back USD exports (usd-core, the interchange extra)")
from pxr import Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

SPECS = sorted((ROOT / "specs").glob("*.yaml"))


def usdskel_points(path, frames) -> dict[str, np.ndarray]:
    """Each skinned mesh's points at every frame, deformed by UsdSkel itself:
    blend shapes (if any) in bind space, then linear blend skinning."""
    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache.Populate(root, Usd.TraverseInstanceProxies())
    out = {}
    for binding in cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies()):
        skel = cache.GetSkelQuery(binding.GetSkeleton())
        anim = skel.GetAnimQuery()
        for query in binding.GetSkinningTargets():
            prim = query.GetPrim()
            rest = UsdGeom.Mesh(prim).GetPointsAttr().Get()
            shapes = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim)) \
                if query.HasBlendShapes() else None
            frames_out = []
            for f in frames:
                code = Usd.TimeCode(float(f))
                points = Vt.Vec3fArray(rest)
                if shapes is not None:
                    weights = query.GetBlendShapeMapper().Remap(
                        anim.ComputeBlendShapeWeights(code))
                    sub, shape_idx, sub_idx = shapes.ComputeSubShapeWeights(weights)
                    assert shapes.ComputeDeformedPoints(
                        sub, shape_idx, sub_idx, shapes.ComputeBlendShapePointIndices(),
                        shapes.ComputeSubShapePointOffsets(), points)
                assert query.ComputeSkinnedPoints(skel.ComputeSkinningTransforms(code), points,
                                                  code)
                frames_out.append(np.array(points, dtype=np.float64))
            out[prim.GetName()] = np.array(frames_out)
    for prim in stage.Traverse():  # unskinned meshes carry time-sampled points
        if prim.IsA(UsdGeom.Mesh) and prim.GetName() not in out:
            attr = UsdGeom.Mesh(prim).GetPointsAttr()
            out[prim.GetName()] = np.array([np.array(attr.Get(Usd.TimeCode(float(f))))
                                            for f in frames], dtype=np.float64)
    return out


def validation_errors(path) -> list[str]:
    """pxr.UsdValidation's errors for the stage ([] when this usd-core has no UsdValidation)."""
    try:
        from pxr import UsdValidation
    except ImportError:
        return []

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors]


@pytest.mark.parametrize("spec_path", SPECS, ids=[p.stem for p in SPECS])
def test_usdskel_skinning_reproduces_rigc_at_every_frame(spec_path, tmp_path):
    program = load(spec_path)
    a, b = program.frame_range
    frames = np.arange(a, b + 1.0)
    rig = rig_export(program, frames, bake_deformers=True)  # non-linear parts: blend shapes
    suffix = ".usda" if spec_path.stem < "b" else ".usdc"
    out = tmp_path / f"{spec_path.stem}{suffix}"
    export_usd(rig, out)
    got = usdskel_points(out, frames)
    result = program.evaluate(frames)
    assert set(got) == set(result.meshes)
    for name, pts in got.items():
        assert np.abs(pts - result.meshes[name]).max() < _tolerance(rig, result.meshes[name])
    assert validation_errors(out) == []


def _tolerance(rig, points: np.ndarray) -> float:
    """1e-4 (spec units) without joint scale. With animated scale, SkelAnimation's half
    floats round each scale by up to 2^-11 of it: bound 2^-11 · max scale · mesh size."""
    scales = np.concatenate([s for _, _, s in rig.local_trs().values()])
    if np.all(np.abs(scales - 1.0) < 1e-9):
        return 1e-4
    size = float(np.max(np.linalg.norm(np.ptp(points, axis=1), axis=-1)))
    return 1e-4 + 2.0**-11 * float(np.abs(scales).max()) * size


def test_stage_metadata_and_skeleton_layout(tmp_path):
    program = load(ROOT / "specs" / "arm_fk.yaml")
    out = tmp_path / "arm.usda"
    export_usd(rig_export(program, np.arange(1.0, 49.0)), out)
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetTimeCodesPerSecond() == 24
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1, 48)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/arm_fk/Skeleton"))
    assert list(skel.GetJointsAttr().Get()) == [
        "shoulder", "shoulder/elbow", "shoulder/elbow/wrist", "shoulder/elbow/wrist/hand"]
    bind = np.array(skel.GetBindTransformsAttr().Get()[1])  # row vectors: translation last row
    np.testing.assert_allclose(bind[3, :3], [30, 140, 0])


SCALED = """
fps: 24
frames: "1:13"
joints:
  - {name: a, translate: [0, 0, 0]}
  - {name: b, parent: a, translate: [10, 0, 0], segmentScaleCompensate: false}
meshes:
  - {name: m, tube: {along: [a, b], radius: 1, ringsPerSegment: 4, sides: 8}}
deformers:
  - {type: skinCluster, mesh: m, influences: [a, b]}
animation:
  a.scaleX: {keys: [[1, 1], [13, 1.37]]}
  b.rotateZ: {keys: [[1, 0], [13, 40]]}
"""


def test_animated_scale_is_exact_to_the_half_float_bound(tmp_path):
    """SkelAnimation scales are half floats: relative error 2^-11 in a scale, so the
    bound is 2^-11 · (a joint's scale) · (its lever arm, here the mesh's size ~11)."""
    program = spec(tmp_path, SCALED)
    frames = np.arange(1.0, 14.0)
    out = tmp_path / "scaled.usdc"
    export_usd(rig_export(program, frames), out)
    err = np.abs(usdskel_points(out, frames)["m"] - program.evaluate(frames).meshes["m"]).max()
    assert err < 2.0**-11 * 1.37 * 11.1 * 2
    assert validation_errors(out) == []


def test_export_cli_writes_usd(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    res = CliRunner().invoke(main, ["export", str(ROOT / "specs" / "walk_cycle.yaml"), "-o",
                                    str(tmp_path / "walk.usdc"), "--frames", "1:5"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "walk.usdc").read_bytes()[:8] == b"PXR-USDC"
