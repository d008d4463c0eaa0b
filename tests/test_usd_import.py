"""USD import: rigc's bake of an imported UsdSkel scene equals UsdSkel's own skinning of
the same file (blend shapes, then linear blend skinning; tests/test_usd.usdskel_points) at
every time sample and between them, to 1e-5 × the model's size.

Fixtures are made here with pxr: a random joint tree with rest and bind transforms that
differ, a SkelAnimation of random translations, rotations and scales at uneven time codes,
a mesh with vertex jointIndices of elementSize 3, quads and a geomBindTransform, a second
mesh bound rigidly (constant interpolation) in its own joint order, BlendShapes with
pointIndices and an inbetween, animated weights.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from rigc.api import load
from rigc.errors import SpecError
from tools import require_module

pxr = require_module("pxr", "read USD files (usd-core, the interchange extra)")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

from rigc.io.usd_import import import_usd  # noqa: E402
from test_usd import usdskel_points  # noqa: E402

CODES = np.array([0.0, 1.0, 2.5, 4.0, 6.0, 7.0])  # uneven, one between whole frames
JOINTS = ["hip", "hip/spine", "hip/spine/neck", "hip/legL", "hip/legL/footL"]


def _m(m: np.ndarray) -> Gf.Matrix4d:
    """Column-vector (4, 4) -> Gf.Matrix4d (row vectors)."""
    return Gf.Matrix4d(*m.T.reshape(-1).tolist())


def random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def trs(rng, spread: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = random_rotation(rng) * rng.uniform(0.8, 1.25, 3)[None, :] if spread else np.eye(3)
    m[:3, 3] = rng.normal(0, 1.0, 3)
    return m


def make_stage(path, seed: int = 0, up: str = "Y", mpu: float = 1.0,
               skel_xform: np.ndarray | None = None, shapes: bool = True,
               scales: bool = True) -> Usd.Stage:
    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    stage.SetTimeCodesPerSecond(24)
    root = UsdSkel.Root.Define(stage, "/Char")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, "/Char/Skel")
    if skel_xform is not None:
        UsdGeom.Xformable(skel).AddTransformOp().Set(_m(skel_xform))
    parent = [-1, 0, 1, 0, 3]
    rest = [trs(rng, 1) for _ in JOINTS]
    bind_local = [trs(rng, 1) for _ in JOINTS]  # a bind pose that is not the rest pose
    bind = []
    for j, p in enumerate(parent):
        bind.append(bind_local[j] if p < 0 else bind[p] @ bind_local[j])
    skel.CreateJointsAttr(Vt.TokenArray(JOINTS))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_m(b) for b in bind]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_m(r) for r in rest]))
    anim = UsdSkel.Animation.Define(stage, "/Char/Skel/Anim")
    anim_joints = JOINTS[:4]  # footL is not animated: it keeps its rest transform
    anim.CreateJointsAttr(Vt.TokenArray(anim_joints[::-1]))  # an order of its own
    t_attr, r_attr, s_attr = (anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(),
                              anim.CreateScalesAttr())
    for c in CODES:
        code = Usd.TimeCode(float(c))
        t_attr.Set(Vt.Vec3fArray([Gf.Vec3f(*rng.normal(0, 1, 3).tolist()) for _ in anim_joints]),
                   code)
        quats = [rng.normal(size=4) for _ in anim_joints]
        r_attr.Set(Vt.QuatfArray([Gf.Quatf(*(q / np.linalg.norm(q)).tolist()) for q in quats]),
                   code)
        s_attr.Set(Vt.Vec3hArray([Gf.Vec3h(*(rng.uniform(0.7, 1.4, 3) if scales
                                               else np.ones(3)).tolist())
                                  for _ in anim_joints]), code)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()])
    # body: a 4 x 3 grid of quads (vertex influences, elementSize 3), geomBindTransform
    xs, ys = np.meshgrid(np.linspace(-1, 1, 4), np.linspace(0, 2, 3))
    pts = np.column_stack([xs.ravel(), ys.ravel(), rng.normal(0, 0.1, xs.size)])
    quads = [[r * 4 + c, r * 4 + c + 1, (r + 1) * 4 + c + 1, (r + 1) * 4 + c]
             for r in range(2) for c in range(3)]
    body = UsdGeom.Mesh.Define(stage, "/Char/body")
    body.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in pts.tolist()]))
    body.CreateFaceVertexCountsAttr(Vt.IntArray([4] * len(quads)))
    body.CreateFaceVertexIndicesAttr(Vt.IntArray(np.ravel(quads).tolist()))
    b = UsdSkel.BindingAPI.Apply(body.GetPrim())
    b.CreateSkeletonRel().SetTargets([skel.GetPath()])
    idx = np.array([rng.choice(5, 3, replace=False) for _ in pts])
    w = rng.uniform(0.1, 1.0, (len(pts), 3))
    w /= w.sum(axis=1, keepdims=True)
    b.CreateJointIndicesPrimvar(False, 3).Set(Vt.IntArray(idx.ravel().tolist()))
    b.CreateJointWeightsPrimvar(False, 3).Set(Vt.FloatArray(w.ravel().tolist()))
    b.CreateGeomBindTransformAttr(_m(trs(rng, 1)))
    if shapes:
        b.CreateBlendShapesAttr(Vt.TokenArray(["smile", "brow"]))
        smile = UsdSkel.BlendShape.Define(stage, "/Char/body/smile")
        smile.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(*o) for o in
                                               rng.normal(0, 0.2, (len(pts), 3)).tolist()]))
        half = smile.CreateInbetween("half")
        half.SetWeight(0.4)
        half.SetOffsets(Vt.Vec3fArray([Gf.Vec3f(*o) for o in
                                       rng.normal(0, 0.2, (len(pts), 3)).tolist()]))
        brow = UsdSkel.BlendShape.Define(stage, "/Char/body/brow")
        brow.CreateOffsetsAttr(Vt.Vec3fArray([Gf.Vec3f(*o) for o in
                                              rng.normal(0, 0.3, (3, 3)).tolist()]))
        brow.CreatePointIndicesAttr(Vt.IntArray([2, 5, 11]))
        b.CreateBlendShapeTargetsRel().SetTargets([smile.GetPath(), brow.GetPath()])
        anim.CreateBlendShapesAttr(Vt.TokenArray(["brow", "smile", "unused"]))
        wa = anim.CreateBlendShapeWeightsAttr()
        for c in CODES:
            wa.Set(Vt.FloatArray(rng.uniform(-0.3, 1.3, 3).tolist()), Usd.TimeCode(float(c)))
    # hat: rigidly bound (constant interpolation, elementSize 2) in its own joint order
    hat = UsdGeom.Mesh.Define(stage, "/Char/hat")
    hat.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 3, 0), Gf.Vec3f(1, 3, 0),
                                        Gf.Vec3f(0, 3, 1)]))
    hat.CreateFaceVertexCountsAttr(Vt.IntArray([3]))
    hat.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 1, 2]))
    hb = UsdSkel.BindingAPI.Apply(hat.GetPrim())
    hb.CreateSkeletonRel().SetTargets([skel.GetPath()])
    hb.CreateJointsAttr(Vt.TokenArray(["hip/spine/neck", "hip/spine"]))
    hb.CreateJointIndicesPrimvar(True, 2).Set(Vt.IntArray([0, 1]))
    hb.CreateJointWeightsPrimvar(True, 2).Set(Vt.FloatArray([0.7, 0.3]))
    stage.GetRootLayer().Save()
    return stage


def size_of(points: dict[str, np.ndarray]) -> float:
    allp = np.concatenate([p.reshape(-1, 3) for p in points.values()])
    return float(np.linalg.norm(np.ptp(allp, axis=0)))


BETWEEN = np.concatenate([(CODES[:-1] + CODES[1:]) / 2, [0.3, 3.1, 6.9]])
HALF_SCALE_RELATIVE = 2.0 ** -11  # USD interpolates half3 scales in half precision
MAX_SCALE = 1.4  # make_stage's largest animated scale


def check_against_usdskel(src, out, to_world=np.eye(4), unit: float = 1.0,
                          scales: bool = True):
    """Import `src`; its bake equals UsdSkel's at every time sample to 1e-5 × size, and
    between them (USD lerps translations, scales and weights and slerps rotations; so does
    the import) to that plus, where joints scale, HALF_SCALE_TOLERANCE: USD rounds an
    interpolated scale to a half float (2^-11 relative), rigc does not."""
    report = import_usd(src, out)
    program = load(report.spec)
    times = np.concatenate([CODES, BETWEEN])
    want = usdskel_points(src, times)
    got = program.evaluate(times).meshes
    assert set(got) == set(want) == {"body", "hat"}
    size = size_of(want) * unit
    half_scale_tolerance = HALF_SCALE_RELATIVE * MAX_SCALE * size if scales else 0.0
    for name, pts in want.items():
        world = (pts * unit) @ to_world[:3, :3].T + to_world[:3, 3] * unit
        err = np.abs(got[name] - world).max(axis=(1, 2))
        assert err[:len(CODES)].max() <= 1e-5 * size, name
        assert err[len(CODES):].max() <= 1e-5 * size + half_scale_tolerance, name
    return report, program


def test_import_equals_usdskel_skinning_at_and_between_time_samples(tmp_path):
    make_stage(tmp_path / "char.usda", scales=False)
    report, program = check_against_usdskel(tmp_path / "char.usda", tmp_path / "char.yaml",
                                            scales=False)
    assert any("rigid" in n for n in report.notes)
    assert not any("half float" in n for n in report.notes)
    names = program.rig.skeleton.names
    assert set(names) >= {"hip", "spine", "neck", "legL", "footL"}


@pytest.mark.parametrize("seed", [1, 2])
def test_import_is_exact_for_other_random_scenes_in_crate_files(seed, tmp_path):
    make_stage(tmp_path / "char.usdc", seed=seed)
    report, _ = check_against_usdskel(tmp_path / "char.usdc", tmp_path / "char.yaml")
    assert any("half float" in n for n in report.notes)


def test_z_up_centimetres_and_a_transformed_skeleton(tmp_path):
    rng = np.random.default_rng(7)
    xform = trs(rng, 1)
    make_stage(tmp_path / "z.usda", seed=3, up="Z", mpu=0.01, skel_xform=xform)
    from rigc.io.usd_import import Z_UP

    report, program = check_against_usdskel(tmp_path / "z.usda", tmp_path / "z.yaml",
                                            Z_UP @ xform)
    assert program.units == "cm" and any("upAxis Z" in n for n in report.notes)


def test_other_meters_per_unit_become_metres(tmp_path):
    make_stage(tmp_path / "mm.usda", seed=4, mpu=0.001)
    report, program = check_against_usdskel(tmp_path / "mm.usda", tmp_path / "mm.yaml",
                                            unit=0.001)
    assert program.units == "m"


def test_several_skeletons_are_an_error_naming_them(tmp_path):
    stage = make_stage(tmp_path / "two.usda", shapes=False)
    UsdSkel.Skeleton.Define(stage, "/Char/Other").CreateJointsAttr(Vt.TokenArray(["a"]))
    stage.GetRootLayer().Save()
    with pytest.raises(SpecError, match=r"2 Skeletons \(/Char/Skel, /Char/Other\)"):
        import_usd(tmp_path / "two.usda", tmp_path / "two.yaml")
    assert not (tmp_path / "two.yaml").exists()


def test_a_skinned_prim_that_is_not_a_mesh_is_an_error_naming_it(tmp_path):
    stage = make_stage(tmp_path / "c.usda", shapes=False)
    curves = UsdGeom.BasisCurves.Define(stage, "/Char/hair")
    b = UsdSkel.BindingAPI.Apply(curves.GetPrim())
    b.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([0]))
    b.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
    stage.GetRootLayer().Save()
    with pytest.raises(SpecError, match="/Char/hair is a skinned BasisCurves"):
        import_usd(tmp_path / "c.usda", tmp_path / "c.yaml")


def test_a_layer_outside_the_folder_is_refused(tmp_path):
    (tmp_path / "outside").mkdir()
    (tmp_path / "inside").mkdir()
    make_stage(tmp_path / "outside" / "base.usda", shapes=False)
    top = Sdf.Layer.CreateNew(str(tmp_path / "inside" / "top.usda"))
    top.subLayerPaths.append("../outside/base.usda")
    top.Save()
    with pytest.raises(SpecError, match="outside the USD file's folder"):
        import_usd(tmp_path / "inside" / "top.usda", tmp_path / "inside" / "x.yaml")


def test_cli_imports_usd_and_refuses_glTF_only_options(tmp_path):
    from rigc.cli import main

    make_stage(tmp_path / "char.usda", shapes=False)
    res = CliRunner().invoke(main, ["import", str(tmp_path / "char.usda"), "-o",
                                    str(tmp_path / "char.yaml")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "char.body.obj").exists()
    res = CliRunner().invoke(main, ["import", str(tmp_path / "char.usda"), "--resample", "-o",
                                    str(tmp_path / "x.yaml")])
    assert res.exit_code == 2 and "--resample is for glTF" in res.output
    (tmp_path / "bad.usda").write_text("#usda 1.0\n(\n  nonsense\n")
    from rigc.cli import main

    res = CliRunner().invoke(main, ["import", str(tmp_path / "bad.usda"), "-o",
                                    str(tmp_path / "y.yaml")])
    assert res.exit_code == 2 and "not a readable USD" in res.output, res.output


def test_dual_quaternion_skinning_maps_to_rigcs_and_agrees(tmp_path):
    stage = make_stage(tmp_path / "dq.usda", seed=5)
    for path in ("/Char/body", "/Char/hat"):
        UsdSkel.BindingAPI(stage.GetPrimAtPath(path)).CreateSkinningMethodAttr().Set(
            "dualQuaternion")
    stage.GetRootLayer().Save()
    report, _ = check_against_usdskel(tmp_path / "dq.usda", tmp_path / "dq.yaml")
    assert report.spec.read_text().count("method: dualQuaternion") == 2


def test_an_endless_device_as_file_or_layer_is_refused_before_usd_reads_it(tmp_path):
    (tmp_path / "zero.usda").symlink_to("/dev/zero")
    with pytest.raises(SpecError, match="is not a regular file"):
        import_usd(tmp_path / "zero.usda", tmp_path / "a.yaml")
    (tmp_path / "dev.usda").symlink_to("/dev/zero")
    top = Sdf.Layer.CreateNew(str(tmp_path / "top.usda"))
    top.subLayerPaths.append("./dev.usda")
    top.Save()
    with pytest.raises(SpecError, match="layer './dev.usda'.*is not a regular file"):
        import_usd(tmp_path / "top.usda", tmp_path / "b.yaml")


def test_an_animation_without_time_samples_poses_the_rig_at_every_time(tmp_path):
    stage = make_stage(tmp_path / "still.usda", seed=6, shapes=False)
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Char/Skel/Anim"))
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        value = attr.Get(Usd.TimeCode(2.5))
        attr.Clear()
        attr.Set(value)  # a default value only
    stage.GetRootLayer().Save()
    program = load(import_usd(tmp_path / "still.usda", tmp_path / "still.yaml").spec)
    times = np.array([0.0, 3.0])
    want = usdskel_points(tmp_path / "still.usda", times)
    got = program.evaluate(times).meshes
    for name, pts in want.items():
        assert np.abs(got[name] - pts).max() <= 1e-5 * size_of(want), name


def test_a_usda_with_bytes_that_are_not_utf8_is_exit_2(tmp_path):
    """USD's parse error quotes the bad byte and pxr cannot even print it (its
    ErrorException's str() raises UnicodeDecodeError): still a located refusal."""
    make_stage(tmp_path / "c.usda", shapes=False)
    text = (tmp_path / "c.usda").read_bytes()
    at = text.index(b'def SkelRoot "Char"') + 14
    (tmp_path / "bad.usda").write_bytes(text[:at] + b"\x87" + text[at + 1:])
    from rigc.cli import main

    res = CliRunner().invoke(main, ["import", str(tmp_path / "bad.usda"),
                                    "-o", str(tmp_path / "out.yaml")])
    assert res.exit_code == 2, res.output
    assert "is not a readable USD file (an error quoting bytes that are not UTF-8" in res.output
    assert not (tmp_path / "out.yaml").exists()


def test_an_error_usd_raises_while_reading_values_is_located(tmp_path, monkeypatch):
    """A crate file's values are read lazily: USD's error about a damaged value can come
    from any Get() of the import, long after the stage opened. Simulated here by the skin
    reader raising USD's own ErrorException (Tf.RaiseRuntimeError, as the crate reader
    does), it is the same exit-2 refusal as a file that does not open."""
    from pxr import Tf

    import rigc.io.usd_import as usd_import

    def damaged(*args, **kwargs):
        Tf.RaiseRuntimeError("Corrupt asset: exception thrown unpacking a value")

    make_stage(tmp_path / "c.usdc", shapes=False)
    monkeypatch.setattr(usd_import, "skinned_mesh", damaged)
    with pytest.raises(SpecError) as err:
        import_usd(tmp_path / "c.usdc", tmp_path / "out.yaml")
    assert err.value.exit_code == 2
    assert f"'{tmp_path / 'c.usdc'}' is not a readable USD file" in err.value.message
    assert "Corrupt asset: exception thrown unpacking a value" in err.value.message
    assert not (tmp_path / "out.yaml").exists()


def test_an_animation_sample_for_other_joints_is_exit_2(tmp_path):
    """A SkelAnimation whose translations at one time sample hold one joint fewer than its
    joint order: refused naming the animation (before: numpy's stack raised, exit 3)."""
    stage = make_stage(tmp_path / "c.usda", shapes=False)
    anim = next(UsdSkel.Animation(p) for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    attr = anim.GetTranslationsAttr()
    value = attr.Get(Usd.TimeCode(float(CODES[2])))
    attr.Set(Vt.Vec3fArray(list(value)[:-1]), Usd.TimeCode(float(CODES[2])))
    stage.GetRootLayer().Save()
    with pytest.raises(SpecError) as err:
        import_usd(tmp_path / "c.usda", tmp_path / "out.yaml")
    assert err.value.exit_code == 2
    joints = len(anim.GetJointsAttr().Get())
    assert f"SkelAnimation {anim.GetPrim().GetPath()}: a time sample holds transforms for " \
           f"other than its {joints} joints" in err.value.message


def test_a_face_naming_a_point_the_mesh_lacks_is_exit_2(tmp_path):
    """faceVertexIndices past the mesh's points (before: the OBJ writer's ValueError, exit 3;
    found by fuzzing the numbers of an exported .usda)."""
    stage = make_stage(tmp_path / "c.usda", shapes=False)
    body = UsdGeom.Mesh(stage.GetPrimAtPath("/Char/body"))
    indices = list(body.GetFaceVertexIndicesAttr().Get())
    points = len(body.GetPointsAttr().Get())
    indices[4] = points + 3
    body.GetFaceVertexIndicesAttr().Set(Vt.IntArray(indices))
    stage.GetRootLayer().Save()
    with pytest.raises(SpecError) as err:
        import_usd(tmp_path / "c.usda", tmp_path / "out.yaml")
    assert err.value.exit_code == 2
    assert f"mesh /Char/body: a face names a point outside 0..{points - 1}" in err.value.message
    assert not (tmp_path / "out.yaml").exists()
