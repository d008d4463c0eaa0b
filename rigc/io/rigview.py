"""What exporters (glTF, USD) need from a compiled program, read off its ops.

Works for a spec and a compiled .rigc alike. The transform hierarchy comes
from the TransformOps (a parent's world matrix is their first input), each
mesh's deformer stack from the ops writing `mesh.points@k`, and per-frame
values from rigc's own evaluation, so IK, constraints and expressions are
all baked into the joints' world matrices.

A format stores a skinned mesh as: morph targets (bind space) -> one linear
blend skin. A mesh whose stack is exactly that (a linear skin cluster with
envelope 1, after any number of morph-target deformers) exports losslessly.
Anything else (dual-quaternion skinning, post deformers, an animated
envelope) is either baked into one morph target per frame
(`bake_deformers=True`: the bind-space displacement that the exported linear
skin turns into rigc's output) or left out; both cases are reported in
`RigExport.lossy`.

Blend-shape hook: a deformer op whose output is its input points plus a
linear combination of bind-space deltas (out = in + Σ c_t · delta_t, the
coefficients per frame, e.g. inbetween hat functions of a target weight)
declares it with a method `morph_targets(self, values) -> MorphTargets`,
where `values` maps each of the op's input slots to its (F, ...) value at
the exported frames; exporters write the deltas as glTF morph targets /
UsdSkel blend shapes with the coefficients as animated weights.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc.errors import EvalError
from rigc.evaluate.program import Program, check_finite
from rigc.kernels.rotation import decompose_matrix, quat_from_matrix

WORLD = ".worldMatrix"
SHEAR_TOL = 1e-6  # relative: a local matrix further than this from T·R·S is reported


@dataclass
class MorphTargets:
    """What a blend-shape op exposes: names, (T, V, 3) bind-space deltas, (F, T) weights."""

    names: list[str]
    deltas: np.ndarray
    weights: np.ndarray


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


@dataclass
class RigExport:
    name: str
    units: str
    fps: float
    frames: np.ndarray  # (F,)
    nodes: list[str]  # parents before children
    parents: dict[str, str | None]
    kinds: dict[str, str]
    world: dict[str, np.ndarray]  # (F, 4, 4)
    meshes: list[MeshExport]
    lossy: list[str]

    def local_trs(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Each node's local (translate (F,3), quaternion xyzw (F,4), scale (F,3)).

        local = parentWorld⁻¹ · world, so whatever drives a node is baked.
        Quaternion signs are continuous across frames (each key in the
        hemisphere of the previous one). A shear (possible with segment
        scale compensation under non-uniform scale) cannot be stored as
        TRS: it is dropped and reported in `lossy`.
        """
        out = {}
        for name in self.nodes:
            world = self.world[name]
            parent = self.parents[name]
            local = world if parent is None else np.linalg.solve(self.world[parent], world)
            t, rot, s = decompose_matrix(local)
            rebuilt = rot * s[:, None, :]
            err = float(np.max(np.abs(rebuilt - local[:, :3, :3]))) if len(local) else 0.0
            size = max(1.0, float(np.max(np.abs(local[:, :3, :3]))))
            if err > SHEAR_TOL * size:
                self.lossy.append(f"node '{name}': its local matrix has shear (up to {err:.3g}), "
                                  "which TRS cannot store; the shear is dropped")
            check_finite(t, f"local translation of '{name}'", self.frames)  # stored float32
            check_finite(s, f"local scale of '{name}'", self.frames)
            out[name] = (t, continuous_quaternions(quat_from_matrix(rot)), s)
        return out


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """(F, 4) quaternions with signs flipped so consecutive keys have a non-negative dot."""
    if len(q) < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    sign = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return q * sign[:, None]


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


def hierarchy(program: Program) -> tuple[list[str], dict[str, str | None], dict[str, str]]:
    """(names parents-first, parent of each, kind of each) from the transform ops."""
    parents: dict[str, str | None] = {n: None for n in program.transforms}
    kinds = {n: "transform" for n in program.transforms}
    for op in program.ops:
        if op.KIND == "transform":
            name = op.outputs[0].removesuffix(WORLD)
            kinds[name] = op.label.split(" ", 1)[0]
            if op.has_parent:
                parents[name] = op.inputs[0].removesuffix(WORLD)
    order: list[str] = []
    seen: set[str] = set()

    def visit(n: str) -> None:
        if n in seen:
            return
        seen.add(n)
        if parents[n] is not None:
            visit(parents[n])
        order.append(n)

    for n in program.transforms:
        visit(n)
    return order, parents, kinds


def rig_export(program: Program, frames, bake_deformers: bool = False) -> RigExport:
    """Evaluate `frames` and describe the rig as skeleton + skinned, morphed meshes."""
    frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
    result = program.evaluate(frames)
    order, parents, kinds = hierarchy(program)
    rig = RigExport(name=program.name, units=program.units, fps=program.fps, frames=frames,
                    nodes=order, parents=parents, kinds=kinds,
                    world={n: np.asarray(m) for n, m in result.matrices.items()},
                    meshes=[], lossy=[])
    writers = {op.outputs[0]: op for op in program.ops if op.outputs}
    stacks = {}
    for m in program.meshes:
        stack, k = [], 1
        while f"{m.name}.points@{k}" in writers:
            stack.append(writers[f"{m.name}.points@{k}"])
            k += 1
        stacks[m.name] = stack
    wanted = {s for stack in stacks.values() for op in stack for s in _value_slots(op)}
    computed = [m.name for m in program.meshes if not _static_source(writers, m.name)]
    wanted.update(f"{name}.points@0" for name in computed)
    env = evaluate_slots(program, frames, sorted(wanted)) if wanted else {}
    for m in program.meshes:
        source = writers[f"{m.name}.points@0"]
        moving = None
        if m.name in computed:
            points = env[f"{m.name}.points@0"]
            rest = np.asarray(points[0], dtype=np.float64)
            moving = source if np.any(points != points[:1]) else None
        else:
            rest = np.asarray(source.rest, dtype=np.float64)
        rig.meshes.append(_mesh(rig, m, rest, stacks[m.name],
                                np.asarray(result.meshes[m.name], np.float64), env,
                                bake_deformers, moving))
    return rig


def _static_source(writers, mesh: str) -> bool:
    """Is the mesh's rest a constant held by its source op (not computed per frame)?"""
    return getattr(writers[f"{mesh}.points@0"], "rest", None) is not None


def _value_slots(op) -> list[str]:
    """Slots a deformer's export needs per frame: envelopes and morph weights."""
    if op.KIND == "skinCluster":
        return [op.inputs[1], *op.inputs[2 + len(op.bind_inverse):]]
    if hasattr(op, "morph_targets"):
        return list(op.inputs)
    return []


def _skin(op, env) -> tuple[SkinBinding, bool]:
    """The skin at the first exported frame, and whether its bind matrices move later
    (bind matrices published per frame by another node, e.g. human-to-beast)."""
    joints = len(op.bind_inverse)
    bind_inverse = np.array(op.bind_inverse, dtype=np.float64)
    moving = False
    if getattr(op, "dynamic_bind", None) is not None:
        binds = np.stack([env[s] for s in op.inputs[2 + joints:]], axis=1)  # (F, D, 4, 4)
        bind_inverse[np.asarray(op.dynamic_bind)] = np.linalg.inv(binds[0])
        moving = bool(np.any(binds != binds[:1]))
    return SkinBinding(influences=[s.removesuffix(WORLD) for s in op.inputs[2:2 + joints]],
                       bind_inverse=bind_inverse, index=np.asarray(op.index, dtype=np.int64),
                       weight=np.asarray(op.weight, dtype=np.float64)), moving


def _describe(op) -> str:
    if op.KIND == "skinCluster":
        return f"{op.method} skinning ({op.label})"
    return f"{op.label} ({op.KIND})"


def _mesh(rig: RigExport, m, rest, stack, final, env, bake: bool, moving=None) -> MeshExport:
    """`moving`: the op computing the mesh's own points per frame (e.g. a muscle), if any."""
    out = MeshExport(name=m.name, rest=rest, faces=np.asarray(m.faces), uvs=m.uvs, skin=None,
                     final=final)
    skins = [i for i, op in enumerate(stack) if op.KIND == "skinCluster"]
    morphs = [i for i, op in enumerate(stack) if hasattr(op, "morph_targets")]
    last_skin = skins[-1] if skins else None
    exact = (len(skins) <= 1 and len(morphs) + len(skins) == len(stack)
             and all(i < (last_skin if last_skin is not None else len(stack)) for i in morphs)
             and moving is None)
    if last_skin is not None:
        op = stack[last_skin]
        out.skin, moving_bind = _skin(op, env)
        exact = (exact and op.method == "linear" and bool(np.all(env[op.inputs[1]] == 1.0))
                 and not moving_bind)
    if exact:
        _exact_morphs(out, [stack[i] for i in morphs], env)
        return out
    parts = [] if moving is None else [f"points computed per frame by {_describe(moving)}"]
    what = ", ".join(parts + [_describe(op) for i, op in enumerate(stack)
                              if not (i == last_skin and op.method == "linear")
                              and i not in morphs])
    if last_skin is not None and np.any(env[stack[last_skin].inputs[1]] != 1.0):
        what += (", " if what else "") + "the skin cluster's envelope"
    if last_skin is not None and moving_bind:
        what += (", " if what else "") + "per-frame bind matrices"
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


def _exact_morphs(out: MeshExport, ops, env) -> None:
    names, deltas, weights = [], [], []
    for op in ops:
        t = op.morph_targets({s: env[s] for s in op.inputs})
        names += [f"{op.label}:{n}" if len(ops) > 1 else n for n in t.names]
        deltas.append(np.asarray(t.deltas, dtype=np.float64))
        weights.append(np.asarray(t.weights, dtype=np.float64))
    if names:
        out.morph_names = names
        out.morph_deltas = np.concatenate(deltas, axis=0)
        out.morph_weights = np.concatenate(weights, axis=1)


def skin_affine(rig: RigExport, skin: SkinBinding) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex LBS matrices (F, V, 3, 3) and offsets (F, V, 3): p' = A p + b."""
    mats = np.stack([rig.world[n] for n in skin.influences], axis=1) @ skin.bind_inverse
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
    writers = {op.outputs[0]: op for op in program.ops if op.outputs}
    out = {}
    for m in program.meshes:
        if _static_source(writers, m.name):
            out[m.name] = np.asarray(writers[f"{m.name}.points@0"].rest, dtype=np.float64)
        else:
            first = np.array([program.frame_range[0]])
            slot = f"{m.name}.points@0"
            out[m.name] = np.asarray(evaluate_slots(program, first, [slot])[slot][0], np.float64)
    return out


def per_mesh_path(path: Path, mesh: str, several: bool) -> Path:
    """`out/x.ext`, or `out/x.<mesh>.ext` when the rig has several meshes."""
    return path.with_name(f"{path.stem}.{mesh}{path.suffix}") if several else path
