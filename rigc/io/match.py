"""IK/FK matching: the keys that make one side of an IK handle's ikBlend switch equal the
other at some frames, so flipping ikBlend there does not pop (`rigc match --chain`).

To FK (every chain kind): the IK side is the pose at ikBlend 1. Its rotate channels
(and the translate channels the handle writes: stretch, a spline's start joint) are
keyed on the joints as their FK values, in each joint's rotate order and on the Euler
branch nearest the FK channels (the IK op's own decomposition). The IK solvers re-aim
the FK chain by the smallest change, so an FK chain already in the IK pose is their
fixed point and flipping ikBlend then changes nothing: exactly for one- and two-bone
chains, to FABRIK's ~1e-11 for longer ones. A rotate-plane chain solved straight (out
of reach) is keyed bent by 1e-8 radians towards its pole, so that its FK pose has the
IK plane (a straight FK chain has none: the solver would take joint 0's axes). A spline's `roll` and `twist`, and a
single-chain handle's `twist`, turn the chain relative to its FK joints (no pole fixes
the plane), so those are keyed to 0 there: the FK keys carry the turn.

To IK (the FK side is the pose at ikBlend 0), rotate-plane and single-chain handles:
* the handle's translate, so its world position is the FK end joint's (for a soft
  handle, the farther point from which the softened reach lands on the end joint);
* the pole (rotatePlane): on the FK chain's plane, on its bend side, one chain length
  from the start -> end line, level with the middle joint (joint N // 2). For one bone,
  one bone length from its middle along the joint's Y axis made perpendicular to the
  bone (Z if Y is within 30 degrees of it), the axis the solver turns to the pole. A
  `poleVector: node` gets the keys on that node's translate, else the handle's
  poleVectorX/Y/Z (a world position);
* `twist` 0 (the pole alone sets the plane).
One- and two-bone chains are then reproduced exactly. A longer chain is solved in one
plane by FABRIK and a spline follows its curve, so neither reproduces every FK pose:
for them the keys are the same (spline: none) and the residual is what tells.

The residual is measured after writing, on the rig with the layer applied: the largest
change of any transform's world matrix when ikBlend flips between 0 and 1 at the
matched frames, as a distance: max(|change of the translation|, chain length x |change
of a 3x3 entry|) (a point one chain length along a joint's axes moves by at most that).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc import slots
from rigc.errors import Mark, SpecError
from rigc.evaluate.ops import unfused
from rigc.io.match_layer import set_keys
from rigc.kernels.channels import world_translation_to_channels
from rigc.kernels.rotation import orthonormalize, quat_from_axis_angle, quat_to_matrix
from rigc.ops.ik import PoleVectorOp, RotatePlaneOp
from rigc.ops.ik_chain import ChainOp
from rigc.ops.ik_spline import SplineIkOp

EXACT = 1e-6  # residual tolerance of an exact match, x chain length
BEND = 1e-8  # radians: how far to FK bends a straight IK chain (see _bent_channels)
APPROXIMATE = 1e-3  # of a chain kind that cannot reproduce every pose, x chain length
CHANNELS = {v: tuple(f"{v}{a}" for a in "XYZ") for v in ("translate", "rotate")}


@dataclass
class Keyed:
    """What a match set: the addresses it keyed and how far the result may be off."""

    addresses: list[str] = field(default_factory=list)
    tolerance: float = 0.0  # spec units
    length: float = 1.0  # the chain's length (spec units), the residual's scale
    note: str = ""


def handle_name(op: ChainOp) -> str:
    """The IK handle an IK op solves for (its label is '<kind> IK <handle>')."""
    return op.label.rsplit(" ", 1)[-1]


def handle_op(program, handle: str) -> ChainOp:
    """The IK op of the handle named `handle` (a located error naming the handles)."""
    ops = {handle_name(op): op for op in unfused(program.ops) if isinstance(op, ChainOp)}
    if handle not in ops:
        import difflib

        close = difflib.get_close_matches(handle, ops, n=1)
        known = ", ".join(sorted(ops)) or "none"
        hint = f" (did you mean '{close[0]}'?)" if close else f" (IK handles: {known})"
        raise SpecError(f"unknown IK handle '{handle}'{hint}", Mark("--chain"))
    blend = program.attributes[slots.attribute(handle, "ikBlend")]
    if blend.base_slot is None:
        raise SpecError(f"'{handle}.ikBlend' is driven by {blend.driver}: there is no ikBlend "
                        "to flip, so nothing to match", Mark("--chain"))
    return ops[handle]


def chain_length(program, op: ChainOp, frames: np.ndarray) -> float:
    """The chain's longest length over `frames` at ikBlend 0 (its FK bones)."""
    handle = handle_name(op)
    worlds = program.evaluate(frames, {slots.attribute(handle, "ikBlend"): 0.0}, meshes=False).matrices
    P = np.stack([worlds[j][:, :3, 3] for j in op.joints], axis=1)
    return float(np.linalg.norm(np.diff(P, axis=1), axis=-1).sum(axis=1).max())


def keyable(program, address: str, mark: Mark) -> None:
    """A located error unless nothing drives `address` (a key would not be its value)."""
    info = program.attributes.get(address)
    if info is None:
        raise SpecError(f"'{address}' does not exist", mark)
    if info.driver is not None:
        raise SpecError(f"'{address}' is driven by {info.driver}, so a key on it would not "
                        "be its value; rigc match keys only attributes nothing drives", mark)


def _values(program, frames: np.ndarray, wanted, overrides: dict) -> dict[str, np.ndarray]:
    env = program.evaluate_slots(frames, list(wanted), program.resolve_overrides(overrides))
    return {s: np.broadcast_to(env[s], frames.shape).astype(np.float64) for s in wanted}


def to_fk(program, op: ChainOp, frames: np.ndarray, curves: dict) -> Keyed:
    """Key the FK side of `op`'s chain with its IK pose at `frames` (into `curves`)."""
    handle = handle_name(op)
    rotate = [s for s in op.outputs if slots.Slot.parse(s).attribute.startswith("rotate")]
    translate = [s for s in op.outputs if s not in rotate]
    bases = {s: program.attributes[s].base_slot for s in translate}
    env = _values(program, frames, list(op.outputs) + list(bases.values()),
                  {slots.attribute(handle, "ikBlend"): 1.0})
    if isinstance(op, RotatePlaneOp) and op.has_pole and len(op.joints) >= 3:
        env.update(_bent_channels(program, op, frames))
    done = Keyed(length=chain_length(program, op, frames))
    for slot in rotate + [s for s in translate if np.any(env[s] != env[bases[s]])]:
        set_keys(curves, slot, frames, env[slot])
        done.addresses.append(slot)
    relative = _relative_turns(op)
    now = _values(program, frames, relative, {})
    for slot in [s for s in relative if np.any(now[s] != 0.0)]:
        keyable(program, slot, Mark("--chain"))
        set_keys(curves, slot, frames, np.zeros(len(frames)))
        done.addresses.append(slot)
        done.note = f"{' and '.join(a.split('.')[1] for a in relative)} turn the chain " \
                    "relative to its FK joints here, so they are keyed to 0 where the FK " \
                    "keys now carry them"
    done.tolerance = EXACT * done.length
    return done


def _bent_channels(program, op: RotatePlaneOp, frames: np.ndarray) -> dict[str, np.ndarray]:
    """The IK channels at ikBlend 1, where the solved chain is straight (out of reach, or
    folded) with its start joint turned by BEND about the IK plane's normal, so the knee
    leaves the start -> end line on the plane's bend side by ~BEND x the bone's length.

    A straight FK chain has no plane of its own (the solver then takes one from joint 0's
    axes), so an FK chain keyed exactly straight would be rolled by the next IK solve;
    bent by BEND, it defines the IK plane and the solve takes it back exactly onto the IK
    pose. The FK pose differs from the IK one by BEND x the chain length at most."""
    handle = handle_name(op)
    over = program.resolve_overrides({slots.attribute(handle, "ikBlend"): 1.0})
    env = dict(program.evaluate_slots(frames, list(op.inputs), over))
    chain, Rw, P, _, stretch = op.solved(env)
    start, count = P[:, 0], len(frames)
    axis = P[:, -1] - start
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    rel = P[:, 1:-1] - start[:, None]
    bend = (rel - np.sum(rel * axis[:, None], axis=-1, keepdims=True) * axis[:, None]).sum(1)
    reach = np.linalg.norm(np.diff(P, axis=1), axis=-1).sum(axis=1)
    with np.errstate(all="ignore"):
        normal = op.plane_normal(env, P)
    straight = (np.linalg.norm(bend, axis=-1) <= 1e-9 * reach) & np.isfinite(normal).all(-1)
    if straight.any():
        turn = quat_to_matrix(quat_from_axis_angle(np.where(straight[:, None], normal, axis),
                                                   np.full(count, -BEND)))
        Rw = Rw.copy()
        Rw[straight, 0] = turn[straight] @ Rw[straight, 0]
    out: dict[str, np.ndarray] = {}
    op.write(out, chain, Rw, P, np.ones(count), stretch)
    return {s: np.broadcast_to(v, frames.shape).astype(np.float64) for s, v in out.items()}


def _relative_turns(op: ChainOp) -> list[str]:
    """The handle attributes that turn the chain relative to its FK pose: a spline's roll
    and twist, a pole-less handle's twist (it rolls the FK plane)."""
    handle = handle_name(op)
    if isinstance(op, SplineIkOp):
        return [slots.attribute(handle, "roll"), slots.attribute(handle, "twist")]
    return [] if op.has_pole else [slots.attribute(handle, "twist")]


def to_ik(program, op: ChainOp, frames: np.ndarray, curves: dict) -> Keyed:
    """Key the handle (translate, pole, twist) of `op` to reproduce its FK pose at `frames`."""
    handle = handle_name(op)
    length = chain_length(program, op, frames)
    if isinstance(op, SplineIkOp):
        return Keyed(tolerance=APPROXIMATE * length, length=length,
                     note="spline IK follows its curve and has no handle position or pole "
                          "to key: no keys are set, the residual is the IK and FK poses' "
                          "difference")
    mark = Mark("--chain")
    worlds = program.evaluate(frames, {slots.attribute(handle, "ikBlend"): 0.0}, meshes=False).matrices
    M = np.stack([worlds[j] for j in op.joints], axis=1)  # (F, N, 4, 4)
    P, R = M[..., :3, 3], orthonormalize(M[..., :3, :3])
    soft, stretch = slots.attribute(handle, "soft"), slots.attribute(handle, "stretch")
    attrs = _values(program, frames, [soft, stretch], {})
    target = _target(P, attrs[soft], attrs[stretch] >= 0.5)
    parents = _parent_worlds(program, worlds)
    keys = {slots.attribute(handle, c): v for c, v in zip(
        CHANNELS["translate"], world_translation_to_channels(target, parents[handle]).T)}
    if isinstance(op, RotatePlaneOp) and op.has_pole:
        pole = pole_position(P, R)
        node = _pole_node(program, handle)
        if node is None:
            keys.update({slots.attribute(handle, f"poleVector{a}"): v for a, v in zip("XYZ", pole.T)})
        else:
            local = world_translation_to_channels(pole, parents[node])
            keys.update({slots.attribute(node, c): v for c, v in zip(CHANNELS["translate"], local.T)})
    keys[slots.attribute(handle, "twist")] = np.zeros(len(frames))
    done = Keyed(length=length)
    for address, values in keys.items():
        keyable(program, address, mark)
        set_keys(curves, address, frames, values)
        done.addresses.append(address)
    exact = len(op.joints) <= 3
    done.tolerance = (EXACT if exact else APPROXIMATE) * length
    if not exact:
        done.note = f"a {len(op.joints) - 1}-bone chain is solved in one plane by FABRIK, " \
                    "so it reproduces a planar FK pose at best"
    return done


def _target(P: np.ndarray, soft: np.ndarray, stretch: np.ndarray) -> np.ndarray:
    """(F,3) handle positions whose solve puts the end joint at P[:, -1]: the end joint
    itself, or for a soft chain (more than one bone, no stretch) the point farther along
    start -> end whose softened reach (rigc.kernels.ik._reach) is the FK distance."""
    start, end = P[:, 0], P[:, -1]
    if P.shape[1] < 3 or not np.any(soft > 0):
        return end.copy()
    reach = np.linalg.norm(np.diff(P, axis=1), axis=-1).sum(axis=1)
    d = np.linalg.norm(end - start, axis=-1)
    ds = np.minimum(soft, reach)
    da = reach - ds
    x = np.clip((d - da) / np.where(ds > 0, ds, 1.0), 0.0, 1.0 - 1e-15)
    far = np.where((ds > 0) & (d > da) & ~stretch, da - ds * np.log1p(-x), d)
    direction = (end - start) / np.where(d > 0, d, 1.0)[:, None]
    return start + far[:, None] * direction


def pole_position(P: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(F,3) a pole on the FK chain's plane (see the module docstring); P (F,N,3) joint
    world positions, R (F,N,3,3) their world rotations."""
    start = P[:, 0]
    reach = np.linalg.norm(np.diff(P, axis=1), axis=-1).sum(axis=1)[:, None]
    if P.shape[1] == 2:
        bone = (P[:, 1] - start) / np.linalg.norm(P[:, 1] - start, axis=-1, keepdims=True)
        side = _perp_axis(R[:, 0, :, 1], R[:, 0, :, 2], bone)
        return start + 0.5 * (P[:, 1] - start) + reach * side
    axis = P[:, -1] - start
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    rel = P[:, 1:-1] - start[:, None]
    bend = (rel - np.sum(rel * axis[:, None], axis=-1, keepdims=True) * axis[:, None]).sum(1)
    size = np.linalg.norm(bend, axis=-1, keepdims=True)
    straight = np.cross(axis, _perp_axis(R[:, 0, :, 2], R[:, 0, :, 1], axis))  # the solver's
    side = np.where(size > 1e-10 * reach, bend / np.where(size > 0, size, 1.0), straight)
    level = np.sum((P[:, P.shape[1] // 2] - start) * axis, axis=-1, keepdims=True)
    return start + level * axis + reach * side


def _perp_axis(first: np.ndarray, second: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Unit part of `first` perpendicular to unit a (F,3); `second`'s where `first` is
    within 30 degrees of a (the solvers' rule, rigc.kernels.ik._perp_axis)."""
    def perp(v):
        return v - np.sum(v * a, axis=-1, keepdims=True) * a

    p1, p2 = perp(first), perp(second)
    p = np.where(np.linalg.norm(p1, axis=-1, keepdims=True) >= 0.5, p1, p2)
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


def _parent_worlds(program, worlds: dict) -> dict:
    """{node: (F,4,4) parent world or None} for every transform."""
    sk = program.rig.skeleton
    return {n: (None if sk.parent_name(i) is None else worlds[sk.parent_name(i)])
            for i, n in enumerate(sk.names)}


def _pole_node(program, handle: str) -> str | None:
    """The node a `poleVector: node` handle follows (None: the pole is its attributes)."""
    for op in program.ops:
        if isinstance(op, PoleVectorOp) and op.outputs[0] == slots.attribute(handle, "poleVectorX"):
            return slots.Slot.parse(op.inputs[0]).node
    return None


def flip_residual(program, handle: str, frames: np.ndarray, length: float) -> float:
    """The largest change of a world matrix when `handle`.ikBlend flips 1 -> 0 at `frames`
    (as a distance, see the module docstring)."""
    on = program.evaluate(frames, {slots.attribute(handle, "ikBlend"): 1.0}, meshes=False).matrices
    off = program.evaluate(frames, {slots.attribute(handle, "ikBlend"): 0.0}, meshes=False).matrices
    return matrix_change(on, off, length)


def matrix_change(a: dict, b: dict, length: float) -> float:
    """max over nodes of max(|translation change|, length x |3x3 entry change|)."""
    worst = 0.0
    for name, m in a.items():
        d = np.abs(m - b[name])
        worst = max(worst, float(d[..., :3, 3].max()), length * float(d[..., :3, :3].max()))
    return worst
