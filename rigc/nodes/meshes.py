"""Meshes: loaded from OBJ/PLY (vertex order kept exactly) or built procedurally."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import Builder, MeshRecord
from rigc.errors import SpecError
from rigc.nodes.registry import Kind
from rigc.ops.meshes import MeshSourceOp
from rigc.spec.base import Identifier, Int2, StrictModel, Vec2, Vec3


MAX_GRID_DIVISIONS = 4096  # 16.8 M vertices: beyond that a procedural grid is a typo


class TubeSource(StrictModel):
    """A tube along a joint chain, at the chain's rest pose."""

    along: list[Identifier] = Field(min_length=2)
    radius: float | list[float] = 1.0  # one value, or one per joint of `along`
    ringsPerSegment: int = Field(8, ge=1, le=256)
    sides: int = Field(12, ge=3, le=256)
    caps: bool = False


class CapsuleSource(StrictModel):
    radius: float = Field(gt=0)
    length: float = Field(gt=0)  # procedural.capsule needs a cylinder part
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
    b.add_mesh(MeshRecord(name=item.name, mark=b.mark(item, "name"), rest=None, faces=None,
                          uvs=None))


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
        rec.extra = {"ring": mesh.ring, "param": mesh.param}
    rec.rest = np.ascontiguousarray(rec.rest, dtype=np.float64)
    b.emit(MeshSourceOp(label=f"mesh {item.name}", inputs=(), outputs=(b.points_slot(item.name),),
                        origin=b.origin(rec.mark), rest=rec.rest))


def _procedural(item: MeshSpec, b: Builder):
    from rigc.kernels import procedural

    if item.tube is not None:
        tube = item.tube
        pts = []
        for i, joint in enumerate(tube.along):
            b.node(joint, b.mark(item, "tube", "along", i), transform=True, what="joint")
            pts.append(b.rest_world[joint][:3, 3])
        radius = tube.radius
        if isinstance(radius, list):
            if len(radius) != len(tube.along):
                raise SpecError(f"tube radius has {len(radius)} values for {len(tube.along)} "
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
    if min(g.divisions) < 1 or min(g.size) <= 0:
        raise SpecError("grid size must be positive and divisions at least 1",
                        b.mark(item, "grid"))
    if max(g.divisions) > MAX_GRID_DIVISIONS:
        raise SpecError(f"grid divisions are limited to {MAX_GRID_DIVISIONS} per side "
                        f"(got {list(g.divisions)})", b.mark(item, "grid", "divisions"))
    return procedural.grid(g.size, g.divisions, g.plane, g.center)


KINDS = [Kind(section="meshes", model=MeshSpec, declare=declare, lower=lower)]
