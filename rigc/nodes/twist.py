"""Twist distribution: a driver's roll about its bone axis, spread over twist joints.

    twist:
      - name: forearm_twist
        driver: wrist
        reference: parent      # or rest
        axis: x
        joints: [twist_1, twist_2, twist_3]
        multipliers: [0.9, 0.5, 0.2]   # or falloff: linear (1, (N-1)/N, ... 1/N)

The twist is the swing-twist decomposition of the driver's rotation
relative to a reference, expressed in the driver's own frame:
    relative = RA^T · R0^T · R(rotate channels) · RA,
R0 = identity (`parent`: the frame the joint has with zero rotate channels,
joint orient included) or R(rest channels) (`rest`). Its twist angle about
`axis` is taken on the 2π branch nearest the driver's rotate channel on that
axis (minus its rest value for `rest`), so it needs no state: 0 -> 400° of
rotateX gives 0 -> 400° of twist, smoothly, with or without swing (as long
as the swing stays below 180°, where the twist is undefined and reported as
the branch of 0 nearest the channel).

Each joint gets `rotate<Axis> = multiplier × twist` (degrees). The node is a
replacing driver, like an expression: those channels cannot also be animated
or constrained. The twist (degrees) is also the attribute `<name>.twist`,
for expressions.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS
from rigc.errors import SpecError
from rigc.kernels.rotation import euler_to_matrix
from rigc.nodes.registry import NodeKind
from rigc.ops.twist import TwistOp
from rigc.spec.base import Identifier, StrictModel
from rigc import slots


class TwistSpec(StrictModel):
    name: Identifier
    driver: Identifier
    reference: Literal["parent", "rest"] = "parent"
    axis: Literal["x", "y", "z"] = "x"
    joints: list[Identifier] = Field(min_length=1)
    multipliers: list[float] | None = None
    falloff: Literal["linear"] | None = None

    @model_validator(mode="after")
    def _one_rule(self):
        if self.multipliers is not None and self.falloff is not None:
            raise ValueError("give either 'multipliers' or 'falloff', not both")
        if self.multipliers is not None and len(self.multipliers) != len(self.joints):
            raise ValueError(f"{len(self.multipliers)} multipliers for {len(self.joints)} joints")
        return self


def multipliers(item: TwistSpec) -> np.ndarray:
    """The per-joint factors; `falloff: linear` (the default) gives joints[0] 1, the last 1/N."""
    if item.multipliers is not None:
        return np.array(item.multipliers, dtype=np.float64)
    n = len(item.joints)
    return (n - np.arange(n)) / n


def declare(item: TwistSpec, b: Builder) -> None:
    b.add_node(NodeInfo(name=item.name, kind="twistDistribution", mark=b.mark(item, "name"),
                        attrs={"twist": AttrDef(default=0.0)}))


def _channel(item: TwistSpec) -> str:
    return CHANNELS["rotate"]["xyz".index(item.axis)]


def drive(item: TwistSpec, b: Builder) -> None:
    label = f"twist {item.name}"
    driver = b.node(item.driver, b.mark(item, "driver"), transform=True, what="driver")
    if driver.world_op:
        raise SpecError(f"'{item.driver}' is a {driver.kind}, placed by its own kind; it has no "
                        "rotate channels to read a twist from", b.mark(item, "driver"))
    b.drive(slots.attribute(item.name, "twist"), label, b.mark(item, "name"), blends=False)
    seen: set[str] = set()
    for i, joint in enumerate(item.joints):
        mark = b.mark(item, "joints", i)
        if b.node(joint, mark, transform=True, what="twist joint").world_op:
            raise SpecError(f"twist joint '{joint}' has no rotate channels", mark)
        if joint == item.driver:
            raise SpecError(f"'{joint}' is the driver; it cannot also be a twist joint", mark)
        if joint in seen:
            raise SpecError(f"twist joint '{joint}' is listed twice", mark)
        seen.add(joint)
        b.drive(slots.attribute(joint, _channel(item)), label, mark, blends=False)


def lower(item: TwistSpec, b: Builder) -> None:
    info = b.nodes[item.driver]
    axis = "xyz".index(item.axis)
    reference, rest_channel = np.eye(3), 0.0
    if item.reference == "rest":
        rest = np.array([info.attrs[c].default for c in CHANNELS["rotate"]])
        reference, rest_channel = euler_to_matrix(np.radians(rest), info.rotate_order), rest[axis]
    inputs = [slots.attribute(item.driver, c) for c in CHANNELS["rotate"] + CHANNELS["rotateAxis"]]
    outputs = [slots.attribute(item.name, "twist")] + [slots.attribute(j, _channel(item)) for j in item.joints]
    b.emit(TwistOp(label=f"twist {item.name}", inputs=tuple(inputs), outputs=tuple(outputs),
                   origin=b.origin(b.mark(item, "name")), rotate_order=info.rotate_order,
                   axis=axis, reference=reference, rest_channel=float(rest_channel),
                   multipliers=multipliers(item)))


def mirror(it) -> TwistSpec:
    """A mirrored instance's twist node: renaming is all (its multipliers are fractions of
    the driver's own roll, which mirrors as a rotation)."""
    return it.copy


KINDS = [NodeKind(section="twist", model=TwistSpec, declare=declare, drive=drive, lower=lower,
                  mirror=mirror)]
