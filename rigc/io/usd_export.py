"""USD export (.usda text, .usdc crate; .usd = crate) with usd-core's UsdSkel.

Stage layout, in spec units (metersPerUnit says which), Y up, one time code
per frame (timeCodesPerSecond = fps, so frame f is at f / fps seconds):

    /<rig> (SkelRoot)
        Skeleton (Skeleton: every transform node, paths parent/child,
                  bind = each influence's bind matrix, rest = first frame)
            Animation (SkelAnimation: local TRS per frame, blend-shape weights)
        Geometry (Scope)
            <mesh> (Mesh + SkelBindingAPI: joints, jointIndices/jointWeights,
                    identity geomBindTransform; BlendShapes as children; a mesh
                    without a skin instead has time-sampled points, rigc's output)

The meshes have a scope of their own so that no mesh name can take the
Skeleton's path (a mesh named `Skeleton` once replaced it).

UsdSkel's own linear blend skinning of this stage reproduces rigc's output
at every exported frame; SkelAnimation stores scales as half floats (up to
2^-11 relative), which the lossy report measures (rigc.io.usd_loss). A mesh
without a skin is written as rigc's own points per time code, so nothing of
its deformers is left out.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from rigc.errors import EvalError, Mark, SpecError
from rigc.io.atomic import atomic_write_bytes
from rigc.io.rigview import RigExport
from rigc.io.usd_loss import half_scale_loss

METERS_PER_UNIT = {"cm": 0.01, "m": 1.0}


def _matrices(m: np.ndarray):
    """(N,4,4) column-vector matrices -> VtMatrix4dArray (USD uses row vectors)."""
    from pxr import Gf, Vt

    return Vt.Matrix4dArray([Gf.Matrix4d(*x.T.reshape(-1).tolist()) for x in m])


def build_stage(rig: RigExport):
    """An in-memory Usd.Stage holding `rig`."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, METERS_PER_UNIT[rig.units])
    stage.SetTimeCodesPerSecond(rig.fps)
    stage.SetFramesPerSecond(rig.fps)
    stage.SetStartTimeCode(float(rig.frames[0]))
    stage.SetEndTimeCode(float(rig.frames[-1]))
    root = UsdSkel.Root.Define(stage, f"/{rig.name}")
    stage.SetDefaultPrim(root.GetPrim())

    paths = {}
    for n in rig.nodes:
        p = rig.parents[n]
        paths[n] = n if p is None else f"{paths[p]}/{n}"
    joints = Vt.TokenArray([paths[n] for n in rig.nodes])
    skel = UsdSkel.Skeleton.Define(stage, f"/{rig.name}/Skeleton")
    skel.CreateJointsAttr(joints)
    skel.CreateJointNamesAttr(Vt.TokenArray(rig.nodes))
    bind = np.stack([rig.world[n][0] for n in rig.nodes])
    seen: dict[str, np.ndarray] = {}
    for mesh in rig.meshes:
        if mesh.skin is None:
            continue
        for name, inv in zip(mesh.skin.influences, mesh.skin.bind_inverse):
            m = np.linalg.inv(inv)
            if name in seen and not np.allclose(seen[name], m, atol=1e-9):
                rig.lossy.append(f"mesh '{mesh.name}': joint '{name}' has a different bind "
                                 "matrix than in another mesh; USD keeps one per skeleton")
                continue
            seen[name] = m
            bind[rig.nodes.index(name)] = m
    skel.CreateBindTransformsAttr(_matrices(bind))
    trs = rig.local_trs()
    rest = []
    for n in rig.nodes:
        t, q, s = trs[n]
        m = np.eye(4)
        m[:3, :3] = _quat_matrix(q[0]) * s[0][None, :]
        m[:3, 3] = t[0]
        rest.append(m)
    skel.CreateRestTransformsAttr(_matrices(np.array(rest)))
    scale_loss = half_scale_loss(rig, trs)
    if scale_loss is not None:
        rig.lossy.append(scale_loss)

    anim = UsdSkel.Animation.Define(stage, f"/{rig.name}/Skeleton/Animation")
    anim.CreateJointsAttr(joints)
    t_attr, r_attr, s_attr = (anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(),
                              anim.CreateScalesAttr())
    T = np.stack([trs[n][0] for n in rig.nodes], axis=1).astype(np.float32)
    Q = np.stack([trs[n][1] for n in rig.nodes], axis=1)
    S = np.stack([trs[n][2] for n in rig.nodes], axis=1).astype(np.float16)
    _check_half(S, rig)
    for f, frame in enumerate(rig.frames):
        code = Usd.TimeCode(float(frame))
        t_attr.Set(Vt.Vec3fArray.FromNumpy(T[f]), code)
        r_attr.Set(Vt.QuatfArray([Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2]))
                                  for q in Q[f]]), code)
        s_attr.Set(Vt.Vec3hArray.FromNumpy(S[f]), code)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()])

    shape_names: list[str] = []
    shape_weights: list[np.ndarray] = []
    UsdGeom.Scope.Define(stage, f"/{rig.name}/Geometry")
    for mesh in rig.meshes:
        if mesh.skin is None and mesh.loss in rig.lossy:  # written as time-sampled points
            rig.lossy.remove(mesh.loss)
        _mesh(stage, rig, mesh, skel, paths, shape_names, shape_weights)
    if shape_names:
        anim.CreateBlendShapesAttr(Vt.TokenArray(shape_names))
        w_attr = anim.CreateBlendShapeWeightsAttr()
        W = np.concatenate(shape_weights, axis=1).astype(np.float32)
        for f, frame in enumerate(rig.frames):
            w_attr.Set(Vt.FloatArray.FromNumpy(W[f]), Usd.TimeCode(float(frame)))
    return stage


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    from rigc.kernels.rotation import quat_to_matrix

    return quat_to_matrix(q)


def _mesh(stage, rig, mesh, skel, paths, shape_names, shape_weights) -> None:
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

    geom = UsdGeom.Mesh.Define(stage, f"/{rig.name}/Geometry/{mesh.name}")
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(mesh.rest.astype(np.float32)))
    geom.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(mesh.faces)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray(mesh.faces.reshape(-1).tolist()))
    geom.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    extent = np.concatenate([mesh.final.min(axis=(0, 1)), mesh.final.max(axis=(0, 1))])
    geom.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*extent[:3]), Gf.Vec3f(*extent[3:])]))
    if mesh.uvs is not None:
        st = UsdGeom.PrimvarsAPI(geom).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                     UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.uvs.astype(np.float32)))
    if mesh.skin is None:  # not skinned: its points are the cache, per time code
        attr = geom.GetPointsAttr()
        for f, frame in enumerate(rig.frames):
            attr.Set(Vt.Vec3fArray.FromNumpy(mesh.final[f].astype(np.float32)),
                     Usd.TimeCode(float(frame)))
        return
    binding = UsdSkel.BindingAPI.Apply(geom.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    skin = mesh.skin
    binding.CreateJointsAttr(Vt.TokenArray([paths[n] for n in skin.influences]))
    k = skin.index.shape[1]
    binding.CreateJointIndicesPrimvar(False, k).Set(
        Vt.IntArray(np.where(skin.weight > 0, skin.index, 0).reshape(-1).tolist()))
    binding.CreateJointWeightsPrimvar(False, k).Set(
        Vt.FloatArray.FromNumpy(skin.weight.reshape(-1).astype(np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    if mesh.morph_names:
        targets = []
        for name, delta in zip(mesh.morph_names, mesh.morph_deltas):
            token = f"{mesh.name}_{name}" if len(rig.meshes) > 1 else name
            token = "".join(c if c.isalnum() or c == "_" else "_" for c in token)
            shape = UsdSkel.BlendShape.Define(stage, geom.GetPath().AppendChild(token))
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(delta.astype(np.float32)))
            shape.CreatePointIndicesAttr(Vt.IntArray(list(range(len(delta)))))
            targets.append(shape.GetPath())
            shape_names.append(token)
        binding.CreateBlendShapesAttr(Vt.TokenArray(shape_names[-len(targets):]))
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
        shape_weights.append(mesh.morph_weights)


def export_usd(rig: RigExport, path: str | Path) -> None:
    """Write `rig` to .usda (text) or .usdc/.usd (binary crate), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".usda", ".usdc", ".usd"):
        raise SpecError(f"'{path}': a USD file ends in .usda, .usdc or .usd", Mark("-o"))
    stage = build_stage(rig)
    if suffix == ".usda":
        atomic_write_bytes(path, stage.GetRootLayer().ExportToString().encode("utf-8"))
        return
    try:  # USD writes crates only to a named file: a hidden one beside the target
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix, dir=path.parent)
    except OSError as exc:  # name the target, not the temporary
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    os.close(fd)
    try:
        if not stage.GetRootLayer().Export(tmp, args={"format": "usdc"}):
            raise OSError(f"USD could not write '{path}'")
        atomic_write_bytes(path, Path(tmp).read_bytes())
    finally:
        Path(tmp).unlink(missing_ok=True)


def _check_half(scales: np.ndarray, rig) -> None:
    """UsdSkel stores joint scales as half floats (|x| <= 65504): beyond is inf once stored.
    `scales`: (F, J, 3) float16, joints in rig.nodes order."""
    bad = ~np.isfinite(scales).all(axis=2)
    if bad.any():
        f, j = np.argwhere(bad)[0]
        raise EvalError(f"scale of '{rig.nodes[j]}' is beyond half-float range (±65504, how "
                        f"UsdSkel stores joint scales) at frame {rig.frames[f]:g}")
