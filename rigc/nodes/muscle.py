"""Lofted muscles: sections on rig nodes, re-lofted every frame, volume kept.

    muscles:
      - name: bicep                   # the influence transform and its attributes
        mesh: bicep_mesh              # default <name>_mesh (an output mesh, deformable)
        sections:                     # ordered along the muscle; >= 2
          - {name: bicep_a, parent: shoulder, translate: [6, 0, 2.5], circle: {radius: 1.5}}
          - {parent: shoulder, translate: [16, 0, 3], circle: {radius: 2.4}}
          - {parent: elbow, translate: [4, 0, 2], points: [[0, 1, 0], [0, 0, 1], [0, -1, 0]]}
        tessellation: {u: 16, v: 16}  # spans along (u + 1 rings), points around
        degree: 3
        preserveVolume: true

Each section is a transform node (default name `<muscle>_section<i>`) under
its `parent`, its channels being the offset (animatable like any node's). A
circle lies in the plane perpendicular to its `normal` axis of the section's
frame; `points` is a closed curve in that frame. The loft and its volume
are rigc.kernels.loft: the u parametrisation is fixed at rest (chord length
of the section origins), every frame re-interpolates the moved sections.

Volume preservation scales every section about its origin by the one
factor (`bulge`) that gives the target volume: the rest volume, changed
only by the sections' own scale channels (intended shape changes: the loft
of the sections at their rest placement with their current scale); the
parents' motion and the sections' translate/rotate (stretch, bend) are
compensated. Readable attributes, written every frame:
`length` (the centre curve through the rings), `stretch` (length / rest
length), `bulge`, `volume` (of the output mesh, caps included).

The muscle node is an influence transform (Maya's influence object): origin
the centre curve at u = 0.5, X from the first to the last section origin, Y
the first section's axis most perpendicular to X at rest (made
perpendicular to X), columns scaled by (stretch, bulge, bulge). Skin
clusters take it like a joint; it cannot have children.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc import slots
from rigc.compile.builder import AttrDef, Builder, MeshRecord, NodeInfo
from rigc.compile.hierarchy import CHANNELS, transform_attrs
from rigc.errors import SpecError
from rigc.kernels import loft
from rigc.nodes.registry import NodeKind
from rigc.nodes.transforms import RotateOrder
from rigc.ops.muscle import MuscleOp, evaluate_muscle
from rigc.spec.base import Identifier, StrictModel, Vec3
from rigc.spec.mirror import vector_update

OUTPUTS = ("length", "volume", "bulge", "stretch")


class Circle(StrictModel):
    radius: float = Field(1.0, gt=0)
    normal: Literal["x", "y", "z"] = "x"


class SectionSpec(StrictModel):
    name: Identifier | None = None
    parent: Identifier | None = None
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    rotateOrder: RotateOrder = "xyz"
    circle: Circle | None = None
    points: list[Vec3] | None = Field(None, min_length=3)

    @model_validator(mode="after")
    def _shape(self):
        if self.circle is not None and self.points is not None:
            raise ValueError("a section is a 'circle' or 'points', not both")
        return self


class Tessellation(StrictModel):
    u: int = Field(16, ge=1, le=1024)
    v: int = Field(16, ge=3, le=1024)


class MuscleSpec(StrictModel):
    name: Identifier
    mesh: Identifier | None = None
    sections: list[SectionSpec] = Field(min_length=2)
    tessellation: Tessellation = Field(default_factory=Tessellation)
    degree: int = Field(3, ge=1, le=5)
    preserveVolume: bool = True


def _section_names(item: MuscleSpec) -> list[str]:
    return [s.name or f"{item.name}_section{i}" for i, s in enumerate(item.sections)]


def _mesh_name(item: MuscleSpec) -> str:
    return item.mesh or f"{item.name}_mesh"


def declare(item: MuscleSpec, b: Builder) -> None:
    for i, (s, name) in enumerate(zip(item.sections, _section_names(item))):
        attrs, aliases = transform_attrs({"translate": s.translate, "rotate": s.rotate,
                                          "scale": s.scale, "rotateAxis": (0.0, 0.0, 0.0)})
        mark = b.mark(item, "sections", i)
        info = NodeInfo(name=name, kind="muscleSection", mark=mark, attrs=attrs, aliases=aliases,
                        parent=s.parent, is_transform=True, rotate_order=s.rotateOrder)
        if s.parent is not None:
            info.extra_marks["parent"] = b.mark(item, "sections", i, "parent")
        b.add_node(info)
    b.add_node(NodeInfo(name=item.name, kind="muscle", mark=b.mark(item, "name"),
                        attrs={a: AttrDef(default=0.0) for a in OUTPUTS}, is_transform=True,
                        world_op=True))
    b.add_mesh(MeshRecord(name=_mesh_name(item), mark=b.mark(item, "mesh" if item.mesh else "name"),
                          rest=None, faces=None, uvs=None))


def drive(item: MuscleSpec, b: Builder) -> None:
    label = f"muscle {item.name}"
    for a in OUTPUTS:
        b.drive(slots.attribute(item.name, a), label, b.mark(item, "name"), blends=False)
    b.state.setdefault("muscles", {})[item.name] = _build(item, b)


def _section_points(s: SectionSpec, count: int) -> np.ndarray:
    if s.points is not None:
        return loft.resample_closed(np.array(s.points, dtype=np.float64), count)
    c = s.circle or Circle()
    return loft.circle_points(c.radius, count, c.normal)


def _build(item: MuscleSpec, b: Builder) -> MuscleOp:
    """Static loft data and the rest evaluation: rest mesh, length, bind matrix."""
    names = _section_names(item)
    t = item.tessellation
    rest_world = np.array([b.rest_world[n] for n in names])
    rest_scale = np.array([s.scale for s in item.sections], dtype=np.float64)
    for i, s in enumerate(rest_scale):
        if np.any(s == 0):
            raise SpecError(f"section '{names[i]}' has a zero scale at rest",
                            b.mark(item, "sections", i, "scale"))
    pivots = rest_world[:, :3, 3]
    try:
        mu = loft.loft_matrix(pivots, t.u + 1, item.degree)
        half = loft.loft_row(pivots, 0.5, item.degree)
    except ValueError as exc:
        raise SpecError(f"muscle '{item.name}': {exc} (two consecutive sections are at the same "
                        "place at rest)", b.mark(item, "sections")) from None
    chord = pivots[-1] - pivots[0]
    cols = rest_world[0, :3, :3] / np.linalg.norm(rest_world[0, :3, :3], axis=0)
    op = MuscleOp(label=f"muscle {item.name}", inputs=(), outputs=(),
                  origin=b.origin(b.mark(item, "name")),
                  local=np.array([_section_points(s, t.v) for s in item.sections]),
                  mu=mu, half=half, faces=loft.loft_faces(t.u + 1, t.v),
                  rest_linear=rest_world[:, :3, :3], rest_pivots=pivots, rest_scale=rest_scale,
                  up_axis=int(np.argmin(np.abs(cols.T @ chord))), rest_length=1.0,
                  preserve=item.preserveVolume)
    points, world, length, volume, _, _ = evaluate_muscle(op, rest_world[None], rest_scale[None])
    if volume[0] < 0:
        op.faces = op.faces[:, ::-1].copy()
        op.prepare()  # the target volume form follows the faces' orientation
        volume = -volume
    if not volume[0] > 1e-12 * max(1.0, float(length[0])) ** 3:
        raise SpecError(f"muscle '{item.name}' has no volume at rest (its sections are "
                        "degenerate or all in one plane)", b.mark(item, "sections"))
    op.rest_length = float(length[0])
    world[..., :3, :3] /= np.linalg.norm(world[..., :3, :3], axis=-2, keepdims=True)
    b.rest_world[item.name] = world[0]
    rec = b.meshes[_mesh_name(item)]
    rings = t.u + 1
    uv = np.stack([np.tile(np.arange(t.v) / t.v, rings), np.repeat(np.arange(rings) / t.u, t.v)], 1)
    rec.rest, rec.faces = points[0], op.faces
    rec.uvs = np.vstack([uv, [[0.5, 0.0], [0.5, 1.0]]])
    return op


def lower(item: MuscleSpec, b: Builder) -> None:
    op: MuscleOp = b.state["muscles"][item.name]
    names = _section_names(item)
    op.inputs = tuple([b.world(n) for n in names]
                      + [slots.attribute(n, c) for n in names for c in CHANNELS["scale"]])
    op.outputs = (slots.points(_mesh_name(item), 0), b.world(item.name),
                  *[slots.attribute(item.name, a) for a in OUTPUTS])
    b.emit(op)


def mirror(it) -> MuscleSpec:
    """A mirrored instance's muscle: its sections are transforms under mirrored joints
    (translate negates), and their curves lie in their frames. A mirrored frame reverses
    all three axes, so a section's points negate; a circle becomes the explicit negated
    points of its sampling (`tessellation.v` of them), so ring vertex j of the mirrored
    loft is the mirror image of ring vertex j."""
    item, m = it.copy, it.mirror
    sections = []
    for i, (sec, name) in enumerate(zip(item.sections, _section_names(item))):
        if not m.is_mirrored(name) or not m.local_mirror(name)[2]:
            raise SpecError("a muscle section can be mirrored only under a mirrored parent",
                            it.mark("sections", i))
        update = vector_update(sec, "translate", m.translate(name, sec.translate))
        if sec.points is None:
            circle = sec.circle or Circle()
            ring = -loft.circle_points(float(circle.radius), item.tessellation.v,
                                       circle.normal) + 0.0
            update["points"] = [tuple(map(float, row)) for row in ring]
        else:
            update["points"] = [tuple(-np.array(p) + 0.0) for p in sec.points]
        values = {k: getattr(sec, k) for k in sec.model_fields_set if k != "circle"} | update
        sections.append(SectionSpec.model_construct(_fields_set=set(values), **values))
    return item.model_copy(update={"sections": sections})


KINDS = [NodeKind(section="muscles", model=MuscleSpec, declare=declare, drive=drive, lower=lower,
                  mirror=mirror)]
