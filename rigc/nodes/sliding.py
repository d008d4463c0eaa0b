"""Skin sliding: skin glides over an underlying surface instead of shearing with the joints.

    deformers:
      - type: skinSliding
        name: arm_slide             # default <mesh>_skinSliding; has the attribute `envelope`
        mesh: arm_skin
        surface: {bone: shoulder, radius: 3.5}   # a capsule proxy of a bone, or {mesh: bicep}
        weights: {falloff: {node: elbow, radius: 14}}   # the jiggle's map forms
        relaxTime: 0.1              # seconds: how fast tangential motion catches up with the goal
        startFrame: 1
        substeps: 2
        envelope: 1.0

Each weighted vertex keeps its signed distance to the surface, measured at
the start frame ("bind"), while its motion tangent to the surface relaxes
toward the goal (the points coming into the deformer) with time constant
relaxTime (0: it follows the goal's closest-point projection at once). The
output is goal + envelope * weight * (x - goal): the distance holds exactly
where weight and envelope are 1. A stateful simulation like the jiggle;
the kernel is rigc.kernels.flesh.SlideKernel.

Surfaces: `{mesh: NAME}` slides over another mesh of the spec as its
deformers listed before this one leave it (e.g. a muscle's tessellation, or
a capsule skinned to a bone). `{bone: J, radius: r}` builds a capsule proxy
of radius r around the bone from J to `end` (default: J's first child),
with `rings` cylinder rings, `sides` around and `capRings` per hemisphere;
it follows the bone's position, direction and length (the cylinder part
stretches, the hemispherical ends stay round) and its roll follows J's Y axis.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from rigc.compile.builder import Builder
from rigc.errors import SpecError
from rigc.kernels import procedural
from rigc.nodes.jiggle import VertexMap, _name, declare, region_weights, start_frame
from rigc.nodes.registry import NodeKind
from rigc.ops.sliding import BoneProxyOp, SlidingOp
from rigc.spec.base import Frame, Identifier, StrictModel
from rigc import slots


class BoneSurface(StrictModel):
    bone: Identifier
    end: Identifier | None = None
    radius: float = Field(gt=0)
    sides: int = Field(16, ge=3, le=256)
    rings: int = Field(8, ge=1, le=256)
    capRings: int = Field(4, ge=1, le=64)


class MeshSurface(StrictModel):
    mesh: Identifier


class SlidingSpec(StrictModel):
    type: Literal["skinSliding"]
    name: Identifier | None = None
    mesh: Identifier
    surface: BoneSurface | MeshSurface
    weights: VertexMap = 1.0
    relaxTime: float = Field(0.1, ge=0, le=1e6)
    startFrame: Frame | None = None
    substeps: int = Field(2, ge=1, le=64)
    envelope: float = 1.0


def lower(item: SlidingSpec, b: Builder) -> None:
    name = _name(item)
    mesh = b.mesh(item.mesh, b.mark(item, "mesh"))
    region, weights = region_weights(item, b, mesh.rest)
    if isinstance(item.surface, MeshSurface):
        slot, faces = _mesh_surface(item, b)
    else:
        slot, faces = _bone_surface(item, b, name)
    if len(faces) == 0:
        raise SpecError("the sliding surface has no triangles", b.mark(item, "surface"))
    src, dst = b.push_deformer(item.mesh, name)
    b.emit(SlidingOp(label=f"skinSliding {name}", inputs=(src, slots.attribute(name, "envelope"), slot),
                     outputs=(dst,), origin=b.origin(b.mark(item, "type")),
                     start_frame=start_frame(item, b), substeps=item.substeps, region=region,
                     weights=weights, faces=faces, relax_time=float(item.relaxTime),
                     vertex_count=len(mesh.rest)))


def _mesh_surface(item: SlidingSpec, b: Builder) -> tuple[str, np.ndarray]:
    mark = b.mark(item, "surface", "mesh")
    surface = b.mesh(item.surface.mesh, mark)
    if item.surface.mesh == item.mesh:
        raise SpecError(f"mesh '{item.mesh}' cannot slide over itself", mark)
    b.state.setdefault("skinSliding.stages", []).append(
        (item.surface.mesh, surface.deformers, mark, _name(item)))
    return b.points_slot(item.surface.mesh), np.asarray(surface.faces, dtype=np.int64)


def _bone_surface(item: SlidingSpec, b: Builder, name: str) -> tuple[str, np.ndarray]:
    s = item.surface
    b.node(s.bone, b.mark(item, "surface", "bone"), transform=True, what="bone")
    end = s.end
    if end is None:
        end = next((n.name for n in b.nodes.values() if n.parent == s.bone and n.is_transform),
                   None)
        if end is None:
            raise SpecError(f"bone '{s.bone}' has no child to end the proxy at; give "
                            "'end: NODE'", b.mark(item, "surface", "bone"))
    else:
        b.node(end, b.mark(item, "surface", "end"), transform=True)
    length = float(np.linalg.norm(b.rest_world[end][:3, 3] - b.rest_world[s.bone][:3, 3]))
    if length <= 1e-9:
        raise SpecError(f"the bone from '{s.bone}' to '{end}' has zero length at rest",
                        b.mark(item, "surface"))
    cap = procedural.capsule(s.radius, length, "x", s.rings, s.sides, s.capRings,
                             center=(length / 2, 0.0, 0.0))
    slot = slots.attribute(name, "surface")
    b.emit(BoneProxyOp(label=f"skinSliding {name} proxy", inputs=(b.world(s.bone), b.world(end)),
                       outputs=(slot,), origin=b.origin(b.mark(item, "surface")),
                       local=cap.vertices, rest_length=length))
    return slot, cap.faces


def finalize(item: SlidingSpec, b: Builder, program) -> None:
    """A mesh surface must not gain deformers after the sliding deformer reads it."""
    for mesh, stage, mark, name in b.state.get("skinSliding.stages", []):
        if name == _name(item) and b.meshes[mesh].deformers != stage:
            raise SpecError(f"skinSliding '{name}' reads mesh '{mesh}' before its later "
                            "deformers; list it after every deformer of its surface", mark)


KINDS = [NodeKind(section="deformers", model=SlidingSpec, type="skinSliding", declare=declare,
              lower=lower, finalize=finalize)]
