"""Meshes: loaded from OBJ/PLY (vertex order kept exactly) or built procedurally."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import Builder, MeshRecord
from rigc.errors import SpecError
from rigc.nodes.registry import NodeKind
from rigc.ops.meshes import MeshSourceOp
from rigc.spec.base import Identifier, Int2, NamePattern, StrictModel, Vec2, Vec3


MAX_GRID_DIVISIONS = 4096  # 16.8 M vertices: beyond that a procedural grid is a typo
MAX_PROCEDURAL_VERTICES = (MAX_GRID_DIVISIONS + 1) ** 2  # all procedural meshes together
CAPSULE_CAP_RINGS = 4  # rigc.kernels.procedural.capsule's default cap_rings, which lower() uses


class TubeSource(StrictModel):
    """A tube along a joint chain, at the chain's rest pose."""

    along: list[NamePattern] = Field(min_length=1)  # names or wildcards (sh_*); 2+ joints
    radius: float | list[float] = 1.0  # one value, or one per joint of `along` (expanded)
    ringsPerSegment: int = Field(8, ge=1, le=256)
    sides: int = Field(12, ge=3, le=256)
    caps: bool = False


class CapsuleSource(StrictModel):
    """A capsule: a cylinder of `length` (> 0) between two hemispheres of `radius`."""

    radius: float = Field(gt=0)
    length: float = Field(gt=0)  # the kernel needs a cylinder: a sphere is not a capsule
    axis: Literal["x", "y", "z"] = "x"
    center: Vec3 = (0.0, 0.0, 0.0)
    rings: int = Field(8, ge=1, le=256)
    sides: int = Field(12, ge=3, le=256)


class GridSource(StrictModel):
    size: Vec2 = (1.0, 1.0)
    divisions: Int2 = (10, 10)
    plane: Literal["xy", "xz", "yz"] = "xz"
    center: Vec3 = (0.0, 0.0, 0.0)


class MeshSpec(StrictModel):
    name: Identifier
    file: str | None = None
    tube: TubeSource | None = None
    capsule: CapsuleSource | None = None
    grid: GridSource | None = None

    @model_validator(mode="after")
    def _one_source(self):
        given = [k for k in ("file", "tube", "capsule", "grid") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("a mesh needs exactly one of 'file', 'tube', 'capsule', 'grid'"
                             + (f" (got {', '.join(given)})" if given else ""))
        return self


def declare(item: MeshSpec, b: Builder) -> None:
    """Record the mesh; a procedural one's vertex count counts against a budget shared by
    all of them, checked here, before any is built (each may be legal alone, while a
    handful of them would exhaust memory building)."""
    if item.grid is not None:
        _check_grid(item, b)
    planned = _planned_vertices(item)
    total = planned + sum(r.extra.get("planned", 0) for r in b.meshes.values())
    if total > MAX_PROCEDURAL_VERTICES:
        raise SpecError(f"mesh '{item.name}' brings the procedural meshes to {total} vertices; "
                        f"together they are limited to {MAX_PROCEDURAL_VERTICES}",
                        b.mark(item, "name"))
    b.add_mesh(MeshRecord(name=item.name, mark=b.mark(item, "name"), rest=None, faces=None,
                          uvs=None, extra={"planned": planned}))


def _planned_vertices(item: MeshSpec) -> int:
    """The vertex count rigc.kernels.procedural will build for `item` (0 for a file)."""
    if item.grid is not None:
        return (item.grid.divisions[0] + 1) * (item.grid.divisions[1] + 1)
    if item.tube is not None:
        t = item.tube
        return ((len(t.along) - 1) * t.ringsPerSegment + 1) * t.sides + (2 if t.caps else 0)
    if item.capsule is not None:
        c = item.capsule
        return (c.rings + 1 + 2 * (CAPSULE_CAP_RINGS - 1)) * c.sides + 2
    return 0


def lower(item: MeshSpec, b: Builder) -> None:
    """Build the geometry (needs the rest pose) and emit its source op."""
    rec = b.meshes[item.name]
    if item.file is not None:
        from rigc.io.meshio import read_mesh

        mark = b.mark(item, "file")
        path = b.resolve_file(item.file, mark)
        try:
            data = read_mesh(path, mark)
        except SpecError as exc:  # name the file as the spec wrote it
            raise SpecError(exc.message.replace(str(path), item.file), mark) from None
        except (OSError, ValueError) as exc:  # e.g. a name too long, a malformed PLY list
            raise SpecError(f"'{item.file}' is not a readable mesh: {exc}", mark) from None
        rec.rest, rec.faces, rec.uvs = data.vertices, data.faces, data.uvs
    else:
        mesh = _procedural(item, b)
        rec.rest, rec.faces, rec.uvs = mesh.vertices, mesh.faces, mesh.uvs
        rec.extra.update(ring=mesh.ring, param=mesh.param)
    rec.rest = np.ascontiguousarray(rec.rest, dtype=np.float64)
    b.emit(MeshSourceOp(label=f"mesh {item.name}", inputs=(), outputs=(b.points_slot(item.name),),
                        origin=b.origin(rec.mark), rest=rec.rest))


def _procedural(item: MeshSpec, b: Builder):
    from rigc.kernels import procedural

    if item.tube is not None:
        tube = item.tube
        pts = []
        along = b.expand_names(tube.along, lambda i: b.mark(item, "tube", "along", i), "joint")
        if len(along) < 2:
            raise SpecError(f"a tube runs along at least 2 joints; 'along' names {len(along)}",
                            b.mark(item, "tube", "along"))
        for joint, mark in along:
            b.node(joint, mark, transform=True, what="joint")
            pts.append(b.rest_world[joint][:3, 3])
        radius = tube.radius
        if isinstance(radius, list):
            if len(radius) != len(along):
                raise SpecError(f"tube radius has {len(radius)} values for {len(along)} "
                                "joints", b.mark(item, "tube", "radius"))
            if min(radius) <= 0:
                raise SpecError("tube radii must be positive", b.mark(item, "tube", "radius"))
        elif radius <= 0:
            raise SpecError("tube radius must be positive", b.mark(item, "tube", "radius"))
        try:
            return procedural.tube(np.array(pts), radius, tube.ringsPerSegment, tube.sides,
                                   tube.caps)
        except ValueError as exc:
            raise SpecError(f"mesh '{item.name}': {exc}", b.mark(item, "tube")) from None
    if item.capsule is not None:
        c = item.capsule
        return procedural.capsule(c.radius, c.length, c.axis, c.rings, c.sides, center=c.center)
    g = item.grid
    return procedural.grid(g.size, g.divisions, g.plane, g.center)


def _check_grid(item: MeshSpec, b: Builder) -> None:
    """A grid's own limits, before its vertices count against the shared budget."""
    g = item.grid
    if min(g.divisions) < 1 or min(g.size) <= 0:
        raise SpecError("grid size must be positive and divisions at least 1",
                        b.mark(item, "grid"))
    if max(g.divisions) > MAX_GRID_DIVISIONS:
        raise SpecError(f"grid divisions are limited to {MAX_GRID_DIVISIONS} per side "
                        f"(got {list(g.divisions)})", b.mark(item, "grid", "divisions"))


def mirror(it) -> MeshSpec:
    """A mirrored instance's copy: a procedural mesh is rebuilt from the mirrored joints
    (a tube needs nothing more), a capsule's or grid's centre is reflected. A mesh file
    cannot be mirrored yet (a located error)."""
    item = it.copy
    if item.file is not None:
        raise SpecError("a mesh file cannot be mirrored yet (give each side its own mesh, or "
                        "use a procedural mesh in the component)", it.mark("file"))
    for key in ("capsule", "grid"):
        src = getattr(item, key)
        if src is not None and "center" in src.model_fields_set:
            moved = src.model_copy(update={"center": tuple(it.mirror.reflect(src.center))})
            return item.model_copy(update={key: moved})
    return item


KINDS = [NodeKind(section="meshes", model=MeshSpec, declare=declare, lower=lower,
                  mirror=mirror)]
