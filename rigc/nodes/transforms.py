"""Joints and plain transforms (locators, controls, groups)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import transform_attrs
from rigc.errors import SpecError
from rigc.nodes.registry import NodeKind
from rigc.spec.base import ROTATE_ORDERS, Identifier, StrictModel, Vec3

RotateOrder = Literal[ROTATE_ORDERS]  # type: ignore[valid-type]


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
    attributes: list[CustomAttribute] = Field(default_factory=list)


class JointSpec(TransformBase):
    jointOrient: Vec3 = (0.0, 0.0, 0.0)
    segmentScaleCompensate: bool = True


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


def declare_joint(item: JointSpec, b: Builder) -> None:
    _declare(item, b, "joint", {"translate": item.translate, "rotate": item.rotate,
                                "scale": item.scale, "rotateAxis": item.rotateAxis,
                                "jointOrient": item.jointOrient})


def declare_transform(item: TransformSpec, b: Builder) -> None:
    _declare(item, b, item.type, {"translate": item.translate, "rotate": item.rotate,
                                  "scale": item.scale, "rotateAxis": item.rotateAxis})




KINDS = [
    NodeKind(section="joints", model=JointSpec, declare=declare_joint),
    NodeKind(section="transforms", model=TransformSpec, declare=declare_transform),
]
