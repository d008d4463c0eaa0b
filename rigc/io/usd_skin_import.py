"""One skinned USD Mesh as rigc spec entries: an OBJ in skeleton space, its weights, a
skinCluster with the skeleton's bind pose, and its BlendShapes as a blendShape listed
before it (see rigc.io.usd_import for the whole mapping).

Points p become `top · geomBindTransform · p` (top: the stage's up axis and the
Skeleton prim's transform, rigc.io.usd_import), so rigc's skinning
Σ w · World · bindPose⁻¹ · rest is UsdSkel's taken to the world. Blend-shape
offsets take the same linear map. jointIndices/jointWeights are read through
UsdSkel's SkinningQuery, which expands constant (rigid) influences to every
point and gives the mesh's own joint order.
"""

from __future__ import annotations

from functools import partial
from types import SimpleNamespace

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_save_npz
from rigc.io.gltf_import import _clean, _unique_names
from rigc.io.shape_entries import ShapeTarget, target_entries
from rigc.io.usd_stage import np44, scaled


def mesh_name(prim) -> str:
    return _unique_names([SimpleNamespace(name=prim.GetName())])[0]


def skinned_mesh(target, names, joints, bind, top, k, folder, stem, path, notes):
    """(mesh entries, deformer entries, writes, [(deformer, [(target, anim token)])]) for one
    skinning target; nothing is written until the import has checked every file."""
    from pxr import UsdGeom

    from rigc.io.meshio import write_mesh

    prim = target.GetPrim()
    where = Mark(str(path))
    name = mesh_name(prim)
    geom = UsdGeom.Mesh(prim)
    points = np.array(geom.GetPointsAttr().Get(), dtype=np.float64).reshape(-1, 3)
    count = len(points)
    g = top @ scaled(np44(target.GetGeomBindTransform()), k)
    rest = points * k @ g[:3, :3].T + g[:3, 3]
    faces = _triangles(geom, prim, count, path)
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


def _triangles(geom, prim, count: int, path) -> np.ndarray:
    """(F, 3) faces of a mesh of `count` points: polygons fanned from their first vertex
    (points unchanged); refused unless the polygons have 3 or more corners, the counts
    add up to the indices, and every index names one of its points."""
    counts = np.array(geom.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    flat = np.array(geom.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    if counts.sum() != len(flat) or np.any(counts < 3) or not len(flat):
        raise SpecError(f"'{path}': mesh {prim.GetPath()} has inconsistent faceVertexCounts "
                        "and faceVertexIndices", Mark(str(path)))
    if flat.min() < 0 or flat.max() >= count:
        raise SpecError(f"'{path}': mesh {prim.GetPath()}: a face names a point outside "
                        f"0..{count - 1}", Mark(str(path)))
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
        at = np.arange(count) if rows is None or len(rows) == 0 else np.array(rows, np.int64)
        where = f"{shape_path} (mesh {prim.GetPath()}, {count} points)"
        inbetweens = sorted((float(ib.GetWeight()),
                             _dense(ib.GetOffsets(), at, count, linear,
                                    f"inbetween {ib.GetAttr().GetName()} of {where}", path))
                            for ib in shape.GetInbetweens())
        delta = _dense(shape.GetOffsetsAttr().Get(), at, count, linear, f"offsets of {where}",
                       path)
        targets.append(ShapeTarget(name=name, delta=delta, inbetweens=inbetweens))
        if any(ib.GetNormalOffsets() for ib in shape.GetInbetweens()) or \
                shape.GetNormalOffsetsAttr().HasAuthoredValue():
            notes.append(f"{shape_path}: normal offsets not imported (rigc has no normals)")
    deformer = f"{mesh}_blendShape"
    entries, writes = target_entries(targets, mesh, folder, stem)
    curves = [(deformer, list(zip(names, tokens)))]
    return [{"type": "blendShape", "name": deformer, "mesh": mesh, "targets": entries}], \
        curves, writes


def _dense(offsets, at: np.ndarray, count: int, linear: np.ndarray, what: str,
           path) -> np.ndarray:
    """(count, 3) deltas in the rig's space from a shape's offsets at points `at` (K,)."""
    off = np.array(offsets if offsets is not None else [], dtype=np.float64).reshape(-1, 3)
    if len(at) != len(off) or (len(at) and (at.min() < 0 or at.max() >= count)):
        raise SpecError(f"'{path}': the {what} do not fit its pointIndices", Mark(str(path)))
    out = np.zeros((count, 3))
    out[at] = off @ linear.T
    return out
