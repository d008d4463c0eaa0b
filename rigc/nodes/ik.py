"""Rotate-plane and single-chain IK handles, in the `ik:` section.

    ik:
      - type: rotatePlane          # two bones, longer chains, or one (single-joint IK)
        name: leg_ik
        startJoint: hip
        endJoint: ankle
        poleVector: knee_pole      # a node (pole-vector constraint) or [x, y, z]
        translate: [10, 8, 4]      # default: the end joint's rest position
      - {type: singleChain, name: arm_ik, startJoint: shoulder, endJoint: wrist}

The end joint is taken to the handle's world position
(rigc.kernels.ik.solve_rotate_plane: analytic for two bones, planar FABRIK
for longer chains, aiming for one bone). Handle attributes, all animatable
and drivable: `twist` (degrees, rolls the chain's plane about start ->
handle, right hand), `ikBlend` (see rigc.nodes.ik_chain), `stretch` (0/1:
bones scale to reach), `soft` (softness distance in spec units, 0 = hard).

rotatePlane only: `poleVectorX/Y/Z` (aliases pvx/pvy/pvz), the pole's
*world position* (unlike Maya's start-relative vector). The chain's plane
contains the chain start, the handle and the pole, and the inner joints bend
towards the pole's side; for one bone, the joint's Y axis turns towards the
pole. `poleVector: node` is the pole-vector constraint: every frame the
pole is that node's world position (the attributes are then driven, so not
animatable). `poleVector: [x, y, z]` gives a static position; omitted, the
pole is placed at the rest pose on the chain's own bend side (Y axis for one
bone), so the rest pose is kept. A pole collinear with start -> handle (and
singleChain, which has no pole) uses the FK chain's own plane swung by the
smallest rotation onto start -> handle: stateless, frames are independent.

Degenerate cases: out of reach, the chain straightens towards the handle;
handle at the chain start, the FK direction is kept; a zero-length bone is a
build error (and an evaluation error if animation collapses one).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from rigc.compile.builder import AttrDef, Builder
from rigc.kernels.rotation import orthonormalize
from rigc.nodes.ik_chain import (HandleSpec, chain_fields, claim_chain, declare_handle,
                                 place_handle, resolve_chain)
from rigc.nodes.registry import NodeKind
from rigc.ops.ik import PoleVectorOp, RotatePlaneOp
from rigc.spec.mirror import vector_update
from rigc.spec.base import Identifier, Vec3
from rigc import slots

POLE = ("poleVectorX", "poleVectorY", "poleVectorZ")


class SingleChainSpec(HandleSpec):
    type: Literal["singleChain"]
    soft: float = Field(0.0, ge=0)


class RotatePlaneSpec(HandleSpec):
    type: Literal["rotatePlane"]
    soft: float = Field(0.0, ge=0)
    poleVector: Vec3 | Identifier | None = None


def _state(item) -> str:
    return f"ik:{item.name}"


def declare(item: SingleChainSpec | RotatePlaneSpec, b: Builder) -> None:
    extra = {"soft": AttrDef(default=item.soft, minimum=0.0)}
    aliases = {}
    if isinstance(item, RotatePlaneSpec):
        pole = item.poleVector if isinstance(item.poleVector, tuple) else (0.0, 0.0, 0.0)
        for axis, attr, value in zip("xyz", POLE, pole):
            extra[attr] = AttrDef(default=float(value))
            aliases[f"pv{axis}"] = attr
    declare_handle(item, b, extra, aliases)


def drive(item: SingleChainSpec | RotatePlaneSpec, b: Builder) -> None:
    chain = resolve_chain(item, b)
    place_handle(item, b, chain)
    claim_chain(b, chain, f"{item.type} IK handle {item.name}", b.mark(item, "name"),
                move_start=False)
    if isinstance(item, RotatePlaneSpec):
        if isinstance(item.poleVector, str):
            mark = b.mark(item, "poleVector")
            b.node(item.poleVector, mark, transform=True, what="pole vector node")
            for attr in POLE:
                b.drive(slots.attribute(item.name, attr), f"the poleVectorConstraint of '{item.name}' "
                        f"(to '{item.poleVector}')", mark, blends=False)
        elif item.poleVector is None:
            for attr, value in zip(POLE, rest_pole(b, chain)):
                b.nodes[item.name].attrs[attr].default = float(value)
    b.state[_state(item)] = chain


def rest_pole(b: Builder, chain: list[str]) -> np.ndarray:
    """A pole that keeps the rest pose: on the rest chain's bend side (its
    start joint's Y axis for one bone), one chain length from the start. A
    straight chain bends as the solver's fallback does (towards e x Z0)."""
    P = np.array([b.rest_world[n][:3, 3] for n in chain])
    R0 = orthonormalize(b.rest_world[chain[0]][:3, :3])
    start, length = P[0], np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
    axis = P[-1] - start
    axis /= np.linalg.norm(axis)

    def perp(v: np.ndarray) -> np.ndarray:
        return v - (v @ axis) * axis

    if len(chain) == 2:
        side = perp(R0[:, 1]) if np.linalg.norm(perp(R0[:, 1])) >= 0.5 else perp(R0[:, 2])
    else:
        side = perp(P[1:-1] - start).sum(axis=0)
        if np.linalg.norm(side) <= 1e-10 * length:
            normal = perp(R0[:, 2]) if np.linalg.norm(perp(R0[:, 2])) >= 0.5 else perp(R0[:, 1])
            side = np.cross(axis, normal)
    return start + length * side / np.linalg.norm(side)


def lower(item: SingleChainSpec | RotatePlaneSpec, b: Builder) -> None:
    chain = b.state[_state(item)]
    fields = chain_fields(b, chain, move_start=False)
    inputs = fields.pop("inputs") + [b.world(item.name)]
    has_pole = isinstance(item, RotatePlaneSpec)
    if has_pole:
        inputs += [slots.attribute(item.name, a) for a in POLE]
        if isinstance(item.poleVector, str):
            b.emit(PoleVectorOp(label=f"poleVectorConstraint {item.name}",
                                inputs=(b.world(item.poleVector),),
                                outputs=tuple(slots.attribute(item.name, a) for a in POLE),
                                origin=b.origin(b.mark(item, "poleVector"))))
    inputs += [slots.attribute(item.name, a) for a in ("twist", "ikBlend", "stretch", "soft")]
    b.emit(RotatePlaneOp(label=f"{item.type} IK {item.name}", inputs=tuple(inputs),
                         outputs=tuple(fields.pop("outputs")),
                         origin=b.origin(b.mark(item, "name")), has_pole=has_pole, **fields))


def mirror(it) -> SingleChainSpec | RotatePlaneSpec:
    """A mirrored instance's handle (rigc.spec.mirror.MirrorItem): translate as a
    transform's, a pole position reflected; twist negates (it turns about start ->
    handle, right hand), except a one-bone rotatePlane with a pole, whose roll aims the
    joint's Y at the pole: 180 - twist (the mirrored joint's Y points away)."""
    item, m = it.copy, it.mirror
    if not m.is_mirrored(item.name):
        return item
    update = {}
    if item.translate is not None:
        update |= vector_update(item, "translate", m.translate(item.name, item.translate))
    pole = getattr(item, "poleVector", None)
    if isinstance(pole, tuple):
        update["poleVector"] = tuple(m.reflect(pole) + 0.0)
    one_bone = m.parent_of(item.endJoint) == item.startJoint
    scale, offset = (-1.0, 180.0) if pole is not None and one_bone and \
        item.type == "rotatePlane" else (-1.0, 0.0)
    m.set_twist_rule(item.name, scale, offset)
    twist = scale * item.twist + offset + 0.0
    if "twist" in item.model_fields_set or twist != 0:
        update["twist"] = twist
    return item.model_copy(update=update)


KINDS = [NodeKind(section="ik", model=model, type=kind, declare=declare, drive=drive, lower=lower,
                  mirror=mirror)
         for kind, model in (("rotatePlane", RotatePlaneSpec), ("singleChain", SingleChainSpec))]
