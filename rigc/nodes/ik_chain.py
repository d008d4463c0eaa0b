"""What every IK kind shares: the handle node, the joint chain, FK in, channels out.

An IK handle is a transform node (it can be parented; unparented, its
translate is its world position) with the attributes `twist` (degrees),
`ikBlend` (1 = IK, 0 = FK) and `stretch` (0/1), plus its kind's own. It is a
*blending* driver of its chain: it claims the rotate channels of every chain
joint but the end joint (which its parent carries) and the translate channels
of the joints after the start (stretch scales them; spline IK also moves the
start onto its curve). Its op rebuilds the FK chain from the joints' base
channels (the chain's TransformOps run after it and read its outputs), solves
in world space (rigc.kernels.ik), and writes channels back:

* rotate: the IK world rotations are turned into local rotations, then into
  rotate channels on the Euler branch nearest the FK channels (no flips);
  for 0 < ikBlend < 1 each joint's local rotation is the quaternion slerp of
  its FK and IK ones; ikBlend 0 writes the FK channels exactly;
* translate: FK translate times the bone's stretch factor (1 without
  stretch), blended linearly.

Chain joints are assumed unscaled (or uniformly scaled): rotations are
carried as pure rotations, positions use the full matrices.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS, refresh_rest_world, transform_attrs
from rigc.errors import Mark, SpecError
from rigc.kernels.channels import world_translation_to_channels
from rigc.kernels.ik import check_bone_lengths
from rigc.spec.base import Identifier, StrictModel, Vec3
from rigc import slots


class HandleSpec(StrictModel):
    """Fields every IK handle has; the kinds add their own."""

    name: Identifier
    startJoint: Identifier
    endJoint: Identifier
    parent: Identifier | None = None
    translate: Vec3 | None = None  # default: the end joint's rest position
    twist: float = 0.0  # degrees
    ikBlend: float = Field(1.0, ge=0, le=1)
    stretch: bool = False


def declare_handle(item: HandleSpec, b: Builder, extra: dict[str, AttrDef],
                   aliases: dict[str, str]) -> None:
    attrs, short = transform_attrs({"translate": item.translate or (0.0, 0.0, 0.0),
                                    "rotate": (0.0, 0.0, 0.0), "scale": (1.0, 1.0, 1.0),
                                    "rotateAxis": (0.0, 0.0, 0.0)})
    attrs["twist"] = AttrDef(default=item.twist)
    attrs["ikBlend"] = AttrDef(default=item.ikBlend, minimum=0.0, maximum=1.0)
    attrs["stretch"] = AttrDef(default=float(item.stretch), minimum=0.0, maximum=1.0,
                               value_type="bool")
    attrs.update(extra)
    short.update({"twi": "twist", "ikb": "ikBlend"}, **aliases)
    info = NodeInfo(name=item.name, kind="ikHandle", mark=b.mark(item, "name"), attrs=attrs,
                    aliases=short, parent=item.parent, is_transform=True)
    if item.parent is not None:
        info.extra_marks["parent"] = b.mark(item, "parent")
    b.add_node(info)


def resolve_chain(item: HandleSpec, b: Builder) -> list[str]:
    """startJoint ... endJoint, walking parents up from the end; bones checked."""
    b.node(item.startJoint, b.mark(item, "startJoint"), transform=True, what="joint")
    chain = [item.endJoint]
    info = b.node(item.endJoint, b.mark(item, "endJoint"), transform=True, what="joint")
    while info.name != item.startJoint:
        if info.parent is None:
            raise SpecError(f"endJoint '{item.endJoint}' is not below startJoint "
                            f"'{item.startJoint}' in the hierarchy", b.mark(item, "endJoint"))
        info = b.nodes[info.parent]
        chain.append(info.name)
    chain.reverse()
    if len(chain) < 2:
        raise SpecError("an IK chain needs an endJoint below its startJoint",
                        b.mark(item, "endJoint"))
    for name in chain:
        if b.nodes[name].kind != "joint":
            raise SpecError(f"'{name}' is a {b.nodes[name].kind}; an IK chain is made of joints",
                            b.mark(item, "endJoint"))
    rest = np.array([b.rest_world[n][:3, 3] for n in chain])
    try:
        check_bone_lengths(rest)
    except ValueError:
        lengths = np.linalg.norm(np.diff(rest, axis=0), axis=1)
        i = int(np.argmin(lengths))
        raise SpecError(f"zero-length bone {chain[i]} -> {chain[i + 1]} in the chain of IK "
                        f"handle '{item.name}': IK needs distinct joint positions",
                        b.mark(item, "endJoint")) from None
    return chain


def place_handle(item: HandleSpec, b: Builder, chain: list[str]) -> None:
    """Without `translate`, put the handle at the end joint's rest position."""
    if item.translate is not None:
        return
    parent = b.rest_world[item.parent] if item.parent is not None else None
    t = world_translation_to_channels(b.rest_world[chain[-1]][:3, 3], parent)
    node = b.nodes[item.name]
    for c, v in zip(CHANNELS["translate"], t):
        node.attrs[c].default = float(v)
    refresh_rest_world(b, item.name)  # the handle's (and its children's) rest world moved


def claim_chain(b: Builder, chain: list[str], label: str, mark: Mark, move_start: bool) -> None:
    for name in chain[:-1]:
        for c in CHANNELS["rotate"]:
            b.drive(slots.attribute(name, c), label, mark, blends=True)
    for name in chain[0 if move_start else 1:]:
        for c in CHANNELS["translate"]:
            b.drive(slots.attribute(name, c), label, mark, blends=True)


def chain_fields(b: Builder, chain: list[str], move_start: bool) -> dict:
    """Inputs, outputs and op fields describing the chain (see ChainOp)."""
    first = b.nodes[chain[0]]
    inputs = [b.world(first.parent)] if first.parent is not None else []
    for name in chain:
        for vec in ("translate", "rotate", "scale", "rotateAxis", "jointOrient"):
            inputs += [b.base(slots.attribute(name, c)) for c in CHANNELS[vec]]
    ssc = [b.nodes[n].segment_scale_compensate and b.nodes[n].parent is not None for n in chain]
    if ssc[0]:
        inputs += [slots.attribute(first.parent, c) for c in CHANNELS["scale"]]
    outputs = [slots.attribute(n, c) for n in chain[:-1] for c in CHANNELS["rotate"]]
    outputs += [slots.attribute(n, c) for n in chain[0 if move_start else 1:] for c in CHANNELS["translate"]]
    return dict(inputs=inputs, outputs=outputs, joints=list(chain), has_parent=first.parent
                is not None, rotate_orders=[b.nodes[n].rotate_order for n in chain], ssc=ssc,
                move_start=move_start)
