"""Skin clusters: skinning of a mesh by joints (and later other influences).

`method`: linear (LBS, the hot path), dualQuaternion (rigc.kernels.skin_dq:
no candy-wrapper collapse under twist, but a jump where the relative roll
between two influences of a vertex passes 180°), or weightBlended: per
vertex (1 - b)·linear + b·dualQuaternion, with b from `blendWeights` (a
number for every vertex, [[vertex, value], ...] with 0 elsewhere, or
{file: x.npz} holding a (V,) array `blend`), values in [0, 1].

`mirror: {mesh: other}`: the per-vertex weights (lists, npz or deformerWeights
files, per-vertex blendWeights) are given for another mesh and carried through
the vertex symmetry map (rigc.nodes.symmetry); auto and chain weights are
computed on the mesh itself, so they need no map.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.kernels import weights as wk
from rigc.nodes.registry import NodeKind
from rigc.nodes.symmetry import MirrorMap, VertexMirror, vertex_map, vertex_mirror
from rigc.ops.meshes import MeshSourceOp
from rigc.ops.skin_cluster import SkinClusterOp
from rigc.spec.base import Identifier, NamePattern, StrictModel, _list_to_tuple
from rigc import slots

Pair = Annotated[tuple[int, float], BeforeValidator(_list_to_tuple)]
Row4 = Annotated[tuple[float, float, float, float], BeforeValidator(_list_to_tuple)]
Matrix4 = Annotated[tuple[Row4, Row4, Row4, Row4], BeforeValidator(_list_to_tuple)]


class WeightsFile(StrictModel):
    """An npz with `weights`: dense (V, influences) in the order of `influences`; or a
    Maya deformerWeights .xml (rigc.io.deformer_weights) whose sources name influences."""

    file: str


class ChainWeights(StrictModel):
    """Linear falloff between consecutive joints of a chain (two influences per vertex)."""

    along: list[NamePattern] = Field(min_length=1)  # names or wildcards; 2+ joints


class AutoWeights(StrictModel):
    """Inverse-distance falloff from each influence's bone segment (1/d^power)."""

    auto: Literal[True] = True
    power: float = Field(4.0, gt=0, le=32)


InlineWeights = dict[Identifier, float | list[Pair]]


class BlendWeightsFile(StrictModel):
    """An npz with `blend`: (V,) per-vertex DQ blend weights in [0, 1]."""

    file: str


BlendWeights = float | list[Pair] | BlendWeightsFile


class SkinClusterSpec(StrictModel):
    type: Literal["skinCluster"]
    name: Identifier | None = None  # default: <mesh>_skinCluster
    mesh: Identifier
    influences: list[NamePattern] = Field(min_length=1)  # names or wildcards (arm_*)
    method: Literal["linear", "dualQuaternion", "weightBlended"] = "linear"
    blendWeights: BlendWeights | None = None  # weightBlended only
    weights: Literal["auto"] | AutoWeights | ChainWeights | WeightsFile | InlineWeights = "auto"
    maxInfluences: int = Field(4, ge=1, le=16)
    envelope: float = 1.0
    bindPose: dict[Identifier, Matrix4] | None = None  # world matrices at bind (default: rest)
    mirror: VertexMirror | None = None  # per-vertex weights are another mesh's (symmetry map)


def _name(item: SkinClusterSpec) -> str:
    return item.name or f"{item.mesh}_skinCluster"


def declare(item: SkinClusterSpec, b: Builder) -> None:
    b.add_node(NodeInfo(name=_name(item), kind="skinCluster", mark=b.mark(item, "type"),
                        attrs={"envelope": AttrDef(default=item.envelope)}))


def lower(item: SkinClusterSpec, b: Builder) -> None:
    mesh = b.mesh(item.mesh, b.mark(item, "mesh"))
    infl = []
    for name, mark in b.expand_names(item.influences, lambda i: b.mark(item, "influences", i),
                                     "influence"):
        b.node(name, mark, transform=True, what="influence")
        if name in infl:
            raise SpecError(f"influence '{name}' is listed twice", mark)
        infl.append(name)
    per_vertex = isinstance(item.weights, (WeightsFile, dict)) or isinstance(
        item.blendWeights, (list, BlendWeightsFile))
    vmap = vertex_map(b, item.mirror if per_vertex else None, mesh, b.mark(item, "mirror"))
    dense = _dense_weights(item, b, vmap, infl)
    missing = int((dense.sum(axis=1) <= 0).sum())
    if missing:
        raise SpecError(f"{missing} of {len(dense)} vertices of mesh '{item.mesh}' have no skin "
                        "weight", b.mark(item, "weights"))
    index, weight = wk.top_k(dense, item.maxInfluences)
    bind = []
    for name in infl:
        if item.bindPose is not None and name in item.bindPose:
            bind.append(np.array(item.bindPose[name], dtype=np.float64))
        else:
            bind.append(b.rest_world[name])
    bind = np.array(bind)
    if item.bindPose is not None:
        for name in item.bindPose:
            if name not in infl:
                raise SpecError(f"bindPose names '{name}', which is not an influence",
                                b.mark(item, "bindPose", name, key=True))
    if np.any(np.abs(np.linalg.det(bind[:, :3, :3])) < 1e-12):
        raise SpecError("a bind matrix is singular", b.mark(item, "influences"))
    name = _name(item)
    src, dst = b.push_deformer(item.mesh, name)
    published = b.state.get("bind_slots", {})  # node -> slot of its per-frame bind matrix
    dynamic = [i for i, n in enumerate(infl)
               if n in published and not (item.bindPose and n in item.bindPose)]
    binds = [published[infl[i]] for i in dynamic]
    b.emit(SkinClusterOp(label=f"skinCluster {name}", inputs=(src, slots.attribute(name, "envelope"),
                                                                *[b.world(n) for n in infl],
                                                                *binds),
                         outputs=(dst,), origin=b.origin(b.mark(item, "type")),
                         bind_inverse=np.linalg.inv(bind),
                         dynamic_bind=np.array(dynamic, dtype=np.int64) if dynamic else None,
                         index=index, weight=weight,
                         method=item.method, blend=_blend_weights(item, b, vmap),
                         moving_points=any(src in op.outputs and not isinstance(op, MeshSourceOp)
                                           for op in b.ops)))


def _blend_weights(item: SkinClusterSpec, b: Builder, vmap: MirrorMap) -> np.ndarray | None:
    """(V,) weightBlended blend values, or None for the other methods (given for
    vmap.source's vertices, carried to the mesh's)."""
    given = item.blendWeights
    if item.method != "weightBlended":
        if given is not None:
            raise SpecError(f"blendWeights is only used by method weightBlended (this skin "
                            f"cluster's method is {item.method})", b.mark(item, "blendWeights"))
        return None
    mark = b.mark(item, "blendWeights") if given is not None else b.mark(item, "method")
    if given is None:
        raise SpecError("method weightBlended needs blendWeights (0 = linear, 1 = dual "
                        "quaternion, per vertex)", mark)
    count = len(vmap.source.rest)
    if isinstance(given, BlendWeightsFile):
        blend = _blend_file(given.file, b, mark, count)
    elif isinstance(given, float | int):
        blend = np.full(count, float(given))
    else:
        blend = np.zeros(count)
        for k, (vertex, value) in enumerate(given):
            if not 0 <= vertex < count:
                raise SpecError(f"vertex {vertex} is out of range: mesh '{item.mesh}' has "
                                f"{count} vertices", b.mark(item, "blendWeights", k))
            blend[vertex] = value
    if not np.isfinite(blend).all() or (blend < 0).any() or (blend > 1).any():
        raise SpecError("blendWeights must be between 0 and 1", mark)
    return vmap.values(blend)


def _blend_file(name: str, b: Builder, mark, count: int) -> np.ndarray:
    from rigc.io.npzdata import read_npz

    blend = read_npz(b.resolve_file(name, mark), name, ("blend",), mark)["blend"] * 1.0
    if blend.shape != (count,):
        raise SpecError(f"blendWeights file '{name}' has shape {blend.shape}; the mesh needs "
                        f"({count},) (one value per vertex)", mark)
    return blend


def _dense_weights(item: SkinClusterSpec, b: Builder, vmap: MirrorMap,
                   infl: list[str]) -> np.ndarray:
    """(V, influences) weights from the spec's rule, normalised later; per-vertex data is
    given for vmap.source's vertices and carried to the mesh's."""
    mesh = b.meshes[item.mesh]
    points = mesh.rest
    w = item.weights
    mark = b.mark(item, "weights")
    if w == "auto" or isinstance(w, AutoWeights):
        power = w.power if isinstance(w, AutoWeights) else 4.0
        return wk.auto_weights(points, [_segment(b, n) for n in infl], power)
    if isinstance(w, ChainWeights):
        along = b.expand_names(w.along, lambda i: b.mark(item, "weights", "along", i), "joint")
        if len(along) < 2:
            raise SpecError(f"chain weights run along at least 2 joints; 'along' names "
                            f"{len(along)}", b.mark(item, "weights", "along"))
        for n, m in along:
            if n not in infl:
                raise SpecError(f"chain joint '{n}' is not an influence of this skin cluster", m)
        chain = np.array([b.rest_world[n][:3, 3] for n, _ in along])
        if np.any(np.linalg.norm(np.diff(chain, axis=0), axis=1) == 0):
            raise SpecError("two consecutive chain joints are at the same place", mark)
        return wk.chain_weights_columns(points, chain, [infl.index(n) for n, _ in along],
                                        len(infl))
    return vmap.values(_given_weights(item, b, len(vmap.source.rest), infl, vmap.rename))


def _given_weights(item: SkinClusterSpec, b: Builder, count: int, infl: list[str],
                   rename) -> np.ndarray:
    """(count, influences) weights given per vertex: an npz, a deformerWeights file (its
    influence names through `rename`) or lists."""
    w = item.weights
    mark = b.mark(item, "weights")
    if isinstance(w, WeightsFile) and w.file.lower().endswith(".xml"):
        return _xml_weights(item, b, count, infl, rename)
    if isinstance(w, WeightsFile):
        from rigc.io.npzdata import read_npz

        path = b.resolve_file(w.file, b.mark(item, "weights", "file"))
        dense = read_npz(path, w.file, ("weights",), mark)["weights"] * 1.0
        if dense.ndim != 2 or dense.shape != (count, len(infl)):
            raise SpecError(f"weights file '{w.file}' has shape {dense.shape}; mesh "
                            f"'{item.mesh}' needs ({count}, {len(infl)}) (vertices, "
                            "influences)", mark)
        _check_values(dense, mark)
        return dense
    dense = np.zeros((count, len(infl)))
    for name, value in w.items():
        m = b.mark(item, "weights", name, key=True)
        if name not in infl:
            raise SpecError(f"weights name '{name}', which is not an influence", m)
        col = infl.index(name)
        if isinstance(value, float | int):
            dense[:, col] = value
            continue
        for k, (vertex, weight) in enumerate(value):
            if not 0 <= vertex < count:
                raise SpecError(f"vertex {vertex} is out of range: mesh '{item.mesh}' has "
                                f"{count} vertices", b.mark(item, "weights", name, k))
            dense[vertex, col] = weight
    _check_values(dense, mark)
    return dense


def _xml_weights(item: SkinClusterSpec, b: Builder, count: int, infl: list[str],
                 rename) -> np.ndarray:
    """(V, influences) from a deformerWeights file; its influences absent from it weigh 0."""
    import difflib

    from rigc.io.deformer_weights import read_xml

    name = item.weights.file
    mark = b.mark(item, "weights", "file")
    data = read_xml(b.resolve_file(name, mark), str(b.base_dir / name), mark)
    if data.vertex_count != count:
        raise SpecError(f"'{name}' holds weights for {data.vertex_count} vertices; mesh "
                        f"'{item.mesh}' of skin cluster '{_name(item)}' has {count}",
                        data.count_mark)
    dense = np.zeros((count, len(infl)))
    for j, given in enumerate(data.influences):
        source = rename(given)
        if source not in infl:
            close = difflib.get_close_matches(source, infl, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SpecError(f"'{name}' weights '{source}', which is not an influence of skin "
                            f"cluster '{_name(item)}'{hint}", data.marks[given])
        dense[:, infl.index(source)] = data.weights[:, j]
    return dense


def _check_values(dense: np.ndarray, mark) -> None:
    if not np.isfinite(dense).all():
        raise SpecError("skin weights contain NaN or infinity", mark)
    if (dense < 0).any():
        raise SpecError("skin weights must not be negative", mark)


def _segment(b: Builder, joint: str) -> tuple[np.ndarray, np.ndarray]:
    """An influence's bone: from it to its first child (a point for a leaf)."""
    start = b.rest_world[joint][:3, 3]
    for n in b.nodes.values():
        if n.parent == joint and n.is_transform:
            return start, b.rest_world[n.name][:3, 3]
    return start, start


def mirror(it) -> SkinClusterSpec:
    """A mirrored instance's copy (rigc.spec.mirror.MirrorItem): the bind pose of every
    mirrored influence is M̂·W·N̂; per-vertex weights stay the original's, through
    `mirror:` (auto and chain weights are computed on the mirrored mesh itself)."""
    item, m = it.copy, it.mirror
    update = {}
    if item.bindPose is not None:
        update["bindPose"] = {j: tuple(map(tuple, m.bind(w))) if m.is_mirrored(j) else w
                              for j, w in item.bindPose.items()}
    listed = isinstance(item.weights, dict) and any(isinstance(v, list)
                                                     for v in item.weights.values())
    if listed or isinstance(item.weights, WeightsFile) or isinstance(
            item.blendWeights, (list, BlendWeightsFile)):
        update["mirror"] = vertex_mirror(it)
    return item.model_copy(update=update)


KINDS = [NodeKind(section="deformers", model=SkinClusterSpec, type="skinCluster", declare=declare,
              lower=lower, mirror=mirror)]
