"""Space switches (`spaceSwitch:`): an enum attribute choosing the space a node lives in.

    spaceSwitch:
      - {node: hand_ctrl, spaces: [world, chest, head], attribute: space}

`hand_ctrl.space` (an enum: 0 world, 1 chest, 2 head; default the first space, or
`default: chest`) chooses which node the control follows, as if it were parented
there; `world` is the scene origin. The control keeps its own channels: they are
animated in the chosen space.

How it is built: a group node `<node>_spaceSwitch` (kind spaceSwitch) is inserted
between the node and its parent (the node's parent becomes the group, the group's the
node's old parent), and the group is placed by a parent constraint with one target per
space (rigc.ops.constraints.ParentConstraintOp). Each target keeps the offset it has at
the rest pose (maintainOffset), so at rest every space puts the group where the node's
parent is and switching spaces at rest moves nothing. The constraint's weights w0, w1,
... are driven by the enum (rigc.ops.space_switch.space_weights): weight
max(0, 1 - |space - i|), so a whole value follows one space and a fractional one (a
curve between two keys) blends the two neighbouring spaces linearly: positions
linearly, rotations by the normalised weighted quaternion sum (the constraint's
`average`). A `world` space is a locator `<node>_spaceSwitch_world` at the origin.

Switching at a frame moves the node unless its channels are keyed to compensate:
`rigc match SPEC --frame N --space hand_ctrl --to head` writes those keys
(rigc.io.space_match).

Refused: an unknown node or space node, a space listed twice, the node itself or one
of its descendants as a space (a cycle), an attribute name the node already has, a
joint with segmentScaleCompensate under a parent (the group would change the inverse
parent scale it sees).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from rigc import slots
from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS, transform_attrs
from rigc.errors import SpecError
from rigc.kernels.rotation import orthonormalize
from rigc.kernels.xform import invert_affine
from rigc.nodes.registry import NodeKind
from rigc.ops.constraints import ParentConstraintOp
from rigc.ops.space_switch import SpaceWeightsOp
from rigc.spec.base import Identifier, StrictModel

WORLD = "world"


class SpaceSwitchSpec(StrictModel):
    node: Identifier
    spaces: list[Identifier] = Field(min_length=2)  # node names; `world`: the scene origin
    attribute: Identifier = "space"
    default: Identifier | None = None  # the space at rest (default: the first)

    @model_validator(mode="after")
    def _spaces(self):
        if len(set(self.spaces)) != len(self.spaces):
            twice = next(s for s in self.spaces if self.spaces.count(s) > 1)
            raise ValueError(f"space '{twice}' is listed twice")
        if self.default is not None and self.default not in self.spaces:
            raise ValueError(f"default '{self.default}' is not one of the spaces "
                             f"{', '.join(self.spaces)}")
        return self


def group_name(item: SpaceSwitchSpec) -> str:
    return f"{item.node}_spaceSwitch"


def _world_name(item: SpaceSwitchSpec) -> str:
    return f"{group_name(item)}_world"


def declare(item: SpaceSwitchSpec, b: Builder) -> None:
    mark = b.mark(item, "node")
    info = b.node(item.node, mark, transform=True, what="node to space-switch")
    if info.world_op:
        raise SpecError(f"'{item.node}' is a {info.kind}, placed by its own kind; it cannot "
                        "switch spaces", mark)
    if info.segment_scale_compensate and info.parent is not None:
        raise SpecError(f"joint '{item.node}' has segmentScaleCompensate: a space switch would "
                        "change the parent scale it compensates; switch a transform above it",
                        mark)
    if item.attribute in info.attrs or item.attribute in info.aliases:
        raise SpecError(f"'{item.node}' already has an attribute '{item.attribute}'",
                        b.mark(item, "attribute"))
    default = item.spaces.index(item.default) if item.default is not None else 0
    info.attrs[item.attribute] = AttrDef(default=float(default), minimum=0.0,
                                         maximum=float(len(item.spaces) - 1), value_type="enum")
    zero = {"translate": (0.0, 0.0, 0.0), "rotate": (0.0, 0.0, 0.0), "scale": (1.0, 1.0, 1.0),
            "rotateAxis": (0.0, 0.0, 0.0)}
    attrs, short = transform_attrs(zero)
    attrs.update({f"w{i}": AttrDef(default=float(i == default), minimum=0.0)
                  for i in range(len(item.spaces))})
    attrs["blend"] = AttrDef(default=1.0, animatable=False)
    group = NodeInfo(name=group_name(item), kind="spaceSwitch", mark=mark, attrs=attrs,
                     aliases=short, parent=info.parent, is_transform=True)
    if info.parent is not None:
        group.extra_marks["parent"] = info.extra_marks.get("parent", info.mark)
    b.add_node(group)
    info.parent = group.name
    info.extra_marks["parent"] = mark
    if WORLD in item.spaces:
        attrs, short = transform_attrs(zero)
        b.add_node(NodeInfo(name=_world_name(item), kind="locator", mark=b.mark(item, "spaces"),
                            attrs=attrs, aliases=short, is_transform=True))


def _targets(item: SpaceSwitchSpec) -> list[str]:
    return [_world_name(item) if s == WORLD else s for s in item.spaces]


def drive(item: SpaceSwitchSpec, b: Builder) -> None:
    label = f"spaceSwitch {item.node}"
    for i, (space, target) in enumerate(zip(item.spaces, _targets(item))):
        mark = b.mark(item, "spaces", i)
        if space == WORLD:
            continue
        b.node(target, mark, transform=True, what="space node")
        walk = target
        while walk is not None:
            if walk == item.node:
                raise SpecError(f"space '{space}' is '{item.node}' or below it: it would "
                                "follow itself", mark)
            walk = b.nodes[walk].parent
    group = group_name(item)
    for vec in ("translate", "rotate"):
        for c in CHANNELS[vec]:
            b.drive(slots.attribute(group, c), label, b.mark(item, "node"), blends=True)
    for i in range(len(item.spaces)):
        b.drive(slots.attribute(group, f"w{i}"), f"{label} (its '{item.attribute}' enum)",
                b.mark(item, "attribute"), blends=False)


def lower(item: SpaceSwitchSpec, b: Builder) -> None:
    group = group_name(item)
    info = b.nodes[group]
    targets = _targets(item)
    count = len(targets)
    weights = [slots.attribute(group, f"w{i}") for i in range(count)]
    origin = b.origin(b.mark(item, "node"))
    b.emit(SpaceWeightsOp(label=f"spaceSwitch {item.node} weights",
                          inputs=(slots.attribute(item.node, item.attribute),), outputs=tuple(weights),
                          origin=origin, node=item.node, group=group, spaces=list(item.spaces)))
    target_rest = np.array([b.rest_world[t] for t in targets])
    linear = target_rest[:, :3, :3]
    singular = np.flatnonzero(np.abs(np.linalg.det(linear)) <= 1e-12 * np.max(
        np.abs(linear), axis=(-2, -1)) ** 3)
    if singular.size:
        raise SpecError(f"space '{item.spaces[singular[0]]}' has a zero scale at the rest pose, "
                        "so there is no offset to keep", b.mark(item, "spaces", int(singular[0])))
    # the frame the op maps onto the group's rest channels (all zero): its parent's
    # orthonormalised rest frame, as the parent constraint's maintainOffset takes it
    frame = np.eye(4)
    if info.parent is not None:
        parent_rest = b.rest_world[info.parent]
        frame[:3, :3] = orthonormalize(parent_rest[:3, :3])
        frame[:3, 3] = parent_rest[:3, 3]
    inputs = [b.world(t) for t in targets] + weights + [slots.attribute(group, "blend")]
    if info.parent is not None:
        inputs.append(b.world(info.parent))
    channels = [b.base(slots.attribute(group, c)) for vec in ("translate", "rotate") for c in CHANNELS[vec]]
    inputs += channels + [slots.attribute(group, c) for c in CHANNELS["rotateAxis"]]
    outputs = [slots.attribute(group, c) for vec in ("translate", "rotate") for c in CHANNELS[vec]]
    b.emit(ParentConstraintOp(label=f"spaceSwitch {item.node}", inputs=tuple(inputs),
                              outputs=tuple(outputs), origin=origin, n_targets=count,
                              has_parent=info.parent is not None, axes=[0, 1, 2],
                              offsets=invert_affine(target_rest) @ frame,
                              rotate_order=info.rotate_order, has_joint_orient=False,
                              interp="average"))


KINDS = [NodeKind(section="spaceSwitch", model=SpaceSwitchSpec, declare=declare, drive=drive,
                  lower=lower)]
