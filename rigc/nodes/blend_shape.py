"""Blend shapes: bind-space targets under the skin cluster, weights as attributes.

    deformers:
      - type: blendShape
        name: face                     # default <mesh>_blendShape
        mesh: head
        targets:
          - {name: smile, file: smile.obj}              # full shape, the mesh's vertex order
          - {name: brow, deltas: [[12, 0, 0.5, 0]]}     # sparse [vertex, dx, dy, dz]
          - {name: jaw, deltas: {file: jaw.npz}}        # npz: delta (V,3) or index + delta (K,3)
          - name: blink
            inbetweens: [{weight: 0.5, file: blink_half.obj}]
            file: blink.obj                             # the shape at weight 1
        - ...
    animation:
      face.smile: {keys: [[1, 0], [12, 1]]}

Each target is an attribute `<node>.<target>` (animatable, drivable by
expressions and driven keys; `weight:` sets its static value). Inbetweens
interpolate piecewise linearly (rigc.kernels.blendshape). `mirror: {mesh:
other}` reads the targets for another mesh and reflects them through the vertex
symmetry map (rigc.nodes.symmetry). A blend shape is
applied in bind space: it must come before any skin cluster on its mesh; on
one mesh, deformers apply in the order listed.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from rigc import slots
from rigc.compile.builder import AttrDef, Builder, MeshRecord, NodeInfo
from rigc.errors import Mark, SpecError
from rigc.nodes.registry import NodeKind
from rigc.nodes.symmetry import VertexMirror, vertex_map, vertex_mirror
from rigc.ops.blend_shape import BlendShapeOp
from rigc.spec.base import Identifier, StrictModel, _list_to_tuple

SparseDelta = Annotated[tuple[int, float, float, float], BeforeValidator(_list_to_tuple)]


class DeltasFile(StrictModel):
    """An npz with `delta`: (V, 3) dense, or with `index` (K,) and `delta` (K, 3)."""

    file: str


class ShapeSource(StrictModel):
    file: str | None = None  # a full shape (mesh file in the mesh's vertex order)
    deltas: list[SparseDelta] | DeltasFile | None = None


class Inbetween(ShapeSource):
    weight: float

    @model_validator(mode="after")
    def _one(self):
        if (self.file is None) == (self.deltas is None):
            raise ValueError("an inbetween needs exactly one of 'file' or 'deltas'")
        if self.weight == 0:
            raise ValueError("an inbetween's weight must not be 0 (the base shape)")
        return self


class TargetSpec(ShapeSource):
    name: Identifier
    weight: float = 0.0
    inbetweens: list[Inbetween] = Field(default_factory=list)

    @model_validator(mode="after")
    def _shapes(self):
        if self.file is not None and self.deltas is not None:
            raise ValueError("a target needs one of 'file' or 'deltas', not both")
        if self.file is None and self.deltas is None and not self.inbetweens:
            raise ValueError("a target needs 'file', 'deltas' or 'inbetweens'")
        return self


class BlendShapeSpec(StrictModel):
    type: Literal["blendShape"]
    name: Identifier | None = None
    mesh: Identifier
    targets: list[TargetSpec] = Field(min_length=1)
    envelope: float = 1.0
    mirror: VertexMirror | None = None  # the targets are another mesh's, reflected


# -- lowering helpers shared with correctives and human-to-beast ---------------

def check_bind_space(b: Builder, mesh: str, what: str, mark: Mark) -> None:
    """A bind-space deformer must come before every skin cluster on its mesh."""
    stages = {slots.points(mesh, k) for k in range(1, b.meshes[mesh].deformers + 1)}
    for op in b.ops:
        if op.OPCODE == "skinCluster" and stages & set(op.outputs):
            raise SpecError(f"{what} comes after {op.label} on mesh '{mesh}'; it deforms the "
                            "bind-space mesh, so list it before the skin cluster", mark)


def read_shape_file(b: Builder, rel: str, mesh: MeshRecord, what: str, mark: Mark) -> np.ndarray:
    """A full shape from a mesh file: (V, 3) points, vertex count checked against the mesh."""
    from rigc.io.meshio import read_mesh

    path = b.resolve_file(rel, mark)
    try:
        data = read_mesh(path, mark)
    except SpecError as exc:
        raise SpecError(exc.message.replace(str(path), rel), mark) from None
    if len(data.vertices) != len(mesh.rest):
        raise SpecError(f"{what}: '{rel}' has {len(data.vertices)} vertices but mesh "
                        f"'{mesh.name}' has {len(mesh.rest)}: a target must have the mesh's "
                        "vertices in the mesh's order", mark)
    return np.asarray(data.vertices, dtype=np.float64)


def sparse_rows(dense: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) deltas -> (vertex numbers, deltas) of the rows that are not exactly zero."""
    keep = np.flatnonzero(np.any(dense != 0.0, axis=1))
    return keep, dense[keep]


def inline_deltas(item_deltas, count: int, what: str, b: Builder, path: tuple) -> tuple:
    """[[vertex, dx, dy, dz], ...] -> (vertex numbers, (K, 3) deltas), checked."""
    rows = np.array([d[0] for d in item_deltas], dtype=np.int64)
    values = np.array([d[1:] for d in item_deltas], dtype=np.float64).reshape(-1, 3)
    for k, v in enumerate(rows):
        if not 0 <= v < count:
            raise SpecError(f"{what}: vertex {v} is out of range (the mesh has {count} "
                            "vertices)", b.doc.mark(path + (k,)))
    _, first, counts = np.unique(rows, return_index=True, return_counts=True)
    if (counts > 1).any():
        k = int(np.sort(first[counts > 1])[0])
        raise SpecError(f"{what}: vertex {rows[k]} is listed twice", b.doc.mark(path + (k,)))
    return rows, values


def npz_deltas(given: DeltasFile, count: int, what: str, b: Builder, mark: Mark) -> tuple:
    """Deltas from an npz (dense or index + delta) -> (vertex numbers, (K, 3) deltas)."""
    from rigc.io.npzdata import read_npz

    arrays = read_npz(b.resolve_file(given.file, mark), given.file, ("delta",), mark,
                      optional=("index",))
    delta = arrays["delta"].astype(np.float64)
    index = arrays["index"].astype(np.int64) if "index" in arrays else None
    if index is None:
        if delta.shape != (count, 3):
            raise SpecError(f"{what}: '{given.file}' has delta of shape {delta.shape}; the mesh "
                            f"has {count} vertices, so it needs ({count}, 3) (or index + delta)",
                            mark)
        index, delta = sparse_rows(delta)
    elif index.ndim != 1 or delta.shape != (len(index), 3):
        raise SpecError(f"{what}: '{given.file}' needs index (K,) and delta (K, 3), got "
                        f"{index.shape} and {delta.shape}", mark)
    elif len(index) and (index.min() < 0 or index.max() >= count):
        raise SpecError(f"{what}: '{given.file}' has vertex numbers outside 0..{count - 1}", mark)
    elif len(np.unique(index)) != len(index):
        raise SpecError(f"{what}: '{given.file}' lists a vertex twice", mark)
    if not np.isfinite(delta).all():
        raise SpecError(f"{what}: '{given.file}' has non-finite deltas", mark)
    return index, delta


def shape_deltas(src: ShapeSource, b: Builder, mesh: MeshRecord, what: str,
                 path: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(vertex numbers, (K, 3) deltas) of one shape given as a file or deltas."""
    count = len(mesh.rest)
    if src.file is not None:
        shape = read_shape_file(b, src.file, mesh, what, b.doc.mark(path + ("file",)))
        return sparse_rows(shape - mesh.rest)
    if isinstance(src.deltas, DeltasFile):
        return npz_deltas(src.deltas, count, what, b, b.doc.mark(path + ("deltas", "file")))
    return inline_deltas(src.deltas, count, what, b, path + ("deltas",))


def pack(shapes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shapes (index, delta) -> the op's (index, delta, ptr) arrays."""
    sizes = [len(i) for i, _ in shapes]
    ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    index = np.concatenate([i for i, _ in shapes] + [np.zeros(0, np.int64)]).astype(np.int64)
    delta = np.concatenate([d for _, d in shapes] + [np.zeros((0, 3))]).reshape(-1, 3)
    return index, delta, ptr


def declare_weights(name: str, kind: str, targets, envelope: float, b: Builder, mark: Mark,
                    marks) -> None:
    """The deformer node: `envelope` plus one weight attribute per target."""
    attrs = {"envelope": AttrDef(default=envelope)}
    for t, m in zip(targets, marks):
        if t.name in attrs:
            what = "is reserved (the deformer's envelope)" if t.name == "envelope" else \
                "is used twice"
            raise SpecError(f"target name '{t.name}' {what}", m)
        attrs[t.name] = AttrDef(default=float(getattr(t, "weight", 0.0)))
    b.add_node(NodeInfo(name=name, kind=kind, mark=mark, attrs=attrs))


# -- the blendShape kind ---------------------------------------------------------

def _name(item: BlendShapeSpec) -> str:
    return item.name or f"{item.mesh}_blendShape"


def declare(item: BlendShapeSpec, b: Builder) -> None:
    declare_weights(_name(item), "blendShape", item.targets, item.envelope, b,
                    b.mark(item, "type"),
                    [b.mark(item, "targets", i, "name") for i in range(len(item.targets))])


def lower(item: BlendShapeSpec, b: Builder) -> None:
    name = _name(item)
    mesh = b.mesh(item.mesh, b.mark(item, "mesh"))
    check_bind_space(b, item.mesh, f"blendShape '{name}'", b.mark(item, "type"))
    vmap = vertex_map(b, item.mirror, mesh, b.mark(item, "mirror"))
    shapes, knots, target_ptr = [], [], [0]
    for i, t in enumerate(item.targets):
        path = tuple(item._path) + ("targets", i)
        what = f"blendShape '{name}' target '{t.name}'"
        entries = [(ib.weight, ib, path + ("inbetweens", k)) for k, ib in enumerate(t.inbetweens)]
        if t.file is not None or t.deltas is not None:
            entries.append((1.0, t, path))
        weights = [w for w, _, _ in entries]
        if len(set(weights)) != len(weights):
            raise SpecError(f"{what}: two shapes at the same weight", b.doc.mark(path))
        for w, src, p in sorted(entries, key=lambda e: e[0]):
            shapes.append(vmap.sparse(*shape_deltas(src, b, vmap.source, what, p)))
            knots.append(w)
        target_ptr.append(len(knots))
    index, delta, ptr = pack(shapes)
    src, dst = b.push_deformer(item.mesh, name)
    weights = [slots.attribute(name, t.name) for t in item.targets]
    b.emit(BlendShapeOp(label=f"blendShape {name}", inputs=(src, slots.attribute(name, "envelope"), *weights),
                        outputs=(dst,), origin=b.origin(b.mark(item, "type")), index=index,
                        delta=delta, ptr=ptr, knots=np.array(knots, dtype=np.float64),
                        target_ptr=np.array(target_ptr, dtype=np.int64),
                        vertex_count=len(mesh.rest), target_names=[t.name for t in item.targets]))


def mirror(it) -> BlendShapeSpec:
    """A mirrored instance's copy: its targets stay the original's, reflected through the
    vertex symmetry map (`mirror:`, rigc.nodes.symmetry)."""
    return it.copy.model_copy(update={"mirror": vertex_mirror(it)})


KINDS = [NodeKind(section="deformers", model=BlendShapeSpec, type="blendShape", declare=declare,
              lower=lower, mirror=mirror)]
