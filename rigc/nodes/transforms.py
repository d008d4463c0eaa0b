"""Joints and plain transforms (locators, controls, groups)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import transform_attrs
from rigc.errors import SpecError
from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler
from rigc.nodes.registry import NodeKind
from rigc.spec.base import ROTATE_ORDERS, Identifier, StrictModel, Vec3
from rigc.spec.mirror import vector_update

Axis = Literal["x", "y", "z", "-x", "-y", "-z"]

RotateOrder = Literal[ROTATE_ORDERS]  # type: ignore[valid-type]

QUATERNION_NODES = "rotate:quaternion"  # b.state key: {node: mark of its rotateInterpolation}


class CustomAttribute(StrictModel):
    """A user attribute (e.g. ikBlend, fkIk, bulge): animatable and drivable."""

    name: Identifier
    type: Literal["float", "int", "bool", "enum"] = "float"
    default: float = 0.0
    min: float | None = None
    max: float | None = None
    enum: list[str] | None = None  # names of an enum's values 0, 1, 2...


class TransformBase(StrictModel):
    name: Identifier
    parent: Identifier | None = None
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    rotateAxis: Vec3 = (0.0, 0.0, 0.0)
    rotateOrder: RotateOrder = "xyz"
    # quaternion: the rotation is one value, animated by one quaternion curve on
    # `node.rotate` (rigc.nodes.animation); its rotate channels may only be read
    rotateInterpolation: Literal["euler", "quaternion"] = "euler"
    attributes: list[CustomAttribute] = Field(default_factory=list)


class JointOrientSpec(StrictModel):
    """Compute jointOrient like Maya's Orient Joint (rigc.nodes.joint_orient)."""

    aim: Axis = "x"  # points at the first child joint (or aimAt)
    up: Axis = "y"  # points along the world up, made perpendicular to the aim
    worldUp: Vec3 = (0.0, 1.0, 0.0)
    upObject: Identifier | None = None  # up: from the joint towards this node instead
    aimAt: Identifier | None = None  # aim at this node instead of the first child joint

    @model_validator(mode="after")
    def _axes(self):
        if self.aim[-1] == self.up[-1]:
            raise ValueError(f"aim '{self.aim}' and up '{self.up}' must be different axes")
        if self.upObject is not None and "worldUp" in self.model_fields_set:
            raise ValueError("give worldUp or upObject, not both")
        if not any(self.worldUp):
            raise ValueError("worldUp must not be [0, 0, 0]")
        return self


class JointSpec(TransformBase):
    jointOrient: Vec3 = (0.0, 0.0, 0.0)
    segmentScaleCompensate: bool = True
    position: Vec3 | None = None  # world rest position instead of translate
    orient: JointOrientSpec | Literal[False] | None = None  # also orients the joints below


class TransformSpec(TransformBase):
    type: Literal["transform", "locator"] = "transform"


def custom_attrs(item: TransformBase, b: Builder, reserved) -> dict[str, AttrDef]:
    """Declared custom attributes, checked for clashes and sane ranges."""
    out: dict[str, AttrDef] = {}
    for i, a in enumerate(item.attributes):
        mark = b.mark(item, "attributes", i)
        if a.name in reserved or a.name in out:
            raise SpecError(f"attribute '{a.name}' of '{item.name}' is defined twice", mark)
        if a.min is not None and a.max is not None and a.min > a.max:
            raise SpecError(f"attribute '{a.name}': min {a.min} is greater than max {a.max}", mark)
        if a.type == "enum" and not a.enum:
            raise SpecError(f"enum attribute '{a.name}' needs 'enum: [names...]'", mark)
        out[a.name] = AttrDef(default=float(a.default), minimum=a.min, maximum=a.max,
                              value_type=a.type)
    return out


def _declare(item: TransformBase, b: Builder, kind: str, vectors: dict) -> None:
    attrs, aliases = transform_attrs(vectors)
    attrs.update(custom_attrs(item, b, attrs))
    info = NodeInfo(name=item.name, kind=kind, mark=b.mark(item, "name"), attrs=attrs,
                    aliases=aliases, parent=item.parent, is_transform=True,
                    rotate_order=item.rotateOrder,
                    segment_scale_compensate=getattr(item, "segmentScaleCompensate", False))
    if item.parent is not None:
        info.extra_marks["parent"] = b.mark(item, "parent")
    b.add_node(info)
    if item.rotateInterpolation == "quaternion":
        b.state.setdefault(QUATERNION_NODES, {})[item.name] = b.mark(item, "rotateInterpolation")


def declare_joint(item: JointSpec, b: Builder) -> None:
    _declare(item, b, "joint", {"translate": item.translate, "rotate": item.rotate,
                                "scale": item.scale, "rotateAxis": item.rotateAxis,
                                "jointOrient": item.jointOrient})
    given = item.model_fields_set
    if "jointOrient" in given:
        b.nodes[item.name].extra_marks["jointOrient"] = b.mark(item, "jointOrient")
    if item.position is not None:
        if "translate" in given:
            raise SpecError(f"joint '{item.name}' gives both translate and position; "
                            "position places it in world space, so give one",
                            b.mark(item, "position"))
        b.state.setdefault("joint:position", {})[item.name] = (item.position,
                                                               b.mark(item, "position"))
    if item.orient is not None:
        if item.orient is not False and "jointOrient" in given:
            raise SpecError(f"joint '{item.name}' gives both jointOrient and orient; orient "
                            "computes the jointOrient, so give one", b.mark(item, "orient"))
        b.state.setdefault("joint:orient", {})[item.name] = (item.orient, b.mark(item, "orient"))


def declare_transform(item: TransformSpec, b: Builder) -> None:
    _declare(item, b, item.type, {"translate": item.translate, "rotate": item.rotate,
                                  "scale": item.scale, "rotateAxis": item.rotateAxis})




def mirror_joint(it) -> JointSpec:
    """A mirrored instance's joint (rigc.spec.mirror.MirrorItem): under a mirrored parent
    only translate negates; a root gets translate G·t and jointOrient P·JO (rotate,
    rotateAxis and scale unchanged). position and orient are not mirrored yet."""
    item, m = it.copy, it.mirror
    if not m.is_mirrored(item.name):
        return item
    for key in ("position", "orient"):
        if key in item.model_fields_set:
            raise SpecError(f"cannot mirror joint '{item.name}': {key} is not mirrored yet "
                            "(give it translate and jointOrient, or instantiate each side)",
                            it.mark(key))
    update = vector_update(item, "translate", m.translate(item.name, item.translate))
    _, P, child = m.local_mirror(item.name)
    if child:
        return item.model_copy(update=update)
    jo = euler_to_matrix(np.radians(np.array(item.jointOrient)), "xyz")
    update |= vector_update(item, "jointOrient", np.degrees(matrix_to_euler(P @ jo, "xyz")),
                            angles=True)
    if not np.array_equal(np.abs(P), np.diag(np.abs(np.diag(P)))):
        s = m.rest_scale(item.parent)
        if s is not None and item.segmentScaleCompensate and \
                np.abs(s - s[0]).max() > 1e-12 * abs(s[0]):
            raise SpecError(f"cannot mirror root joint '{item.name}' under the non-uniformly "
                            f"scaled '{item.parent}'", it.node.mark)
    return item.model_copy(update=update)


def mirror_transform(it) -> TransformSpec:
    """A mirrored instance's locator or transform: translate as a joint's; a root's rotate
    channels mirror ((rx, -ry, -rz) for YZ) and its rotateAxis becomes M·Rᵀ·M·P·R·RA."""
    item, m = it.copy, it.mirror
    if not m.is_mirrored(item.name):
        return item
    update = vector_update(item, "translate", m.translate(item.name, item.translate))
    _, P, child = m.local_mirror(item.name)
    if child:
        return item.model_copy(update=update)
    r = np.array(item.rotate, dtype=np.float64)
    R = euler_to_matrix(np.radians(r), item.rotateOrder)
    RA = euler_to_matrix(np.radians(np.array(item.rotateAxis)), "xyz")
    mirrored = r.copy()
    mirrored[[a for a in range(3) if a != m.n]] *= -1
    update |= vector_update(item, "rotate", mirrored)
    ra = m.M @ R.T @ m.M @ P @ R @ RA
    update |= vector_update(item, "rotateAxis", np.degrees(matrix_to_euler(ra, "xyz")),
                            angles=True)
    return item.model_copy(update=update)


KINDS = [
    NodeKind(section="joints", model=JointSpec, declare=declare_joint, mirror=mirror_joint),
    NodeKind(section="transforms", model=TransformSpec, declare=declare_transform,
             mirror=mirror_transform),
]
