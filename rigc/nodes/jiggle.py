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

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.evaluate.simulation import SimulationOp
from rigc.kernels import flesh
from rigc.nodes.registry import Kind
from rigc.spec.base import Identifier, StrictModel, Vec3, _list_to_tuple
from rigc.spec.schema import parse_frame_range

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
    startFrame: float | None = None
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


@dataclass
class JiggleOp(SimulationOp):
    """inputs: goal points, envelope. Stored per frame: u (R, 3), the jiggle offset
    before the weight and envelope."""

    KIND = "jiggle"
    region: np.ndarray = None  # (R,) vertex indices
    weights: np.ndarray = None  # (R,)
    u_limit: np.ndarray = None  # (R,) bound on |u| (inf: none)
    stiffness: float = 400.0
    damping: float = 10.0
    mass: float = 1.0
    gravity: np.ndarray = None  # (3,)
    vertex_count: int = 0
    patch: np.ndarray = None  # volume patch: vertices (P,), faces (Fp,3), region in patch (R,)
    patch_faces: np.ndarray = None
    patch_region: np.ndarray = None
    preserve_volume: bool = True
    rest_volume: float = 1.0  # the closed mesh's enclosed volume at rest

    def _kernel(self, dt: float) -> flesh.JiggleKernel:
        cached = getattr(self, "_cached", None)
        if cached is not None and cached[0] == dt:
            return cached[1]
        volume = None
        if self.preserve_volume:
            volume = flesh.VolumePatch.from_local(self.patch, self.patch_faces,
                                                  self.patch_region)
        every = len(self.region) == self.vertex_count
        kernel = flesh.JiggleKernel(
            phi=flesh.oscillator_transition(self.stiffness, self.damping, self.mass,
                                            dt / self.substeps),
            substeps=self.substeps, weights=np.asarray(self.weights, dtype=np.float64),
            u_limit=np.asarray(self.u_limit, dtype=np.float64),
            gravity_offset=np.asarray(self.gravity, dtype=np.float64) * self.mass / self.stiffness,
            region=None if every else self.region, volume=volume,
            volume_scale=abs(self.rest_volume))
        self._cached = (dt, kernel)
        return kernel

    def stepped_inputs(self):
        return (self.inputs[0],)

    def rest_state(self, inputs):
        return {"u": np.zeros((1, len(self.region), 3))}

    def initial(self, inputs):
        return flesh.JiggleKernel.initial(len(self.region))

    def step(self, state, inputs, dt):
        goal = inputs[self.inputs[0]]
        offsets, new = self._kernel(dt).advance(state, goal, 1.0 / dt)
        return {"u": offsets}, new

    def apply(self, inputs, stored):
        return {self.outputs[0]: blend(inputs[self.inputs[0]], inputs[self.inputs[1]],
                                       self.region, self.weights, stored["u"],
                                       self.vertex_count)}


def blend(goal: np.ndarray, envelope: np.ndarray, region: np.ndarray, weights: np.ndarray,
          offset: np.ndarray, vertex_count: int) -> np.ndarray:
    """goal + envelope * weight * offset on the region; (F, V, 3)."""
    count = max(len(goal), len(envelope), len(offset))
    out = np.array(np.broadcast_to(goal, (count,) + goal.shape[1:]), dtype=np.float64)
    env = np.broadcast_to(envelope, (count,))
    if np.all(env == 0.0):
        return out
    scaled = (env[:, None, None] * weights[None, :, None]) * offset
    if len(region) == vertex_count:
        out += scaled
    else:
        out[:, region] += scaled
    return out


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
    src, dst = b.push_deformer(item.mesh)
    gravity = np.zeros(3) if item.gravity is None else np.array(item.gravity, dtype=np.float64)
    b.emit(JiggleOp(label=f"jiggle {name}", inputs=(src, f"{name}.envelope"), outputs=(dst,),
                    origin=b.origin(b.mark(item, "type")), start_frame=start_frame(item, b),
                    substeps=item.substeps, region=region, weights=weights,
                    u_limit=limit[region] / weights, stiffness=float(item.stiffness),
                    damping=float(item.damping), mass=float(item.mass), gravity=gravity,
                    vertex_count=len(rest), patch=patch, patch_faces=patch_faces,
                    patch_region=patch_region, preserve_volume=item.preserveVolume,
                    rest_volume=rest_volume))


KINDS = [Kind(section="deformers", model=JiggleSpec, type="jiggle", declare=declare, lower=lower)]
