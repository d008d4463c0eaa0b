"""Seamless space switches: the keys that let a node change space at a frame without
moving (`rigc match --space NODE --to SPACE`; the switch itself: rigc.nodes.space_switch).

At each matched frame the node's world matrix W (before the switch) is kept: with G the
switch group's world matrix in the new space (the rig evaluated with the enum set to
it), the node's translate and rotate channels are keyed to the local transform
G⁻¹ · W (rotate channels in the node's rotate order, on the Euler branch nearest its
current ones; jointOrient, rotateAxis and scale as they are), and the enum to the new
space with a step tangent. So that the frames before the switch keep their motion, each
of those attributes also gets a step key at the frame before the first matched one,
holding its current value there: the node stays put until the switch and does not move
at it. (Later keys of the node's own curves are in the old space: `--frames A:B` keys a
whole range in the new one.)

The result is checked on the rig with the layer applied: the node's world matrix at the
matched frames and at the hold frame against the one before, to 1e-9 (relative to the
matrix's size, at least 1).
"""

from __future__ import annotations

import numpy as np

from rigc import slots
from rigc.errors import Mark, SpecError
from rigc.io.match import CHANNELS, Keyed, keyable
from rigc.io.match_layer import set_keys
from rigc.kernels.channels import world_rotation_to_channels, world_translation_to_channels
from rigc.kernels.rotation import orthonormalize
from rigc.ops.space_switch import SpaceWeightsOp

TOLERANCE = 1e-9  # relative to the world matrix's largest entry (at least 1)


def switch_op(program, node: str) -> SpaceWeightsOp:
    """The space switch of `node` (a located error naming the switched nodes)."""
    ops = {op.node: op for op in program.ops if isinstance(op, SpaceWeightsOp)}
    if node not in ops:
        known = ", ".join(sorted(ops)) or "none"
        raise SpecError(f"'{node}' has no space switch (switched nodes: {known})",
                        Mark("--space"))
    return ops[node]


def space_index(op: SpaceWeightsOp, space: str) -> int:
    if space not in op.spaces:
        raise SpecError(f"'{space}' is not a space of '{op.node}' (its spaces: "
                        f"{', '.join(op.spaces)})", Mark("--to"))
    return op.spaces.index(space)


def hold_frame(frames: np.ndarray) -> float:
    return float(frames[0]) - 1.0


def to_space(program, op: SpaceWeightsOp, space: str, frames: np.ndarray,
             curves: dict) -> tuple[Keyed, float]:
    """Key `op.node` into `space` at `frames` (into `curves`); also returns how far the
    node would jump at the first frame if only the enum were switched (spec units)."""
    node = op.node
    j = space_index(op, space)
    mark = Mark("--space")
    enum = op.inputs[0]  # node.attribute, the enum
    channels = [slots.attribute(node, c) for vec in ("translate", "rotate") for c in CHANNELS[vec]]
    for address in [enum] + channels:
        keyable(program, address, mark)
    hold = np.array([hold_frame(frames)])
    before = _state(program, op, np.concatenate([hold, frames]), channels + [enum], {})
    after = program.evaluate(frames, {enum: float(j)}, meshes=False).matrices
    W, G = before["world"][1:], after[op.group]
    translate = world_translation_to_channels(W[:, :3, 3], G)
    rotate = world_rotation_to_channels(orthonormalize(W[:, :3, :3]), G, before["jointOrient"],
                                        before["order"], before["rotateAxis"],
                                        hint_deg=np.stack([before[c][1:] for c in channels[3:]],
                                                          axis=-1))
    new = dict(zip(channels, np.concatenate([translate, rotate], axis=-1).T))
    new[enum] = np.full(len(frames), float(j))
    done = Keyed(tolerance=TOLERANCE)
    for address, values in new.items():
        set_keys(curves, address, hold, before[address][:1], tangent="step")
        set_keys(curves, address, frames, values, tangent="step" if address == enum else None)
        done.addresses.append(address)
    jump = float(np.abs(after[node][0] - W[0])[:3, :].max())
    return done, jump


def _state(program, op, frames: np.ndarray, wanted: list[str], overrides: dict) -> dict:
    """The node's world matrices, channel values and rotation setup at `frames`."""
    node = op.node
    extra = [slots.attribute(node, f"rotateAxis{a}") for a in "XYZ"]
    sk = program.rig.skeleton
    i = sk.index()[node]
    joint = slots.attribute(node, "jointOrientX") in program.attributes
    if joint:
        extra += [slots.attribute(node, f"jointOrient{a}") for a in "XYZ"]
    env = program.evaluate_slots(frames, [program.transforms[node]] + wanted + extra,
                                 program.resolve_overrides(overrides))
    out = {s: np.broadcast_to(env[s], frames.shape).astype(np.float64) for s in wanted + extra}
    out["world"] = np.broadcast_to(env[program.transforms[node]], frames.shape + (4, 4))
    out["rotateAxis"] = np.stack([out[s][1:] for s in extra[:3]], axis=-1)
    out["jointOrient"] = np.stack([out[s][1:] for s in extra[3:]], axis=-1) if joint else None
    out["order"] = sk.rotate_orders[i]
    return out


def switch_residual(program, before, node: str, frames: np.ndarray) -> float:
    """The largest change of `node`'s world matrix at the hold frame and `frames` between
    `before` (the rig without the layer) and `program` (with it), relative to the
    matrix's size (at least 1)."""
    every = np.concatenate([[hold_frame(frames)], frames])
    old = before.evaluate(every, meshes=False).matrices[node]
    new = program.evaluate(every, meshes=False).matrices[node]
    size = max(1.0, float(np.abs(old[..., :3, :]).max()))
    return float(np.abs(new - old)[..., :3, :].max()) / size
