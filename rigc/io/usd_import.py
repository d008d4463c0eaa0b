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

Refused (exit 2, naming the prim; rigc.io.usd_stage, rigc.io.usd_skin_import):
no Skeleton, several Skeletons, a skinned prim that is not a Mesh, a vertex
without weight, a Skeleton's transform with shear. A layer the file composes (sublayer, reference,
payload) must lie inside the file's folder unless `allow_outside`.
Not imported (noted): unskinned meshes (rigc's own export writes them as
time-sampled points), normals and normal offsets, materials.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_write_text
from rigc.io.clobber import refuse_clobbering
from rigc.io.crash_isolated import read_isolated
from rigc.io.curve_file import SUFFIX as CURVE_FILE_SUFFIX
from rigc.io.gltf_import import (ANIM_KEYS, ImportReport, _clean, _spec_name,
                                 _spec_with_animation, _unique_names, channel_curves)
from rigc.io.usd_skin_import import mesh_name, skinned_mesh
from rigc.io.usd_stage import find_skeleton, np44, open_stage, scaled, usd_read_errors
from rigc.kernels.rotation import decompose_matrix, euler_to_matrix, matrix_to_euler

Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # (x,y,z)->(x,z,-y)


def import_usd(path: str | Path, out: str | Path, fps: float | None = None,
               allow_outside: bool = False, anim_keys: str = "auto") -> ImportReport:
    """Write a rigc spec (plus OBJ and weights npz per skinned mesh, blend-shape deltas and
    a curve file as needed) for a UsdSkel scene; see the module doc for the mapping. A
    damaged file is a located SpecError wherever USD finds the damage (usd_read_errors),
    and where USD's crate reader would crash on it, since the import runs in a forked child
    (rigc.io.crash_isolated)."""
    path = Path(path)
    return read_isolated(path, "USD", _import_usd_located, path, out, fps, allow_outside,
                         anim_keys)


def _import_usd_located(path: Path, out, fps, allow_outside: bool, anim_keys: str):
    with usd_read_errors(path):
        return _import_usd(path, out, fps, allow_outside, anim_keys)


def _import_usd(path: str | Path, out: str | Path, fps: float | None, allow_outside: bool,
                anim_keys: str) -> ImportReport:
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
    skel = find_skeleton(stage, where)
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
    top = scaled(up @ np44(UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(
        Usd.TimeCode.EarliestTime())), k)
    rest = np.array([np44(m) for m in query.ComputeJointLocalTransforms(
        Usd.TimeCode.Default(), atRest=True)]).reshape(-1, 4, 4)
    bind = scaled(top @ np.array([np44(m) for m in query.GetJointWorldBindTransforms()])
                   .reshape(-1, 4, 4), k)
    entries, orients, transforms = _joint_entries(names, parents, scaled(rest, k), path)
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
            m, d, w, c = skinned_mesh(target, names, joints, bind, top, k, out.parent, stem, path,
                               notes)
            meshes += m
            deformers += d
            writes += w
            shape_curves += c
    skinned = {m["name"] for m in meshes}
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh) and mesh_name(prim) not in skinned:
            sampled = UsdGeom.Mesh(prim).GetPointsAttr().GetNumTimeSamples() > 0
            notes.append(f"mesh {prim.GetPath()} not imported: it has no skin"
                         + (" (its points are time-sampled, a cache)" if sampled else ""))
    animation, span = _animation(query.GetAnimQuery(), joints, names, orients, shape_curves,
                                 tcps, fps, k, notes, path)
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


def _animation(anim, joints, names, orients, shape_curves, tcps, fps, k, notes, path):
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
        if any(len(part) != len(order) for c in comps for part in c):
            raise SpecError(f"'{path}': SkelAnimation {anim.GetPrim().GetPath()}: a time sample "
                            f"holds transforms for other than its {len(order)} joints",
                            Mark(str(path)))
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
