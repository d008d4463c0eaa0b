"""Corrective shapes sculpted in pose space, inverted to bind space at build time.

    deformers:
      - type: corrective
        name: arm_correctives          # default <mesh>_corrective
        mesh: arm_skin
        targets:
          - name: bicep_bulge
            pose: {elbow.rotateY: -90}    # everything else at rest (static values)
            sculpt: bicep_sculpt.obj      # the skinned mesh as sculpted at that pose
            # or offsets: [[vertex, dx, dy, dz], ...] or {file: o.npz} (as blend-shape deltas):
            #   world-space offsets from the skinned mesh at the pose
      - {type: skinCluster, mesh: arm_skin, ...}
    drivenKeys:
      - driven: arm_correctives.bicep_bulge
        curves: [{driver: elbow.rotateY, keys: [[0, 0], [-90, 1]], tangents: linear}]

A corrective node is a blend shape (one weight attribute per target) placed
before the skin cluster it is inverted through: the first skin cluster after
it on its mesh (only blend shapes may sit between them). In the finalize
phase the compiled rig is evaluated at every target's pose with the
corrective's deltas at zero; the skin cluster's output is affine in each
vertex (out = A p + t, A = Σ w M for linear skinning, including envelope,
dual-quaternion and per-frame bind matrices), and A is read off exactly by
evaluating the skin cluster at p and p + each unit axis. Then
    r_i = A_i^-1 (sculpt_i - skinned_i)       (per vertex, pose i)
and the bind-space deltas D solve W D = R, W_ij being target j's effective
weight (weight × envelope) at pose i: at every sculpt pose the output equals
its sculpt, even when several targets are on at once. W must be invertible
(a target's driver must turn it on at its own pose), else a build error.

Fallback near singular matrices: where A_i has a singular value below 1e-3
of its largest (the skin has collapsed that direction, e.g. a 180° roll
between two influences), the truncated pseudo-inverse is used: the part of
the sculpt along the collapsed direction is dropped (minimum-norm
least-squares) rather than amplified without bound. The number of such
vertices is reported in `program.summary["correctives"]`, with each
target's stored vertex count.

Negligible deltas are not stored. The tolerance is tol = 1e-9 × the
diagonal of the mesh's bind-space bounding box (a size that does not depend
on where the mesh sits or on the pose; 0 for a single point, then only exact
zeros count as none): a sculpt offset shorter than tol counts as none, and
so does a delta row shorter than tol. Dropping a row changes the bind-space
point by less than weight × tol (then through the skin's linear part),
far below any sculpt's precision. Without this, weights that are ~1e-13
instead of exactly 0 at the other targets' poses (pose readers evaluated in
floating point) make the solve give every target a ~1e-13 share of every
other sculpt: each target would store the union of all sculpts' vertices.
Poses are evaluated at the first frame of the spec's range (it matters only
to expressions reading `frame` or `time`).

The sculpt workflow: `program.summary["sculpt_poses"][corrective][target]` holds
the {node.attr: value} of each sculpt pose (every animated attribute at its
static value, then the pose), which `rigc pose --at-pose` sets, with the
corrective's envelope at 0, to write the mesh to sculpt on; compiled with
`draft_sculpts` (Builder), a sculpt file that does not exist yet is a located
warning and its target has no deltas. A sculpt file that moves a vertex farther
than SCULPT_REACH (0.1) × the mesh's size (its bind-space bounding-box diagonal)
from the skinned mesh at its pose is a located build warning: a corrective is a
small fix, so it was most likely sculpted at another pose. A sculpt with the
wrong vertex count is an error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc import slots
from rigc.compile.builder import Builder
from rigc.errors import SpecError
from rigc.evaluate.ops import EvalContext
from rigc.nodes.blend_shape import (DeltasFile, SparseDelta, check_bind_space, declare_weights,
                                    inline_deltas, npz_deltas, pack, read_shape_file)
from rigc.nodes.registry import NodeKind
from rigc.nodes.symmetry import VertexMirror, vertex_map, vertex_mirror
from rigc.ops.blend_shape import BlendShapeOp
from rigc.spec.base import AttrAddress, Identifier, StrictModel

RCOND = 1e-3  # singular values below RCOND × the largest are dropped (see module docstring)
UNCHANGED = 1e-9  # offsets and deltas below UNCHANGED × bounding-box diagonal are none
SCULPT_REACH = 0.1  # a sculpt moving a vertex farther than this × the mesh's size: a warning


class CorrectiveTarget(StrictModel):
    name: Identifier
    pose: dict[AttrAddress, float] = Field(default_factory=dict)
    sculpt: str | None = None
    offsets: list[SparseDelta] | DeltasFile | None = None
    weight: float = 0.0

    @model_validator(mode="after")
    def _one(self):
        if (self.sculpt is None) == (self.offsets is None):
            raise ValueError("a corrective target needs exactly one of 'sculpt' or 'offsets'")
        return self


class CorrectiveSpec(StrictModel):
    type: Literal["corrective"]
    name: Identifier | None = None
    mesh: Identifier
    targets: list[CorrectiveTarget] = Field(min_length=1)
    envelope: float = 1.0
    mirror: VertexMirror | None = None  # the sculpts/offsets are another mesh's, reflected


@dataclass
class _Pending:
    """What finalize needs: the op to fill and each target's pose and sculpt."""

    op: BlendShapeOp
    stage: int  # the op writes <mesh>.points@stage
    poses: list[dict[str, float]]  # base slot -> value
    sculpts: list[tuple]  # ("file", (V,3) points, None) | ("offsets", vertex numbers, (K,3))
    marks: list  # each target's sculpt (or offsets) mark, for the sculpt check's warnings


def _name(item: CorrectiveSpec) -> str:
    return item.name or f"{item.mesh}_corrective"


def declare(item: CorrectiveSpec, b: Builder) -> None:
    declare_weights(_name(item), "corrective", item.targets, item.envelope, b,
                    b.mark(item, "type"),
                    [b.mark(item, "targets", i, "name") for i in range(len(item.targets))])


def _pose(target: CorrectiveTarget, b: Builder, path: tuple) -> dict[str, float]:
    out = {}
    for address, value in target.pose.items():
        mark = b.doc.mark(path + ("pose", address), key=True)
        slot = b.attr_address(address, mark)
        d = b.drivers.get(slot)
        if d is not None and not d.blends:
            raise SpecError(f"pose sets '{address}', which is driven by {d.label}; pose the "
                            "driver's inputs instead", mark)
        out[b.base(slot)] = float(value)
    return out


def lower(item: CorrectiveSpec, b: Builder) -> None:
    name = _name(item)
    mesh = b.mesh(item.mesh, b.mark(item, "mesh"))
    check_bind_space(b, item.mesh, f"corrective '{name}'", b.mark(item, "type"))
    vmap = vertex_map(b, item.mirror, mesh, b.mark(item, "mirror"))
    count = len(vmap.source.rest)  # the data's vertex numbers are the source mesh's
    poses, sculpts, marks = [], [], []
    for i, t in enumerate(item.targets):
        path = tuple(item._path) + ("targets", i)
        what = f"corrective '{name}' target '{t.name}'"
        poses.append(_pose(t, b, path))
        marks.append(b.doc.mark(path + ("sculpt" if t.sculpt is not None else "offsets",)))
        if t.sculpt is not None and b.draft_sculpts and not b.resolve_file(t.sculpt,
                                                                           marks[-1]).exists():
            b.warn(f"{what}: sculpt '{t.sculpt}' does not exist yet; the target has no deltas "
                   "until it does", marks[-1])
            sculpts.append(("offsets", np.zeros(0, np.int64), np.zeros((0, 3))))
        elif t.sculpt is not None:
            points = read_shape_file(b, t.sculpt, vmap.source, what, marks[-1])
            sculpts.append(("file", vmap.points(points), None))
        elif isinstance(t.offsets, DeltasFile):
            sculpts.append(("offsets", *vmap.sparse(*npz_deltas(
                t.offsets, count, what, b, b.doc.mark(path + ("offsets", "file"))))))
        else:
            sculpts.append(("offsets", *vmap.sparse(*inline_deltas(t.offsets, count, what, b,
                                                                   path + ("offsets",)))))
    count = len(item.targets)
    index, delta, ptr = pack([(np.zeros(0, np.int64), np.zeros((0, 3)))] * count)
    src, dst = b.push_deformer(item.mesh, name)
    weights = [slots.attribute(name, t.name) for t in item.targets]
    op = b.emit(BlendShapeOp(label=f"corrective {name}", inputs=(src, slots.attribute(name, "envelope"), *weights),
                             outputs=(dst,), origin=b.origin(b.mark(item, "type")), index=index,
                             delta=delta, ptr=ptr, knots=np.ones(count),
                             target_ptr=np.arange(count + 1, dtype=np.int64),
                             vertex_count=len(mesh.rest),
                             target_names=[t.name for t in item.targets]))
    b.state.setdefault("correctives", {})[name] = _Pending(op, mesh.deformers, poses, sculpts,
                                                                  marks)


def _skin_after(program, mesh: str, stage: int, label: str, mark):
    """The first skin cluster reading this mesh after `stage`; only blend shapes between."""
    writers = {}
    for op in program.ops:
        for slot in op.outputs:
            staged = slots.mesh_stage(slot)
            if staged is not None and staged[0] == mesh:
                writers[staged[1]] = op
    k = stage + 1
    while k in writers:
        op = writers[k]
        if op.OPCODE == "skinCluster":
            return op
        if op.OPCODE != "blendShape":
            raise SpecError(f"{label} is inverted through the skin cluster after it, but "
                            f"{op.label} sits between them", mark)
        k += 1
    raise SpecError(f"{label} needs a skin cluster after it on mesh '{mesh}' (its sculpts are "
                    "inverted through the skinning)", mark)


def evaluate_poses(program, b: Builder, poses: list[dict[str, float]],
                   until) -> tuple[dict, EvalContext]:
    """Run the program once for all poses (one per frame row): every animated
    base value at its static value, then each pose's values; stops before `until`."""
    count = len(poses)
    fixed: dict[str, np.ndarray] = {}
    for slot in b.animated:
        base = b.base(slot)
        fixed[base] = np.full(count, b.attr_def(slot).default)
    for i, pose in enumerate(poses):
        for slot, value in pose.items():
            if slot not in fixed:
                fixed[slot] = np.full(count, b.attr_def(slots.unstaged(slot)).default)
            fixed[slot][i] = value
    ctx = EvalContext(frames=np.full(count, program.frame_range[0]), fps=program.fps,
                      program=program)
    upstream = _upstream(program.ops, until)  # e.g. never another mesh's simulation
    env: dict[str, np.ndarray] = {}
    with np.errstate(all="ignore"):
        for op in program.ops:
            if op is until:
                break
            if id(op) not in upstream:
                continue
            op.run(env, ctx)
            for slot in op.outputs:
                if slot in fixed:
                    env[slot] = fixed[slot]
    return env, ctx


def _upstream(ops, target) -> set[int]:
    """ids of the ops `target` depends on, directly or not."""
    producer = {slot: op for op in ops for slot in op.outputs}
    seen: set[int] = set()
    stack = [producer[s] for s in target.inputs if s in producer]
    while stack:
        op = stack.pop()
        if id(op) in seen:
            continue
        seen.add(id(op))
        stack += [producer[s] for s in op.inputs if s in producer]
    return seen


def skin_affine(skin, env: dict, ctx: EvalContext, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(skinned (T,V,3), A (T,V,3,3)): the skin op's output and its exact
    per-vertex linear part, from its output at p and p + each unit axis."""
    points = np.broadcast_to(env[skin.inputs[0]], (count,) + env[skin.inputs[0]].shape[1:])
    trial = {s: np.concatenate([np.broadcast_to(env[s], (count,) + env[s].shape[1:])] * 4)
             if len(env[s]) > 1 else env[s] for s in skin.inputs[1:]}
    trial[skin.inputs[0]] = np.concatenate([points] + [points + np.eye(3)[a] for a in range(3)])
    with np.errstate(all="ignore"):
        skin.run(trial, EvalContext(frames=np.concatenate([ctx.frames] * 4), fps=ctx.fps))
    out = trial[skin.outputs[0]].reshape(4, count, -1, 3)
    return out[0], np.stack([out[a + 1] - out[0] for a in range(3)], axis=-1)


def solve_truncated(a: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = A^+ rhs per vertex (A (...,3,3), rhs (...,3)), singular values below
    RCOND × the largest dropped; returns (x, mask of vertices that needed it)."""
    u, s, vt = np.linalg.svd(a)
    keep = s > RCOND * s[..., :1]
    inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    y = inv * (np.swapaxes(u, -1, -2) @ rhs[..., None])[..., 0]
    return (np.swapaxes(vt, -1, -2) @ y[..., None])[..., 0], ~keep.all(axis=-1)


def finalize(item: CorrectiveSpec, b: Builder, program) -> None:
    name = _name(item)
    pending: _Pending = b.state["correctives"][name]
    mark = b.mark(item, "type")
    skin = _skin_after(program, item.mesh, pending.stage, f"corrective '{name}'", mark)
    count = len(item.targets)
    env, ctx = evaluate_poses(program, b, pending.poses, skin)
    weights = np.empty((count, count))
    envelope = np.broadcast_to(env[slots.attribute(name, "envelope")], (count,))
    for j, t in enumerate(item.targets):
        weights[:, j] = np.broadcast_to(env[slots.attribute(name, t.name)], (count,)) * envelope
    _check_weights(weights, item, b)
    skinned, a = skin_affine(skin, env, ctx, count)
    residual = np.zeros_like(skinned)
    for i, (kind, *data) in enumerate(pending.sculpts):
        if kind == "file":
            residual[i] = data[0] - skinned[i]
        else:
            residual[i][data[0]] = data[1]
    rest = b.mesh(item.mesh, b.mark(item, "mesh")).rest
    size = float(np.linalg.norm(np.ptp(rest, axis=0)))  # meshes have vertices
    tol = UNCHANGED * size
    _check_sculpts(item, b, pending, residual, size)
    moved = np.linalg.norm(residual, axis=-1) > tol  # (T, V): what each sculpt moves
    pose, vertex = np.nonzero(moved)
    local = np.zeros_like(residual)
    local[pose, vertex], singular = solve_truncated(a[pose, vertex], residual[pose, vertex])
    changed = np.flatnonzero(moved.any(axis=0))
    deltas = np.linalg.solve(weights, local[:, changed].reshape(count, -1))
    deltas = deltas.reshape(count, len(changed), 3)
    shapes = []
    for j in range(count):
        keep = np.linalg.norm(deltas[j], axis=1) > tol
        shapes.append((changed[keep].astype(np.int64), deltas[j][keep]))
    pending.op.set_shapes(*pack(shapes))
    program.summary.setdefault("correctives", {})[name] = {
        "targets": {t.name: len(s[0]) for t, s in zip(item.targets, shapes)},
        "singular_vertices": len(np.unique(vertex[singular])),
    }
    program.summary.setdefault("sculpt_poses", {})[name] = {
        t.name: sculpt_pose(b, t) for t in item.targets}


def sculpt_pose(b: Builder, target: CorrectiveTarget) -> dict[str, float]:
    """{node.attr: value}: the values `rigc pose --at-pose` sets for this target, every
    animated attribute at its static value, then the target's pose (as evaluate_poses)."""
    out = {slot: float(b.attr_def(slot).default) for slot in b.animated}
    out.update({address: float(value) for address, value in target.pose.items()})
    return out


def _check_sculpts(item: CorrectiveSpec, b: Builder, pending: _Pending, residual: np.ndarray,
                   size: float) -> None:
    """Warn about a sculpt file that moves a vertex farther than SCULPT_REACH × the mesh's
    size (its bind-space bounding-box diagonal) from the skinned mesh at its pose: a fix is
    small, so it was most likely sculpted at another pose. residual (T, V, 3)."""
    for i, (kind, *_) in enumerate(pending.sculpts):
        if kind != "file":
            continue
        reach = np.linalg.norm(residual[i], axis=1)
        worst = int(np.argmax(reach))
        if reach[worst] > SCULPT_REACH * size:
            t = item.targets[i]
            b.warn(f"corrective '{_name(item)}' target '{t.name}': sculpt '{t.sculpt}' moves "
                   f"vertex {worst} by {reach[worst]:.4g} ({reach[worst] / size:.2f} × the "
                   f"mesh's size {size:.4g}; more than {SCULPT_REACH:g} × is suspect): was it "
                   f"sculpted at another pose? `rigc pose SPEC --at-pose "
                   f"{_name(item)}.{t.name}` writes the mesh to sculpt on", pending.marks[i])


def _check_weights(weights: np.ndarray, item: CorrectiveSpec, b: Builder) -> None:
    """W must be well conditioned; name a target that is off at its own pose."""
    for j, t in enumerate(item.targets):
        if abs(weights[j, j]) < 1e-6:
            raise SpecError(f"corrective target '{t.name}' has weight {weights[j, j]:g} at its own "
                            "sculpt pose; its driver must turn it on there",
                            b.mark(item, "targets", j, "name"))
    if np.linalg.cond(weights) > 1e8:
        raise SpecError("the corrective targets' weights at their sculpt poses are (nearly) "
                        "linearly dependent: two targets are on together at the same poses",
                        b.mark(item, "targets"))


def mirror(it) -> CorrectiveSpec:
    """A mirrored instance's copy: sculpts and offsets stay the original's, reflected
    through the vertex symmetry map (`mirror:`); each pose value mirrors like an animation
    value of the same attribute (rigc.spec.mirror.InstanceMirror.attr_rule)."""
    targets = []
    for i, t in enumerate(it.copy.targets):
        pose = {}
        for address, value in t.pose.items():
            s, o = it.mirror.attr_rule(address, it.mark("targets", i, "pose", address, key=True))
            pose[address] = s * value + o
        targets.append(t.model_copy(update={"pose": pose}) if t.pose else t)
    return it.copy.model_copy(update={"mirror": vertex_mirror(it), "targets": targets})


KINDS = [NodeKind(section="deformers", model=CorrectiveSpec, type="corrective", declare=declare,
              lower=lower, finalize=finalize, mirror=mirror)]
