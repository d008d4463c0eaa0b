"""USD import (.usda, .usdc, .usd): a UsdSkel scene becomes a rigc spec (usd-core).

Mapping (exact at every time sample; rigc.io.usd_export writes the reverse):
- The one Skeleton: each joint a rigc joint (named by the last element of
  its path, made unique), `segmentScaleCompensate: false`, its rest local
  transform (restTransforms, else derived from the bind pose) as translate,
  jointOrient (xyz Euler) and scale, so rigc's T · JO · R · S is UsdSkel's
  T · R · S.
- The SkelAnimation: translations, rotations and scales keyed at every joint
  time sample (time code c -> frame c · fps / timeCodesPerSecond; fps
  defaults to the stage's timeCodesPerSecond, so frames are time codes),
  linear between them as USD interpolates vectors; rotations as one
  quaternion curve per joint (`rotateInterpolation: quaternion`, slerp, as
  USD interpolates quaternions), through the glTF importer's
  rigc.io.gltf_import.channel_curves (R = JO⁻¹ · Q(t)), so the rig is exact
  between time samples too. Joints the animation does not name keep their rest.
- Each skinned Mesh (jointIndices/jointWeights of any elementSize, vertex
  or constant interpolation, its own joint order or the skeleton's): an OBJ
  of its points taken to skeleton space by geomBindTransform, the weights
  as a dense (V, influences) npz, the skeleton's bind transforms as
  `bindPose`; skinningMethod dualQuaternion maps to rigc's dualQuaternion.
- Its BlendShapes (offsets, pointIndices, inbetweens) as a blendShape listed
  before the skin cluster, weights keyed at the animation's blend-shape
  time samples (linear, as UsdSkel). Deltas go inline or to npz files
  (rigc.io.shape_entries).
- Units: metersPerUnit 0.01 is `units: cm`, 1 is `units: m`, any other is
  converted to metres. A Z-up stage, or a Skeleton prim with a transform of
  its own, gets a root transform `usdRoot` holding (Z-up to Y-up) · the
  skeleton's local-to-world, so rigc's world is UsdSkel's skeleton space
  taken to the world, Y up.

Refused (exit 2, naming the prim): no Skeleton, several Skeletons, a
skinned prim that is not a Mesh, a vertex without weight, a Skeleton's
transform with shear. A layer the file composes (sublayer, reference,
payload) must lie inside the file's folder unless `allow_outside`.
Not imported (noted): unskinned meshes (rigc's own export writes them as
time-sampled points), normals and normal offsets, materials.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_save_npz, atomic_write_text
from rigc.io.clobber import refuse_clobbering
from rigc.io.curve_file import SUFFIX as CURVE_FILE_SUFFIX
from rigc.io.gltf_import import (ANIM_KEYS, MAX_GLTF_BYTES, ImportReport, _clean,
                                 _spec_name, _spec_with_animation, _unique_names,
                                 channel_curves)
from rigc.io.shape_entries import ShapeTarget, target_entries
from rigc.kernels.rotation import decompose_matrix, euler_to_matrix, matrix_to_euler

MAX_USD_BYTES = MAX_GLTF_BYTES  # a USD file, and each layer it composes
Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # (x,y,z)->(x,z,-y)


def _np44(m) -> np.ndarray:
    """Gf.Matrix4d (row vectors) -> (4, 4) column-vector matrix."""
    return np.array(m, dtype=np.float64).reshape(4, 4).T


def _checked_file(path: Path, where: Mark, what: str) -> None:
    try:
        st = os.stat(path)
    except OSError:
        raise SpecError(f"{what} '{path}' not found", where) from None
    if not stat.S_ISREG(st.st_mode):
        raise SpecError(f"{what} '{path}' is not a regular file", where)
    if st.st_size > MAX_USD_BYTES:
        raise SpecError(f"{what} '{path}' is {st.st_size} bytes; rigc reads at most "
                        f"{MAX_USD_BYTES}", where)


def open_stage(path: Path, allow_outside: bool = False):
    """Usd.Stage of `path`, after checking every layer it composes is a regular file inside
    its folder (unless `allow_outside`), layer by layer before USD composes them."""
    from pxr import Sdf, Tf, Usd

    where = Mark(str(path))
    _checked_file(path, where, "USD file")
    root = path.parent.resolve()
    todo, seen = [path.resolve()], set()
    try:
        while todo:
            file = todo.pop()
            if file in seen:
                continue
            seen.add(file)
            layer = Sdf.Layer.FindOrOpen(str(file))
            if layer is None:
                raise SpecError(f"'{file}' is not a readable USD layer", where)
            for asset in layer.GetCompositionAssetDependencies():
                _checked_file(file.parent / asset, where, f"layer '{asset}'")
                dep = (file.parent / asset).resolve()
                if not allow_outside and root not in dep.parents:
                    raise SpecError(f"'{path}': layer '{asset}' (composed by '{file.name}') "
                                    "lies outside the USD file's folder (rigc import "
                                    "--allow-outside reads it anyway)", where)
                todo.append(dep)
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise SpecError(f"'{path}' is not a readable USD file ({str(exc).strip()})",
                        where) from None
    if stage is None:
        raise SpecError(f"'{path}' is not a readable USD file", where)
    return stage


def _skeleton(stage, where: Mark):
    from pxr import Usd, UsdGeom, UsdSkel

    skels = [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdSkel.Skeleton)]
    if not skels:
        raise SpecError(f"'{where.file}' has no UsdSkel Skeleton prim", where)
    if len(skels) > 1:
        paths = ", ".join(str(p.GetPath()) for p in skels)
        raise SpecError(f"'{where.file}' has {len(skels)} Skeletons ({paths}); rigc imports "
                        "one skeleton per spec", where)
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.HasAPI(UsdSkel.BindingAPI) and not prim.IsA(UsdGeom.Mesh) \
                and not prim.IsA(UsdSkel.Skeleton) and UsdSkel.BindingAPI(prim) \
                .GetJointIndicesAttr().HasAuthoredValue():
            raise SpecError(f"'{where.file}': prim {prim.GetPath()} is a skinned "
                            f"{prim.GetTypeName() or 'typeless prim'}; rigc imports skinned "
                            "Meshes only", where)
    return UsdSkel.Skeleton(skels[0])


def _scaled(m: np.ndarray, k: float) -> np.ndarray:
    """A (..., 4, 4) affine matrix with its translation scaled by k (a change of units)."""
    out = np.array(m, dtype=np.float64)
    out[..., :3, 3] *= k
    return out


def import_usd(path: str | Path, out: str | Path, fps: float | None = None,
               allow_outside: bool = False, anim_keys: str = "auto") -> ImportReport:
    """Write a rigc spec (plus OBJ and weights npz per skinned mesh, blend-shape deltas and
    a curve file as needed) for a UsdSkel scene; see the module doc for the mapping."""
    from pxr import Usd, UsdGeom, UsdSkel

    if anim_keys not in ANIM_KEYS:
        raise ValueError(f"anim_keys must be one of {ANIM_KEYS}, got {anim_keys!r}")
    path, out = Path(path), Path(out)
    if out.suffix not in (".yaml", ".yml"):
        raise SpecError(f"import output '{out}' must end in .yaml", Mark("-o"))
    if fps is not None and not fps > 0:
        raise SpecError("--fps must be positive", Mark("--fps"))
    where = Mark(str(path))
    stage = open_stage(path, allow_outside)
    skel = _skeleton(stage, where)
    tcps = float(stage.GetTimeCodesPerSecond())
    fps = float(fps or tcps)
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    units, k = ("cm", 1.0) if abs(mpu - 0.01) < 1e-12 else \
        ("m", 1.0) if abs(mpu - 1.0) < 1e-12 else ("m", mpu)
    report = ImportReport(spec=out, files=[])
    notes = report.notes
    if units == "m" and k != 1.0:
        notes.append(f"metersPerUnit {mpu:g}: converted to metres")
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root.Find(skel.GetPrim())
    if not skel_root:
        raise SpecError(f"'{path}': Skeleton {skel.GetPath()} is not under a SkelRoot", where)
    cache.Populate(skel_root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(skel)
    if not query:
        raise SpecError(f"'{path}': Skeleton {skel.GetPath()} is not valid ({query})", where)
    joints = [str(j) for j in query.GetJointOrder()]
    names = _unique_names([SimpleNamespace(name=j.rsplit("/", 1)[-1]) for j in joints])
    parents = list(query.GetTopology().GetParentIndices())
    z_up = UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    up = Z_UP if z_up else np.eye(4)
    if z_up:
        notes.append("upAxis Z: the rig is turned to rigc's Y up under 'usdRoot'")
    top = _scaled(up @ _np44(UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(
        Usd.TimeCode.EarliestTime())), k)
    rest = np.array([_np44(m) for m in query.ComputeJointLocalTransforms(
        Usd.TimeCode.Default(), atRest=True)]).reshape(-1, 4, 4)
    bind = _scaled(top @ np.array([_np44(m) for m in query.GetJointWorldBindTransforms()])
                   .reshape(-1, 4, 4), k)
    entries, orients, transforms = _joint_entries(names, parents, _scaled(rest, k), path)
    wrapper = not np.allclose(top, np.eye(4), atol=1e-12)
    if wrapper:
        t, rot, s = _trs(top, f"Skeleton {skel.GetPath()}'s transform", path)
        transforms.append({"name": "usdRoot", "translate": _clean(t),
                           "rotate": _clean(np.degrees(matrix_to_euler(rot, "xyz"))),
                           "scale": _clean(s)})
        for e in entries:
            e.setdefault("parent", "usdRoot")
    stem = out.stem
    meshes, deformers, writes, shape_curves = [], [], [], []
    for binding in cache.ComputeSkelBindings(skel_root, Usd.TraverseInstanceProxies()):
        for target in binding.GetSkinningTargets():
            m, d, w, c = _mesh(target, names, joints, bind, top, k, out.parent, stem, path,
                               notes)
            meshes += m
            deformers += d
            writes += w
            shape_curves += c
    skinned = {m["name"] for m in meshes}
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh) and _mesh_name(prim) not in skinned:
            sampled = UsdGeom.Mesh(prim).GetPointsAttr().GetNumTimeSamples() > 0
            notes.append(f"mesh {prim.GetPath()} not imported: it has no skin"
                         + (" (its points are time-sampled, a cache)" if sampled else ""))
    animation, span = _animation(query.GetAnimQuery(), joints, names, orients, shape_curves,
                                 tcps, fps, k, notes)
    for entry in entries:
        if f"{entry['name']}.rotate" in animation:
            entry["rotateInterpolation"] = "quaternion"
    header = {"source": path.name, "rigc": 1, "name": _spec_name(stem), "units": units,
              "fps": fps}
    if span is not None:
        header["frames"] = f"{math.floor(span[0] + 1e-4)}:{math.ceil(span[1] - 1e-4)}"
    sections = {"joints": entries, "transforms": transforms, "meshes": meshes,
                "deformers": deformers}
    text, anim_write = _spec_with_animation(header, sections, animation, anim_keys,
                                            out.parent / f"{stem}{CURVE_FILE_SUFFIX}")
    writes += anim_write
    layers = [Path(layer.realPath) for layer in stage.GetUsedLayers() if layer.realPath]
    refuse_clobbering([("-o", out)] + [(f"-o ({what})", f) for f, what, _ in writes],
                      [(f"a USD layer the import reads ({f.name})", f) for f in layers])
    for file, _, write in writes:
        write()
        report.files.append(file)
    atomic_write_text(out, text)
    report.files.insert(0, out)
    return report


def _trs(m: np.ndarray, what: str, path: Path):
    t, rot, s = decompose_matrix(m)
    if np.max(np.abs(rot * s[None, :] - m[:3, :3])) > 1e-6 * max(1.0, np.abs(s).max()):
        raise SpecError(f"'{path}': {what} has shear, which rigc joints cannot hold",
                        Mark(str(path)))
    return t, rot, s


def _joint_entries(names, parents, rest, path):
    """(joint entries, joint orient rotations (J, 3, 3), []) from rest locals (J, 4, 4)."""
    entries, orients = [], []
    for j, name in enumerate(names):
        t, rot, s = _trs(rest[j], f"joint '{name}''s rest transform", path)
        euler = np.degrees(matrix_to_euler(rot, "xyz"))
        entry = {"name": name}
        if parents[j] >= 0:
            entry["parent"] = names[parents[j]]
        entry.update({"translate": _clean(t), "jointOrient": _clean(euler), "scale": _clean(s),
                      "segmentScaleCompensate": False})
        entries.append(entry)
        orients.append(euler_to_matrix(np.radians(euler), "xyz"))
    return entries, np.array(orients), []


def _mesh_name(prim) -> str:
    return _unique_names([SimpleNamespace(name=prim.GetName())])[0]


def _mesh(target, names, joints, bind, top, k, folder, stem, path, notes):
    """(mesh entries, deformer entries, writes, [(deformer, [(target, anim token)])]) for one
    skinning target; nothing is written until the import has checked every file."""
    from functools import partial

    from pxr import UsdGeom, UsdSkel

    from rigc.io.meshio import write_mesh

    prim = target.GetPrim()
    where = Mark(str(path))
    name = _mesh_name(prim)
    geom = UsdGeom.Mesh(prim)
    points = np.array(geom.GetPointsAttr().Get(), dtype=np.float64).reshape(-1, 3)
    count = len(points)
    g = top @ _scaled(_np44(target.GetGeomBindTransform()), k)
    rest = points * k @ g[:3, :3].T + g[:3, 3]
    faces = _triangles(geom, prim, path)
    order = target.GetJointOrder()
    local = [str(j) for j in order] if order else joints
    index_of = {j: i for i, j in enumerate(joints)}
    missing = [j for j in local if j not in index_of]
    if missing:
        raise SpecError(f"'{path}': mesh {prim.GetPath()} names joints the Skeleton does not "
                        f"have: {', '.join(missing[:5])}", where)
    influences = [names[index_of[j]] for j in local]
    found = target.ComputeVaryingJointInfluences(count)
    if not found:
        raise SpecError(f"'{path}': mesh {prim.GetPath()} has no readable jointIndices/"
                        "jointWeights", where)
    idx = np.array(found[0], dtype=np.int64).reshape(count, -1)
    wts = np.array(found[1], dtype=np.float64).reshape(count, -1)
    if idx.size and (idx.min() < 0 or idx.max() >= len(local)):
        raise SpecError(f"'{path}': mesh {prim.GetPath()} has a joint index out of range", where)
    dense = np.zeros((count, len(local)))
    np.add.at(dense, (np.repeat(np.arange(count), idx.shape[1]), idx.reshape(-1)), wts.reshape(-1))
    sums = dense.sum(axis=1)
    if np.any(sums <= 0):
        raise SpecError(f"'{path}': {int((sums <= 0).sum())} of {count} vertices of mesh "
                        f"{prim.GetPath()} have no skin weight", where)
    if float(np.max(np.abs(sums - 1.0))) > 1e-6:
        notes.append(f"mesh {prim.GetPath()}: weights renormalised (sums were up to "
                     f"{float(np.max(np.abs(sums - 1.0))):.2g} from 1)")
    if target.IsRigidlyDeformed():
        notes.append(f"mesh {prim.GetPath()}: constant (rigid) joint influences given to "
                     "every vertex")
    obj = folder / f"{stem}.{name}.obj"
    npz = folder / f"{stem}.{name}.weights.npz"
    writes = [(obj, "mesh", partial(write_mesh, obj, rest, faces, None)),
              (npz, "weights", partial(atomic_save_npz, npz, {"weights": dense}))]
    used = int(max(1, (dense > 0).sum(axis=1).max()))
    skin = {"type": "skinCluster", "mesh": name, "influences": influences,
            "weights": {"file": npz.name}, "maxInfluences": min(16, used),
            "bindPose": {n: [_clean(r) for r in bind[index_of[j]]]
                         for n, j in zip(influences, local)}}
    if str(target.GetSkinningMethod()) == "dualQuaternion":
        skin["method"] = "dualQuaternion"
    if used > 16:
        notes.append(f"mesh {prim.GetPath()}: vertices with {used} influences kept to rigc's "
                     "16 strongest")
    shapes, curves, shape_writes = _blend_shapes(target, prim, name, count, g[:3, :3] * k,
                                                 folder, stem, path, notes)
    return [{"name": name, "file": obj.name}], shapes + [skin], writes + shape_writes, curves


def _triangles(geom, prim, path) -> np.ndarray:
    """(F, 3) faces: polygons fanned from their first vertex (points unchanged)."""
    counts = np.array(geom.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    flat = np.array(geom.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    if counts.sum() != len(flat) or np.any(counts < 3):
        raise SpecError(f"'{path}': mesh {prim.GetPath()} has inconsistent faceVertexCounts "
                        "and faceVertexIndices", Mark(str(path)))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris = [[flat[s], flat[s + i], flat[s + i + 1]] for s, n in zip(starts, counts)
            for i in range(1, n - 1)]
    return np.array(tris, dtype=np.int64).reshape(-1, 3)


def _blend_shapes(target, prim, mesh, count, linear, folder, stem, path, notes):
    """([blendShape entry] or [], [(deformer, [(target name, anim token)])], writes) for a
    mesh's BlendShapes; `linear` (3, 3) takes mesh-space offsets to the rig's space."""
    from pxr import UsdSkel

    if not target.HasBlendShapes():
        return [], [], []
    binding = UsdSkel.BindingAPI(prim)
    tokens = [str(t) for t in binding.GetBlendShapesAttr().Get()]
    paths = binding.GetBlendShapeTargetsRel().GetTargets()
    if len(tokens) != len(paths):
        raise SpecError(f"'{path}': mesh {prim.GetPath()} has {len(tokens)} skel:blendShapes but "
                        f"{len(paths)} blend-shape targets", Mark(str(path)))
    names = _unique_names([SimpleNamespace(name=t) for t in tokens])
    names = [n if n != "envelope" else "envelope_" for n in names]
    targets = []
    for name, shape_path in zip(names, paths):
        shape = UsdSkel.BlendShape(prim.GetStage().GetPrimAtPath(shape_path))
        if not shape:
            raise SpecError(f"'{path}': blend-shape target {shape_path} of mesh "
                            f"{prim.GetPath()} is not a BlendShape", Mark(str(path)))
        rows = shape.GetPointIndicesAttr().Get()

        def dense(offsets, what):
            off = np.array(offsets, dtype=np.float64).reshape(-1, 3) @ linear.T
            at = np.arange(count) if rows is None or len(rows) == 0 else \
                np.array(rows, dtype=np.int64)
            if len(at) != len(off) or (len(at) and (at.min() < 0 or at.max() >= count)):
                raise SpecError(f"'{path}': {what} of {shape_path} do not fit its pointIndices "
                                f"and mesh {prim.GetPath()}'s {count} points", Mark(str(path)))
            out = np.zeros((count, 3))
            out[at] = off
            return out

        inbetweens = sorted((float(ib.GetWeight()), dense(ib.GetOffsets(), f"inbetween "
                                                          f"{ib.GetAttr().GetName()}"))
                            for ib in shape.GetInbetweens())
        targets.append(ShapeTarget(name=name, delta=dense(shape.GetOffsetsAttr().Get(), "offsets"),
                              inbetweens=inbetweens))
        if any(ib.GetNormalOffsets() for ib in shape.GetInbetweens()) or \
                shape.GetNormalOffsetsAttr().HasAuthoredValue():
            notes.append(f"{shape_path}: normal offsets not imported (rigc has no normals)")
    deformer = f"{mesh}_blendShape"
    entries, writes = target_entries(targets, mesh, folder, stem)
    curves = [(deformer, list(zip(names, tokens)))]
    return [{"type": "blendShape", "name": deformer, "mesh": mesh, "targets": entries}], \
        curves, writes


def _animation(anim, joints, names, orients, shape_curves, tcps, fps, k, notes):
    """({address: (keys, rules)}, (first, last frame) or None) of the SkelAnimation; a
    joint's rotations are one quaternion curve on its `rotate` (slerp between samples,
    as USD interpolates quaternions)."""
    from pxr import Usd

    animation: dict = {}
    if not anim:
        if shape_curves:
            notes.append("no SkelAnimation: blend-shape weights stay 0")
        return animation, None
    codes = np.array(anim.GetJointTransformTimeSamples(), dtype=np.float64)
    order = [str(j) for j in anim.GetJointOrder()]
    index_of = {j: i for i, j in enumerate(joints)}
    lo, hi = math.inf, -math.inf
    times = [Usd.TimeCode(float(c)) for c in codes] or [Usd.TimeCode.Default()]
    comps = [anim.ComputeJointLocalTransformComponents(t) for t in times]
    if not len(codes):  # not time-sampled: the animation's values hold at every time
        codes = np.zeros(1)
    if order and comps[0] and len(comps[0][0]) == len(order):
        seconds = codes / tcps
        # (F, A, 3|4|3) in the animation's joint order; numpy reads Quatf as (x, y, z, w)
        T, Q, S = (np.stack([np.array(c[i], dtype=np.float64) for c in comps])
                   for i in range(3))
        scaled = bool(len(S) > 1 and np.any(S != S[:1]))
        for a, joint in enumerate(order):
            if joint not in index_of:
                continue
            j = index_of[joint]
            for p, values in (("translation", T[:, a]), ("rotation", Q[:, a]),
                              ("scale", S[:, a])):
                curves = channel_curves(seconds, values, "LINEAR", p, fps, False, orients[j],
                                        np.eye(3), "xyz", k, notes, f"'{names[j]}' {p}")
                for attr, c in curves.items():
                    animation[f"{names[j]}.{attr}"] = c
        if scaled:
            notes.append("animated joint scales are half floats in USD: between time samples "
                         "USD rounds the interpolated scale to a half float (up to 2^-11 "
                         "relative), rigc interpolates them in float64")
        if len(times) > 1 or times[0] != Usd.TimeCode.Default():
            lo, hi = codes[0] * fps / tcps, codes[-1] * fps / tcps
        skipped = [j for j in order if j not in index_of]
        if skipped:
            notes.append(f"SkelAnimation joints not in the Skeleton (ignored): "
                         f"{', '.join(skipped[:5])}")
    shape_codes = np.array(anim.GetBlendShapeWeightTimeSamples(), dtype=np.float64)
    tokens = [str(t) for t in anim.GetBlendShapeOrder()]
    if shape_curves and len(shape_codes):
        weights = np.array([np.array(anim.ComputeBlendShapeWeights(Usd.TimeCode(float(c))))
                            for c in shape_codes], dtype=np.float64).reshape(len(shape_codes), -1)
        frames = shape_codes * fps / tcps
        for deformer, pairs in shape_curves:
            for target, token in pairs:
                if token in tokens:
                    keys = np.column_stack([frames, weights[:, tokens.index(token)]])
                    animation[f"{deformer}.{target}"] = (keys, {"tangents": "linear"})
        lo, hi = min(lo, frames[0]), max(hi, frames[-1])
    elif shape_curves and tokens:
        w = np.array(anim.ComputeBlendShapeWeights(Usd.TimeCode.Default()), dtype=np.float64)
        for deformer, pairs in shape_curves:
            for target, token in pairs:
                if token in tokens and len(w) == len(tokens):
                    animation[f"{deformer}.{target}"] = (
                        np.array([[0.0, w[tokens.index(token)]]]), {"tangents": "linear"})
    return animation, (lo, hi) if lo <= hi else None
