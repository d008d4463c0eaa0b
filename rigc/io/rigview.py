"""What exporters (glTF, USD) need from a compiled program, read off its rig description.

Works for a spec and a compiled .rigc alike. The node hierarchy and kinds
come from the program's skeleton (rigc.evaluate.rig), each mesh's deformer
stack from its records there, and per-frame values from rigc's own
evaluation, written as each node's local channels relative to its spec
parent (rigc.io.local_trs), so IK, constraints and expressions are all
baked into the joints' local animation.

A format stores a skinned mesh as: morph targets (bind space) -> one linear
blend skin. A mesh whose stack is exactly that (a linear skin cluster with
envelope 1, after any number of morph-target deformers) exports losslessly.
Anything else (dual-quaternion skinning, post deformers, an animated
envelope) is either baked into one morph target per frame
(`bake_deformers=True`: the bind-space displacement that the exported linear
skin turns into rigc's output) or left out; both cases are reported in
`RigExport.lossy`, as is every node written as its nearest TRS, with the
frames and how far that moves each mesh. How a deformer exports is its op
kind's own answer (the record's `export`, from Op.export_mode); a deformer
whose op has `influence_slots` (a skin cluster) provides the skin binding.

Blend-shape hook: a deformer op whose output is its input points plus a
linear combination of bind-space deltas (out = in + Σ c_t · delta_t, the
coefficients per frame, e.g. inbetween hat functions of a target weight)
declares it with a method `morph_targets(self, values) -> (names (T,),
deltas (T, V, 3), weights (F, T))`, where `values` maps each of the op's
input slots to its (F, ...) value at the exported frames (its export mode is
then "morphTargets"); exporters write the deltas as glTF morph targets /
UsdSkel blend shapes with the coefficients as animated weights.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc.errors import EvalError
from rigc.evaluate.program import Program, check_finite
from rigc.evaluate.rig import Deformer
from rigc.io.local_trs import export_locals, frame_ranges

MESH_TOL = 1e-9  # relative to the mesh's size: an approximated node moving it more is reported


@dataclass
class SkinBinding:
    """One linear blend skin: p' = Σ_k weight · world[index] · bind_inverse[index] · p."""

    influences: list[str]
    bind_inverse: np.ndarray  # (J, 4, 4)
    index: np.ndarray  # (V, K) int64, into influences
    weight: np.ndarray  # (V, K) float64, rows sum to 1


@dataclass
class MeshExport:
    name: str
    rest: np.ndarray  # (V, 3) bind-space points
    faces: np.ndarray  # (M, 3)
    uvs: np.ndarray | None
    skin: SkinBinding | None
    final: np.ndarray  # (F, V, 3) rigc's output (world, spec units)
    morph_names: list[str] = field(default_factory=list)
    morph_deltas: np.ndarray | None = None  # (T, V, 3)
    morph_weights: np.ndarray | None = None  # (F, T)
    loss: str | None = None  # its line in RigExport.lossy: deformers a linear skin cannot carry
    node_error: float = 0.0  # spec units: how far nodes written as their nearest TRS leave it


@dataclass
class RigExport:
    name: str
    units: str
    fps: float
    frames: np.ndarray  # (F,)
    nodes: list[str]  # the skeleton's order: depth-first, parents before children
    parents: dict[str, str | None]  # the spec's parent of each node
    kinds: dict[str, str]  # joint, transform, locator, ikHandle, ...
    world: dict[str, np.ndarray]  # (F, 4, 4) rigc's world matrices
    trs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # the local channels written
    posed: dict[str, np.ndarray]  # (F, 4, 4) the world matrices a reader rebuilds from trs
    meshes: list[MeshExport]
    lossy: list[str]
    approximated: set[str] = field(default_factory=set)  # nodes written as their nearest TRS

    def local_trs(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Each node's local (translate (F,3), quaternion xyzw (F,4), scale (F,3)),
        relative to its spec parent; quaternion signs continuous across frames."""
        return self.trs


def evaluate_slots(program: Program, frames: np.ndarray, slots: list[str]) -> dict[str, np.ndarray]:
    """Some slots of the program at `frames`, broadcast to a frame axis of len(frames)."""
    env = program.evaluate_slots(frames, slots, {})
    out = {}
    for s in slots:
        value = np.broadcast_to(env[s], (len(frames),) + np.shape(env[s])[1:])
        if not np.isfinite(value).all():
            raise EvalError(f"'{s}' is not finite while exporting")
        out[s] = value
    return out


def rig_export(program: Program, frames, bake_deformers: bool = False) -> RigExport:
    """Evaluate `frames` and describe the rig as its node hierarchy + skinned, morphed meshes."""
    frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
    result = program.evaluate(frames)
    skeleton = program.rig.skeleton
    nodes = list(skeleton.names)
    parents = {n: skeleton.parent_name(i) for i, n in enumerate(nodes)}
    world = {n: np.asarray(m) for n, m in result.matrices.items()}
    trs, posed, approximated = export_locals(nodes, parents, world, frames)
    for name, (t, _, s) in trs.items():  # stored as float32
        check_finite(t, f"local translation of '{name}'", frames)
        check_finite(s, f"local scale of '{name}'", frames)
    rig = RigExport(name=program.name, units=program.units, fps=program.fps, frames=frames,
                    nodes=nodes, parents=parents, kinds=dict(zip(nodes, skeleton.kinds)),
                    world=world, trs=trs, posed=posed, meshes=[], lossy=[],
                    approximated={a.node for a in approximated})
    node_of = dict(zip(skeleton.world_slots, nodes))
    stacks = {m.name: m.deformers for m in program.rig.meshes}
    wanted = {s for stack in stacks.values() for d in stack
              for s in _value_slots(program.ops[d.op], d)}
    computed = [m.name for m in program.rig.meshes if not _static_source(program, m.name)]
    sources = {m.name: program.ops[m.source] for m in program.rig.meshes}
    wanted.update(sources[name].outputs[0] for name in computed)
    env = evaluate_slots(program, frames, sorted(wanted)) if wanted else {}
    for m in program.meshes:
        source = sources[m.name]
        moving = None
        if m.name in computed:
            points = env[source.outputs[0]]
            rest = np.asarray(points[0], dtype=np.float64)
            moving = source if np.any(points != points[:1]) else None
        else:
            rest = np.asarray(source.rest, dtype=np.float64)
        rig.meshes.append(_mesh(rig, m, rest, [(program.ops[d.op], d) for d in stacks[m.name]],
                                np.asarray(result.meshes[m.name], np.float64), env,
                                bake_deformers, moving, node_of))
    for a in approximated:
        rig.lossy.append(f"node '{a.node}': its local matrix has shear (up to {a.error:.3g}) at "
                         f"frames {frame_ranges(a.frames)}, which a TRS cannot store; written as "
                         "the nearest TRS (polar decomposition), its parent kept")
    for out in rig.meshes:
        if out.node_error > 0.0:
            nodes = ", ".join(n for n in out.skin.influences if n in rig.approximated)
            out.loss = (f"mesh '{out.name}': up to {out.node_error:.3g} {rig.units} from rigc's "
                        f"output, because {nodes} are written as their nearest TRS "
                        "(--bake-deformers bakes the difference into morph targets)")
            rig.lossy.append(out.loss)
    return rig


def _static_source(program: Program, mesh: str) -> bool:
    """Is the mesh's rest a constant held by its source op (not computed per frame)?"""
    return getattr(program.ops[program.rig.mesh(mesh).source], "rest", None) is not None


def _value_slots(op, d: Deformer) -> list[str]:
    """Slots a deformer's export needs per frame: envelopes, bind matrices, morph weights."""
    slots = [d.envelope] if d.envelope is not None else []
    if hasattr(op, "bind_slots"):
        slots += op.bind_slots()
    if d.export == "morphTargets":
        slots += op.inputs
    return slots


def _skin(op, env, node_of: dict[str, str]) -> tuple[SkinBinding, bool]:
    """The skin at the first exported frame, and whether its bind matrices move later
    (bind matrices published per frame by another node, e.g. human-to-beast)."""
    bind_inverse, moving = op.bind_inverse_at(env)
    return SkinBinding(influences=[node_of[s] for s in op.influence_slots()],
                       bind_inverse=bind_inverse, index=np.asarray(op.index, dtype=np.int64),
                       weight=np.asarray(op.weight, dtype=np.float64)), moving


def _describe(op) -> str:
    if hasattr(op, "influence_slots"):
        return f"{op.method} skinning ({op.label})"
    return f"{op.label} ({op.OPCODE})"


def _mesh(rig: RigExport, m, rest, stack, final, env, bake: bool, moving, node_of) -> MeshExport:
    """`stack`: (op, record) per deformer, bottom up; `moving`: the op computing the mesh's
    own points per frame (e.g. a muscle), if any."""
    out = MeshExport(name=m.name, rest=rest, faces=np.asarray(m.faces), uvs=m.uvs, skin=None,
                     final=final)
    skins = [i for i, (op, _) in enumerate(stack) if hasattr(op, "influence_slots")]
    morphs = [i for i, (_, d) in enumerate(stack) if d.export == "morphTargets"]
    last_skin = skins[-1] if skins else None
    exact = (len(skins) <= 1 and len(morphs) + len(skins) == len(stack)
             and all(i < (last_skin if last_skin is not None else len(stack)) for i in morphs)
             and moving is None)
    unit_envelope = moving_bind = True
    if last_skin is not None:
        op, d = stack[last_skin]
        out.skin, moving_bind = _skin(op, env, node_of)
        unit_envelope = d.envelope is None or bool(np.all(env[d.envelope] == 1.0))
        exact = exact and d.export == "linearSkin" and unit_envelope and not moving_bind
    if exact:
        _exact_morphs(out, [stack[i][0] for i in morphs], env)
        out.node_error = _node_error(rig, out)
        if not (bake and out.node_error > 0.0):
            return out
        out.node_error = 0.0  # the per-frame morph targets below take it up
        out.morph_names, out.morph_deltas, out.morph_weights = [], None, None
    parts = [] if moving is None else [f"points computed per frame by {_describe(moving)}"]
    what = ", ".join(parts + [_describe(op) for i, (op, d) in enumerate(stack)
                              if not (i == last_skin and d.export == "linearSkin")
                              and i not in morphs])
    if not unit_envelope:
        what += (", " if what else "") + "the skin cluster's envelope"
    if last_skin is not None and moving_bind:
        what += (", " if what else "") + "per-frame bind matrices"
    if exact:
        what = "nodes written as their nearest TRS"
    residual = _residual(rig, out)
    worst = float(np.max(np.linalg.norm(residual, axis=-1))) if residual.size else 0.0
    if bake:
        if worst > 0.0:
            out.morph_names = [f"frame_{f:g}".replace(".", "_").replace("-", "m")
                               for f in rig.frames]
            out.morph_deltas = residual
            out.morph_weights = np.eye(len(rig.frames))
        out.loss = (f"mesh '{m.name}': {what} baked into {len(rig.frames)} morph targets "
                    f"(one per frame; exact at the exported frames, linear between them)")
    else:
        out.loss = (f"mesh '{m.name}': {what} left out (up to {worst:.3g} {rig.units} "
                    "from rigc's output; --bake-deformers bakes it into morph targets)")
    rig.lossy.append(out.loss)
    return out


def exported_points(rig: RigExport, out: MeshExport) -> np.ndarray:
    """(F, V, 3) what a reader of the file computes: rest plus morph targets, then the
    linear skin over the posed (exported) world matrices."""
    base = np.broadcast_to(out.rest, (len(rig.frames),) + out.rest.shape)
    if out.morph_names:
        base = base + np.einsum("ft,tvi->fvi", out.morph_weights, out.morph_deltas)
    if out.skin is None:
        return np.asarray(base)
    lin, off = skin_affine(rig, out.skin)
    return np.einsum("fvij,fvj->fvi", lin, base) + off


def _node_error(rig: RigExport, out: MeshExport) -> float:
    """How far (spec units) the exact export is from rigc's output because some nodes are
    written as their nearest TRS; 0 when that is below MESH_TOL of the mesh's size."""
    if out.skin is None or not rig.approximated.intersection(out.skin.influences):
        return 0.0  # every other node's posed world is rigc's, to rounding
    err = float(np.max(np.linalg.norm(exported_points(rig, out) - out.final, axis=-1)))
    size = float(np.linalg.norm(np.ptp(out.rest, axis=0))) if len(out.rest) else 0.0
    return err if err > MESH_TOL * max(size, 1.0) else 0.0


def _exact_morphs(out: MeshExport, ops, env) -> None:
    names, deltas, weights = [], [], []
    for op in ops:
        op_names, op_deltas, op_weights = op.morph_targets({s: env[s] for s in op.inputs})
        names += [f"{op.label}:{n}" if len(ops) > 1 else n for n in op_names]
        deltas.append(np.asarray(op_deltas, dtype=np.float64))
        weights.append(np.asarray(op_weights, dtype=np.float64))
    if names:
        out.morph_names = names
        out.morph_deltas = np.concatenate(deltas, axis=0)
        out.morph_weights = np.concatenate(weights, axis=1)


def skin_affine(rig: RigExport, skin: SkinBinding) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex LBS matrices (F, V, 3, 3) and offsets (F, V, 3): p' = A p + b."""
    mats = np.stack([rig.posed[n] for n in skin.influences], axis=1) @ skin.bind_inverse
    per = np.einsum("vk,fvkij->fvij", skin.weight, mats[:, skin.index, :3, :])
    return per[..., :3], per[..., 3]


def _residual(rig: RigExport, out: MeshExport) -> np.ndarray:
    """(F, V, 3) bind-space displacements that make the exported skin give rigc's output.

    Without a skin the mesh is exported unskinned and the displacement is
    world-space. A vertex whose blended skin matrix is singular (a joint
    scaled to zero) keeps a zero displacement.
    """
    if out.skin is None:
        return out.final - out.rest[None]
    lin, off = skin_affine(rig, out.skin)
    target = out.final - off
    det = np.linalg.det(lin)
    ok = np.abs(det) > 1e-12
    safe = np.where(ok[..., None, None], lin, np.eye(3))
    bind = np.linalg.solve(safe, target[..., None])[..., 0]
    return np.where(ok[..., None], bind - out.rest[None], 0.0)


def rest_points(program: Program) -> dict[str, np.ndarray]:
    """Each mesh's (V, 3) rest (bind-space) points: its source op's, or for points
    computed per frame (a muscle's), their value at the first frame of the range."""
    out = {}
    for m in program.rig.meshes:
        source = program.ops[m.source]
        if _static_source(program, m.name):
            out[m.name] = np.asarray(source.rest, dtype=np.float64)
        else:
            first = np.array([program.frame_range[0]])
            slot = source.outputs[0]
            out[m.name] = np.asarray(evaluate_slots(program, first, [slot])[slot][0], np.float64)
    return out


def per_mesh_path(path: Path, mesh: str, several: bool) -> Path:
    """`out/x.ext`, or `out/x.<mesh>.ext` when the rig has several meshes."""
    return path.with_name(f"{path.stem}.{mesh}{path.suffix}") if several else path
