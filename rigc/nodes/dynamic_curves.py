"""Dynamic curves: base-locked hair, tails, ears, straps (Maya's nHair follicle curves).

    dynamicCurves:
      - name: tail_dyn              # a node with the settings as animatable attributes
        chain: [tail_1, tail_2, tail_3, tail_4]   # a parent-child joint chain, or:
        # points: [[0, 150, 0], [0, 150, -4], ...]  + parent: head (rest world positions)
        # on: {mesh: scalp, count: 200, length: 12, segments: 12, seed: 1}
        pointLock: base             # base | tip | both | none (default base)
        gravity: [0, -980, 0]       # default: -980 cm/s^2 in cm specs, -9.8 m/s^2 in m
        stiffness: 0                # bending, 1/s^2 per unit point mass (XPBD compliance 1/k)
        startCurveAttract: 0        # 0..1: fraction of the way to the rest shape per frame
        damping: 0                  # 1/s: decay rate of motion relative to the rest shape
        drag: 0                     # 1/s: decay rate of motion relative to still air
        substeps: 4
        iterations: 2               # constraint iterations per substep
        startFrame: 1               # default: the spec's first frame
        colliders:
          - sphere: {node: head, radius: 12, offset: [0, 4, 0]}   # offset in node space
          - capsule: {from: neck, to: head, radius: 9}
        drive: [tail_1, tail_2, tail_3, tail_4]   # aim these joints along the curve
        tube: {radius: 0.1, sides: 4}             # a mesh <name>_tube, one tube per strand
        locators: false             # true: transforms <name>_point0..N-1 at the curve's points

Every curve of an entry has the same number of points. The rest shape is the
curve as its source animates it: the joints' world positions (with `drive`, the
chain's FK pose from its animated channels), the points carried rigidly by their
parent's world matrix (relative to its rest), or strands rooted on the deformed
mesh (each root's triangle carries its strand: Maya's follicles). Locked points
follow the rest shape exactly; the others are simulated (rigc.kernels.strands:
XPBD, inextensible segments, bending compliance 1 / stiffness, damping and drag
as exact exponential decays). The settings gravityX/Y/Z, stiffness,
startCurveAttract, damping, drag, substeps and iterations are attributes of the
node, so animation, expressions and driven keys may change them per frame (the
counts are rounded, into [1, 64]); startFrame cannot be (the simulation's time
grid starts there). Frames at and before startFrame give the rest shape.

`drive` aims each joint of the chain (which must be the `chain` itself) at the
next curve point (rigc.ops.dynamic_curves.aim_chain: the rest orientation
transported along the curve, no flips); the end joint keeps its FK local
rotation. Without a base lock the start joint also moves onto the curve. The
driven channels are ordinary attributes: downstream constraints, expressions,
skin clusters and exports see them. A joint may have only one driver.

`locators: true` (a `chain` or `points` set: one curve) adds a transform node per
curve point, `<name>_point<i>`, whose world matrix is a translation to the
simulated point: a spline IK handle's `curve: {cvs: [...]}` can name them, so the
dynamic curve drives a spline-IK chain's curve (the course's shoulder). They may
not have children (their world matrix is the simulation's).

`on:` places `count` roots area-uniformly on the mesh's rest surface (numpy's
PCG64 seeded by `seed`), each strand growing `length` along the surface normal in
`segments` equal segments. Caps: count <= MAX_STRANDS, segments <= MAX_SEGMENTS,
and count x (segments + 1) <= MAX_POINTS.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import AttrDef, Builder, MeshRecord, NodeInfo
from rigc.errors import SpecError
from rigc.kernels import strands
from rigc.nodes.ik_chain import chain_fields, claim_chain
from rigc.nodes.jiggle import start_frame
from rigc.nodes.registry import NodeKind
from rigc.ops.dynamic_curves import DynamicCurvesOp, StrandTubeOp, root_frames
from rigc.spec.base import Identifier, StrictModel, Vec3
from rigc import slots

MAX_STRANDS = 20_000
MAX_SEGMENTS = 128
MAX_POINTS = 1_000_000


class SphereCollider(StrictModel):
    node: Identifier
    radius: float = Field(gt=0)
    offset: Vec3 = (0.0, 0.0, 0.0)


class CapsuleCollider(StrictModel):
    start: Identifier = Field(alias="from")
    to: Identifier
    radius: float = Field(gt=0)


class Collider(StrictModel):
    sphere: SphereCollider | None = None
    capsule: CapsuleCollider | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.sphere is None) == (self.capsule is None):
            raise ValueError("a collider is exactly one of 'sphere', 'capsule'")
        return self


class OnMesh(StrictModel):
    mesh: Identifier
    count: int = Field(ge=1, le=MAX_STRANDS)
    length: float = Field(gt=0)
    segments: int = Field(ge=1, le=MAX_SEGMENTS)
    seed: int = 0


class TubeSpec(StrictModel):
    radius: float = Field(gt=0)
    sides: int = Field(4, ge=3, le=64)


class DynamicCurvesSpec(StrictModel):
    name: Identifier
    chain: list[Identifier] | None = Field(None, min_length=2)
    points: list[Vec3] | None = Field(None, min_length=2)
    parent: Identifier | None = None
    on: OnMesh | None = None
    pointLock: Literal["base", "tip", "both", "none"] = "base"
    gravity: Vec3 | None = None
    stiffness: float = Field(0.0, ge=0, le=1e12)
    startCurveAttract: float = Field(0.0, ge=0, le=1)
    damping: float = Field(0.0, ge=0, le=1e6)
    drag: float = Field(0.0, ge=0, le=1e6)
    substeps: int = Field(4, ge=1, le=strands.MAX_SUBSTEPS)
    iterations: int = Field(2, ge=1, le=strands.MAX_ITERATIONS)
    startFrame: float | None = None
    colliders: list[Collider] = Field(default_factory=list)
    drive: list[Identifier] | None = None
    tube: TubeSpec | None = None
    locators: bool = False

    @model_validator(mode="after")
    def _one_source(self):
        given = [k for k in ("chain", "points", "on") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("dynamic curves need exactly one of 'chain', 'points', 'on'"
                             + (f" (got {', '.join(given)})" if given else ""))
        if self.parent is not None and self.points is None:
            raise ValueError("'parent' is for 'points' curves")
        if self.locators and self.on is not None:
            raise ValueError("'locators' is for one curve ('chain' or 'points'), not 'on'")
        return self


def declare(item: DynamicCurvesSpec, b: Builder) -> None:
    gravity = item.gravity or ((0.0, -980.0, 0.0) if b.spec.units == "cm" else (0.0, -9.8, 0.0))
    values = dict(zip(strands.SETTINGS, (*gravity, item.stiffness, item.startCurveAttract,
                                         item.damping, item.drag, item.substeps,
                                         item.iterations)))
    attrs = {k: AttrDef(default=float(v)) for k, v in values.items()}
    attrs["startCurveAttract"] = AttrDef(default=item.startCurveAttract, minimum=0.0, maximum=1.0)
    for k in ("stiffness", "damping", "drag"):
        attrs[k].minimum = 0.0
    for k in ("substeps", "iterations"):
        attrs[k] = AttrDef(default=float(values[k]), minimum=1.0, maximum=64.0, value_type="int")
    b.add_node(NodeInfo(name=item.name, kind="dynamicCurves", mark=b.mark(item, "name"),
                        attrs=attrs))
    if item.tube is not None:
        b.add_mesh(MeshRecord(name=f"{item.name}_tube", mark=b.mark(item, "tube"), rest=None,
                              faces=None, uvs=None))
    for name in _point_names(item):
        b.add_node(NodeInfo(name=name, kind="curvePoint", mark=b.mark(item, "locators"),
                            attrs={}, is_transform=True, world_op=True))


def _point_names(item) -> list[str]:
    if not item.locators:
        return []
    count = len(item.chain if item.chain is not None else item.points)
    return [f"{item.name}_point{i}" for i in range(count)]


def _label(item) -> str:
    return f"dynamicCurves {item.name}"


def _move_start(item) -> bool:
    return item.pointLock not in ("base", "both")


def drive(item: DynamicCurvesSpec, b: Builder) -> None:
    """Claim the driven chain's channels (the IK handles' layout, rigc.nodes.ik_chain);
    the point nodes' rest world matrices (translations to the rest points)."""
    if item.locators:
        for name, point in zip(_point_names(item), _rest_points(item, b)[0]):
            world = np.eye(4)
            world[:3, 3] = point
            b.rest_world[name] = world
    if item.drive is None:
        return
    mark = b.mark(item, "drive")
    if item.chain is None or list(item.drive) != list(item.chain):
        raise SpecError("'drive' must list the curve's own 'chain' joints, in order", mark)
    _check_chain(item, b)
    claim_chain(b, list(item.chain), _label(item), mark, _move_start(item))


def _check_chain(item, b: Builder) -> None:
    """Every chain joint exists and is the child of the one before (a located error)."""
    for i, name in enumerate(item.chain):
        info = b.node(name, b.mark(item, "chain", i), transform=True, what="joint")
        if i and info.parent != item.chain[i - 1]:
            raise SpecError(f"'{name}' is not a child of '{item.chain[i - 1]}': a chain is a "
                            "parent-child chain of joints", b.mark(item, "chain", i))


def _rest_points(item, b: Builder) -> np.ndarray:
    """(1, N, 3) rest world positions of a chain or points curve."""
    if item.chain is not None:
        _check_chain(item, b)
        return np.array([[b.rest_world[j][:3, 3] for j in item.chain]])
    return np.array([item.points], dtype=np.float64)


def lower(item: DynamicCurvesSpec, b: Builder) -> None:
    fields: dict = {}
    inputs: list[str] = []
    outputs: list[str] = []
    mode = "points"
    if item.chain is not None:
        rest = _rest_points(item, b)
        mode = "fk" if item.drive is not None else "chain"
        if item.drive is not None:
            fields = chain_fields(b, list(item.chain), _move_start(item))
            inputs, outputs = list(fields.pop("inputs")), list(fields.pop("outputs"))
        else:
            inputs = [b.world(j) for j in item.chain]
    elif item.points is not None:
        rest = _rest_points(item, b)
        if item.parent is not None:
            b.node(item.parent, b.mark(item, "parent"), transform=True)
            inputs = [b.world(item.parent)]
            fields["parent_rest_inverse"] = np.linalg.inv(b.rest_world[item.parent])
    else:
        mode = "mesh"
        rest, mesh_fields = _grow(item, b)
        fields.update(mesh_fields)
        inputs = [b.points_slot(item.on.mesh)]
    lengths = np.linalg.norm(np.diff(rest, axis=1), axis=-1)
    scale = max(1.0, float(np.abs(rest).max()))
    if not (lengths > 1e-9 * scale).all():
        s, i = np.argwhere(~(lengths > 1e-9 * scale))[0]
        where = "chain" if item.chain is not None else "points" if item.points is not None \
            else "on"
        what = (f"{item.chain[i]} -> {item.chain[i + 1]}" if item.chain is not None
                else f"points {i} -> {i + 1}" + (f" of strand {s}" if mode == "mesh" else ""))
        raise SpecError(f"dynamic curves '{item.name}': zero-length segment {what}",
                        b.mark(item, where, int(i)) if where != "on" else b.mark(item, where))
    inputs += [slots.attribute(item.name, k) for k in strands.SETTINGS]
    inputs += _collider_inputs(item, b)
    spheres = [c.sphere for c in item.colliders if c.sphere is not None]
    capsules = [c.capsule for c in item.colliders if c.capsule is not None]
    count = rest.shape[1]
    inv_mass = np.ones(count)
    if item.pointLock in ("base", "both"):
        inv_mass[0] = 0.0
    if item.pointLock in ("tip", "both"):
        inv_mass[-1] = 0.0
    curves = slots.attribute(item.name, "curves")
    points = [b.world(n) for n in _point_names(item)]
    op = DynamicCurvesOp(
        label=_label(item), inputs=tuple(inputs), outputs=tuple(outputs + [curves] + points),
        point_count=len(points),
        origin=b.origin(b.mark(item, "name")), start_frame=start_frame(item, b),
        substeps=item.substeps, mode=mode, drives=item.drive is not None, rest_points=rest,
        lengths=lengths, inv_mass=inv_mass,
        sphere_offset=np.array([s.offset for s in spheres], dtype=np.float64).reshape(-1, 3),
        sphere_radius=np.array([s.radius for s in spheres], dtype=np.float64),
        capsule_radius=np.array([c.radius for c in capsules], dtype=np.float64), **fields)
    b.emit(op)
    if item.tube is not None:
        _tube(item, b, curves, rest)


def _collider_inputs(item, b: Builder) -> list[str]:
    """World matrices: one per sphere, then (from, to) per capsule; names checked."""
    spheres, capsules = [], []
    for k, c in enumerate(item.colliders):
        if c.sphere is not None:
            b.node(c.sphere.node, b.mark(item, "colliders", k, "sphere", "node"), transform=True)
            spheres.append(b.world(c.sphere.node))
        else:
            for field in ("from", "to"):
                name = c.capsule.start if field == "from" else c.capsule.to
                b.node(name, b.mark(item, "colliders", k, "capsule", field), transform=True)
                capsules.append(b.world(name))
    return spheres + capsules


def _grow(item, b: Builder):
    """Strands on a mesh: (rest (S, N, 3), the op's root fields)."""
    on = item.on
    mark = b.mark(item, "on")
    if on.count * (on.segments + 1) > MAX_POINTS:
        raise SpecError(f"count x (segments + 1) = {on.count * (on.segments + 1)} points is "
                        f"above the cap of {MAX_POINTS}", mark)
    mesh = b.mesh(on.mesh, b.mark(item, "on", "mesh"))
    vertices = np.asarray(mesh.rest, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0:
        raise SpecError(f"mesh '{on.mesh}' has no faces to grow strands on",
                        b.mark(item, "on", "mesh"))
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not area.sum() > 0:
        raise SpecError(f"mesh '{on.mesh}' has no area to grow strands on",
                        b.mark(item, "on", "mesh"))
    rng = np.random.default_rng(on.seed)
    face = rng.choice(len(faces), size=on.count, p=area / area.sum())
    u, v = rng.random(on.count), rng.random(on.count)
    flip = u + v > 1.0
    u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
    bary = np.stack([1.0 - u - v, u, v], axis=1)
    chosen = faces[face]
    origin, rot = root_frames(vertices, chosen, bary)
    along = np.linspace(0.0, on.length, on.segments + 1)
    local = np.zeros((on.count, on.segments + 1, 3))
    local[..., 1] = along  # the frame's Y axis is the triangle's normal
    rest = np.einsum("sij,snj->sni", rot, local) + origin[:, None]
    return rest, {"root_faces": chosen, "root_bary": bary, "root_local": local}


def _tube(item, b: Builder, curves: str, rest: np.ndarray) -> None:
    from rigc.kernels import strand_tube

    name = f"{item.name}_tube"
    rec = b.meshes[name]
    tangent, normal = strand_tube.first_frames(rest)
    vertices = strand_tube.rings(rest[None], tangent, normal, item.tube.radius, item.tube.sides)
    rec.rest = np.ascontiguousarray(vertices[0])
    rec.faces = strand_tube.faces(*rest.shape[:2], item.tube.sides)
    b.emit(StrandTubeOp(label=f"tube {name}", inputs=(curves,),
                        outputs=(b.points_slot(name),), origin=b.origin(b.mark(item, "tube")),
                        radius=float(item.tube.radius), sides=int(item.tube.sides),
                        rest_tangent=tangent, rest_normal=normal))


KINDS = [NodeKind(section="dynamicCurves", model=DynamicCurvesSpec, declare=declare, drive=drive,
              lower=lower)]
