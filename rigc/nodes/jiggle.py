"""Jiggle: secondary motion of flesh, as a deformer after the skin cluster.

    deformers:
      - type: jiggle
        name: belly_jiggle          # default <mesh>_jiggle; has the attribute `envelope`
        mesh: torso
        weights: {falloff: {node: belly_ctl, radius: 14}}   # or 1.0 | [[v, w], ...] | {file: w.npz}
        stiffness: 600              # spring per unit length (spec units); omega = sqrt(k / m)
        damping: 12                 # dashpot on the motion relative to the goal
        mass: 1
        gravity: [0, -980, 0]       # optional, spec units / s^2
        maxDisplacement: 3.0        # optional: number | [[v, d], ...] | {file: m.npz}
        preserveVolume: true        # needs a closed mesh
        startFrame: 1               # default: the first frame of the spec's range
        substeps: 2
        envelope: 1.0

Each weighted vertex follows its goal (the points coming into the deformer)
through a damped spring; the output is goal + envelope * weight * (x - goal).
A stateful simulation (rigc.evaluate.simulation): frames before startFrame
give the goal; frame N simulates from startFrame. Scheme, error and the
volume projection: rigc.kernels.flesh. The stiffness, damping, mass and
gravity are spec values (not animatable); `envelope` is animatable.

Weight maps: a number (every vertex), [[vertex, weight], ...] (0 elsewhere),
{file: x.npz} holding a (V,) array `weights`, or {falloff: {node, radius,
inner}}: 1 - smoothstep((d - inner) / (radius - inner)) of each rest
vertex's distance d to the node's rest position (1 within `inner`, default
0, down to 0 at `radius`). Weights lie in [0, 1].
maxDisplacement bounds each vertex's jiggle offset (weight included, at
envelope 1), in spec units: a number, [[vertex, d], ...] (others unbounded)
or {file: x.npz} with a (V,) array `maxDisplacement` (inf: unbounded).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.kernels import flesh
from rigc.nodes.registry import NodeKind
from rigc.ops.jiggle import JiggleOp
from rigc.spec.base import Frame, Identifier, StrictModel, Vec3, _list_to_tuple
from rigc.bounds import parse_frame_range
from rigc import slots

Pair = Annotated[tuple[int, float], BeforeValidator(_list_to_tuple)]


class MapFile(StrictModel):
    """An npz holding a (V,) array named after the field (`weights`, `maxDisplacement`)."""

    file: str


class Falloff(StrictModel):
    node: Identifier
    radius: float = Field(gt=0)
    inner: float = Field(0.0, ge=0)


class FalloffMap(StrictModel):
    falloff: Falloff


VertexMap = float | list[Pair] | MapFile | FalloffMap


class JiggleSpec(StrictModel):
    type: Literal["jiggle"]
    name: Identifier | None = None
    mesh: Identifier
    weights: VertexMap = 1.0
    stiffness: float = Field(400.0, gt=0, le=1e12)
    damping: float = Field(10.0, ge=0, le=1e12)
    mass: float = Field(1.0, ge=1e-9, le=1e12)
    gravity: Vec3 | None = None
    maxDisplacement: float | list[Pair] | MapFile | None = None
    preserveVolume: bool = True
    startFrame: Frame | None = None
    substeps: int = Field(2, ge=1, le=64)
    envelope: float = 1.0


def _name(item) -> str:
    return item.name or f"{item.mesh}_{item.type}"


def declare(item, b: Builder) -> None:
    """A jiggle (or sliding) node: its one attribute is `envelope`."""
    b.add_node(NodeInfo(name=_name(item), kind=item.type, mark=b.mark(item, "type"),
                        attrs={"envelope": AttrDef(default=item.envelope)}))


def start_frame(item, b: Builder) -> float:
    return float(item.startFrame) if item.startFrame is not None else \
        parse_frame_range(b.spec.frames)[0]


def vertex_map(item, field: str, b: Builder, rest: np.ndarray, default: float) -> np.ndarray:
    """(V,) values of a map field (weights or a limit), checked finite where asked."""
    value = getattr(item, field)
    count = len(rest)
    if isinstance(value, float | int):
        return np.full(count, float(value))
    if isinstance(value, MapFile):
        return _map_file(value.file, field, b, b.mark(item, field, "file"), count)
    if isinstance(value, FalloffMap):
        f = value.falloff
        b.node(f.node, b.mark(item, field, "falloff", "node"), transform=True)
        if f.inner >= f.radius:
            raise SpecError(f"falloff inner radius {f.inner:g} must be less than its radius "
                            f"{f.radius:g}", b.mark(item, field, "falloff"))
        d = np.linalg.norm(rest - b.rest_world[f.node][:3, 3], axis=1)
        t = np.clip((d - f.inner) / (f.radius - f.inner), 0.0, 1.0)
        return 1.0 - t * t * (3.0 - 2.0 * t)
    out = np.full(count, default)
    for k, (vertex, v) in enumerate(value):
        if not 0 <= vertex < count:
            raise SpecError(f"vertex {vertex} is out of range: mesh '{item.mesh}' has {count} "
                            "vertices", b.mark(item, field, k))
        out[vertex] = v
    return out


def _map_file(name: str, field: str, b: Builder, mark, count: int) -> np.ndarray:
    from rigc.io.npzdata import read_npz

    values = read_npz(b.resolve_file(name, mark), name, (field,), mark)[field] * 1.0
    if values.shape != (count,):
        raise SpecError(f"{field} file '{name}' has shape {values.shape}; the mesh needs "
                        f"({count},) (one value per vertex)", mark)
    return values


def region_weights(item, b: Builder, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(region vertex indices, their weights in (0, 1]) from the `weights` map."""
    w = vertex_map(item, "weights", b, rest, 0.0)
    mark = b.mark(item, "weights")
    if not np.isfinite(w).all() or (w < 0).any() or (w > 1).any():
        raise SpecError("weights must be between 0 and 1", mark)
    region = np.flatnonzero(w > 0)
    if len(region) == 0:
        raise SpecError(f"{item.type} '{_name(item)}': every weight is 0 (nothing to "
                        "simulate)", mark)
    return region, w[region]


def lower(item: JiggleSpec, b: Builder) -> None:
    name = _name(item)
    mesh = b.mesh(item.mesh, b.mark(item, "mesh"))
    rest = mesh.rest
    region, weights = region_weights(item, b, rest)
    limit = np.full(len(rest), np.inf)
    if item.maxDisplacement is not None:
        limit = vertex_map(item, "maxDisplacement", b, rest, np.inf)
        if np.isnan(limit).any() or (limit < 0).any():
            raise SpecError("maxDisplacement must be 0 or more", b.mark(item, "maxDisplacement"))
    faces = np.asarray(mesh.faces, dtype=np.int64)
    patch = patch_faces = patch_region = np.zeros(0, dtype=np.int64)
    rest_volume = 1.0
    if item.preserveVolume:
        open_edges = flesh.boundary_edges(faces) if len(faces) else 1
        if open_edges:
            raise SpecError(f"jiggle '{name}': preserveVolume needs a closed mesh, and mesh "
                            f"'{item.mesh}' has {open_edges} open or unmatched edges (cap it, "
                            "e.g. tube caps: true, or set preserveVolume: false)",
                            b.mark(item, "preserveVolume") if "preserveVolume" in
                            item.model_fields_set else b.mark(item, "mesh"))
        vp = flesh.VolumePatch.build(faces, region, len(rest))
        patch, patch_faces, patch_region = vp.patch, vp.faces, vp.region
        rest_volume = float(flesh.enclosed_volume(rest, faces))
    src, dst = b.push_deformer(item.mesh, name)
    gravity = np.zeros(3) if item.gravity is None else np.array(item.gravity, dtype=np.float64)
    b.emit(JiggleOp(label=f"jiggle {name}", inputs=(src, slots.attribute(name, "envelope")), outputs=(dst,),
                    origin=b.origin(b.mark(item, "type")), start_frame=start_frame(item, b),
                    substeps=item.substeps, region=region, weights=weights,
                    u_limit=limit[region] / weights, stiffness=float(item.stiffness),
                    damping=float(item.damping), mass=float(item.mass), gravity=gravity,
                    vertex_count=len(rest), patch=patch, patch_faces=patch_faces,
                    patch_region=patch_region, preserve_volume=item.preserveVolume,
                    rest_volume=rest_volume))


def mirror(it) -> JiggleSpec:
    """A mirrored instance's copy: gravity reflected; a falloff map follows its renamed
    node. Per-vertex maps cannot be mirrored yet (a located error)."""
    for field in ("weights", "maxDisplacement"):
        if isinstance(getattr(it.copy, field), (list, MapFile)):
            raise SpecError(f"jiggle {field}: per-vertex data cannot be mirrored yet (use a "
                            "constant value or a falloff in a mirrored component, or "
                            "instantiate each side)", it.mark(field))
    if it.copy.gravity is None:
        return it.copy
    return it.copy.model_copy(update={"gravity": tuple(it.mirror.reflect(it.copy.gravity))})


KINDS = [NodeKind(section="deformers", model=JiggleSpec, type="jiggle", declare=declare,
                  lower=lower, mirror=mirror)]
