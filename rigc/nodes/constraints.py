"""Constraints: orient, point, parent, aim and scale, in the `constraints:` section.

    constraints:
      - {type: orient, driven: wrist_half, targets: [wrist, wrist_rest], axes: [x]}
      - type: point
        driven: ik_ctrl
        targets: [{node: hand_loc, weight: 1}, {node: hip_loc, weight: 0}]
        maintainOffset: true

Each constraint is a node (`name:`, default `<driven>_<type>Constraint`)
with one weight attribute per target, `w0, w1, ...` (aliased `<target>W<i>`
as in Maya), and `blend` (0..1); all animatable. It is a *blending* driver:
it claims only the driven's channels on `axes` (default all) and reads their
base values (`slot@base`), so the driven keeps its own value where
the weights sum to zero or blend is 0:

* translate/scale: final = base + blend · (constrained - base);
* rotate: the base orientation (claimed channels' base values with the
  other channels' final values) is slerped towards the constrained one by
  blend, then decomposed on the Euler branch nearest the base channel values
  (no flips); only the claimed channels are written.

maintainOffset captures, per target, the offset at the rest pose so that at
rest the constraint is a no-op (Maya): it writes the driven's own static
channel values back, so its world matrix is its rest world matrix. The
offsets are taken against what the op inverts, not against the driven's
world matrix: for point, the driven's own translate minus the target's
position in the driven's rest parent space (translate lives there); for
orient/parent/aim, a rotation in the target's frame that lands on
P · JO · R · RA (rigc.ops.constraints.channels_world_rotation, P the
parent's orthonormalised rest frame), which differs from the driven's
orthonormalised world rotation under a non-uniformly scaled parent; for
scale, a ratio. Aim degenerate cases: rigc.kernels.constraint.aim_rotation.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS
from rigc.errors import SpecError
from rigc.kernels import constraint as ck
from rigc.kernels.channels import world_translation_to_channels
from rigc.kernels.rotation import orthonormalize
from rigc.kernels.xform import invert_affine
from rigc.nodes.registry import NodeKind
from rigc.ops.constraints import (AimConstraintOp, OrientConstraintOp, ParentConstraintOp,
                                  PointConstraintOp, ScaleConstraintOp, channels_world_rotation,
                                  nonzero)
from rigc.spec.base import Identifier, StrictModel, Vec3
from rigc import slots

Axis = Literal["x", "y", "z"]


class Target(StrictModel):
    node: Identifier
    weight: float = Field(1.0, ge=0)


class ConstraintSpec(StrictModel):
    name: Identifier | None = None
    driven: Identifier
    targets: list[Identifier | Target] = Field(min_length=1)
    axes: list[Axis] = Field(default_factory=lambda: ["x", "y", "z"], min_length=1)
    maintainOffset: bool = False
    blend: float = Field(1.0, ge=0, le=1)

    @field_validator("axes")
    @classmethod
    def _unique(cls, value: list[str]) -> list[str]:
        if len(set(value)) != len(value):
            raise ValueError(f"axes {value} name an axis twice")
        return value


class OrientSpec(ConstraintSpec):
    type: Literal["orient"]
    interpType: Literal[ck.INTERP_TYPES] = "average"  # type: ignore[valid-type]


class PointSpec(ConstraintSpec):
    type: Literal["point"]


class ScaleSpec(ConstraintSpec):
    type: Literal["scale"]


class ParentSpec(ConstraintSpec):
    """Translate and rotate; `axes` applies to both."""

    type: Literal["parent"]
    interpType: Literal[ck.INTERP_TYPES] = "average"  # type: ignore[valid-type]


class AimSpec(ConstraintSpec):
    """Turn aimVector (node frame) towards the weighted target position.

    worldUpType: scene (+Y), vector (worldUpVector, world space), object
    (towards worldUpObject's position), objectRotation (worldUpVector in
    worldUpObject's frame).
    """

    type: Literal["aim"]
    aimVector: Vec3 = (1.0, 0.0, 0.0)
    upVector: Vec3 = (0.0, 1.0, 0.0)
    worldUpType: Literal["scene", "vector", "object", "objectRotation"] = "scene"
    worldUpVector: Vec3 = (0.0, 1.0, 0.0)
    worldUpObject: Identifier | None = None

    @model_validator(mode="after")
    def _vectors(self):
        aim, up = np.array(self.aimVector), np.array(self.upVector)
        if np.linalg.norm(aim) == 0 or np.linalg.norm(up) == 0:
            raise ValueError("aimVector and upVector must not be zero")
        if np.linalg.norm(np.cross(aim, up)) <= 1e-9 * np.linalg.norm(aim) * np.linalg.norm(up):
            raise ValueError("aimVector and upVector must not be parallel")
        needs_object = self.worldUpType in ("object", "objectRotation")
        if needs_object != (self.worldUpObject is not None):
            raise ValueError(f"worldUpType {self.worldUpType} "
                             + ("needs worldUpObject" if needs_object else
                                "does not use worldUpObject"))
        return self


# which channel vectors each type writes
_WRITES = {"orient": ("rotate",), "point": ("translate",), "scale": ("scale",),
           "parent": ("translate", "rotate"), "aim": ("rotate",)}


def _name(item: ConstraintSpec) -> str:
    return item.name or f"{item.driven}_{item.type}Constraint"


def _targets(item: ConstraintSpec) -> list[tuple[str, float]]:
    return [(t, 1.0) if isinstance(t, str) else (t.node, t.weight) for t in item.targets]


def _mask(item: ConstraintSpec) -> list[int]:
    return sorted("xyz".index(a) for a in item.axes)


def declare(item: ConstraintSpec, b: Builder) -> None:
    attrs = {f"w{i}": AttrDef(default=w, minimum=0.0) for i, (_, w) in enumerate(_targets(item))}
    attrs["blend"] = AttrDef(default=item.blend, minimum=0.0, maximum=1.0)
    aliases = {f"{t}W{i}": f"w{i}" for i, (t, _) in enumerate(_targets(item))}
    b.add_node(NodeInfo(name=_name(item), kind=f"{item.type}Constraint",
                        mark=b.mark(item, "type"), attrs=attrs, aliases=aliases))


def drive(item: ConstraintSpec, b: Builder) -> None:
    label = f"{item.type}Constraint {_name(item)}"
    driven = b.node(item.driven, b.mark(item, "driven"), transform=True, what="driven node")
    if driven.world_op:
        raise SpecError(f"'{item.driven}' is a {driven.kind}, placed by its own kind; it has no "
                        "channels to constrain", b.mark(item, "driven"))
    seen: set[str] = set()
    for i, (t, _) in enumerate(_targets(item)):
        mark = b.mark(item, "targets", i)
        b.node(t, mark, transform=True, what="target")
        if t == item.driven:
            raise SpecError(f"'{t}' cannot constrain itself", mark)
        if t in seen:
            raise SpecError(f"target '{t}' is listed twice", mark)
        seen.add(t)
    if isinstance(item, AimSpec) and item.worldUpObject is not None:
        b.node(item.worldUpObject, b.mark(item, "worldUpObject"), transform=True,
               what="worldUpObject")
    for vec in _WRITES[item.type]:
        for i in _mask(item):
            b.drive(slots.attribute(item.driven, CHANNELS[vec][i]), label, b.mark(item, "driven"),
                    blends=True)


# -- lowering ------------------------------------------------------------------

def _slots(driven: str, vec: str) -> list[str]:
    return [slots.attribute(driven, c) for c in CHANNELS[vec]]


def _read(b: Builder, driven: str, vec: str) -> list[str]:
    """The channel slots a constraint reads: base values of claimed ones, else final."""
    return [b.base(s) for s in _slots(driven, vec)]


def _rotation_inputs(b: Builder, info: NodeInfo) -> list[str]:
    read = _read(b, info.name, "rotate")
    if "jointOrientX" in info.attrs:
        read += _slots(info.name, "jointOrient")
    return read + _slots(info.name, "rotateAxis")


def _static(info: NodeInfo, vec: str) -> np.ndarray:
    return np.array([info.attrs[c].default for c in CHANNELS[vec]], dtype=np.float64)


def _rest_rotation(b: Builder, info: NodeInfo) -> np.ndarray:
    """(3,3) the world rotation the rotation ops turn into the driven's rest channels."""
    parent = b.rest_world[info.parent] if info.parent is not None else None
    jo = _static(info, "jointOrient") if "jointOrientX" in info.attrs else None
    return channels_world_rotation(parent, _static(info, "rotate"), jo,
                                   _static(info, "rotateAxis"), info.rotate_order)


def _check_scaled(item: ConstraintSpec, b: Builder, target_rest: np.ndarray) -> None:
    """maintainOffset of parent/scale divides by each target's rest frame: it must be invertible."""
    linear = target_rest[:, :3, :3]
    size = np.max(np.abs(linear), axis=(-2, -1))
    singular = np.flatnonzero(np.abs(np.linalg.det(linear)) <= 1e-12 * size ** 3)
    if singular.size:
        i = int(singular[0])
        raise SpecError(f"maintainOffset: target '{_targets(item)[i][0]}' has a zero scale at the "
                        "rest pose, so there is no offset to keep", b.mark(item, "targets", i))


def lower(item: ConstraintSpec, b: Builder) -> None:
    name = _name(item)
    info = b.nodes[item.driven]
    targets = [t for t, _ in _targets(item)]
    rest = b.rest_world[item.driven]
    parent_rest = b.rest_world[info.parent] if info.parent is not None else None
    target_rest = np.array([b.rest_world[t] for t in targets])
    inputs = [b.world(t) for t in targets] + [slots.attribute(name, f"w{i}") for i in range(len(targets))]
    inputs.append(slots.attribute(name, "blend"))
    if info.parent is not None:
        inputs.append(b.world(info.parent))
    outputs = [s for vec in _WRITES[item.type] for i, s in enumerate(_slots(item.driven, vec))
               if i in _mask(item)]
    common = dict(label=f"{item.type}Constraint {name}", outputs=tuple(outputs),
                  origin=b.origin(b.mark(item, "type")), n_targets=len(targets),
                  has_parent=info.parent is not None, axes=_mask(item))
    rotation = dict(rotate_order=info.rotate_order, has_joint_orient="jointOrientX" in info.attrs)
    offset = item.maintainOffset
    if isinstance(item, OrientSpec):
        rot = orthonormalize(target_rest[:, :3, :3])
        offsets = np.swapaxes(rot, -1, -2) @ _rest_rotation(b, info) if offset else \
            np.broadcast_to(np.eye(3), rot.shape).copy()
        op = OrientConstraintOp(inputs=tuple(inputs + _rotation_inputs(b, info)), **common,
                                **rotation, offsets=offsets, interp=item.interpType)
    elif isinstance(item, PointSpec):
        offsets = np.zeros((len(targets), 3))
        if offset:
            offsets = _static(info, "translate") - world_translation_to_channels(
                target_rest[:, :3, 3], parent_rest)
        op = PointConstraintOp(inputs=tuple(inputs + _read(b, item.driven, "translate")),
                               **common, offsets=offsets)
    elif isinstance(item, ScaleSpec):
        op = _scale_op(item, b, info, inputs, common, target_rest)
    elif isinstance(item, ParentSpec):
        offsets = np.broadcast_to(np.eye(4), target_rest.shape).copy()
        if offset:
            # the point the op maps to the rest translate, also under a zero-scale parent
            # (whose inverse world_translation_to_channels replaces by a shift)
            own = _static(info, "translate")
            frame = np.eye(4)
            frame[:3, :3] = _rest_rotation(b, info)
            frame[:3, 3] = rest[:3, 3] + own - world_translation_to_channels(rest[:3, 3],
                                                                             parent_rest)
            _check_scaled(item, b, target_rest)
            offsets = invert_affine(target_rest) @ frame
        op = ParentConstraintOp(
            inputs=tuple(inputs + _read(b, item.driven, "translate") + _rotation_inputs(b, info)),
            **common, **rotation, offsets=offsets, interp=item.interpType)
    else:
        op = _aim_op(item, b, info, inputs, common, rotation, target_rest)
    b.emit(op)


def _scale_op(item: ScaleSpec, b: Builder, info: NodeInfo, inputs, common, target_rest):
    compensate = info.segment_scale_compensate and info.parent is not None
    offsets = np.ones((len(target_rest), 3))
    if item.maintainOffset:
        _check_scaled(item, b, target_rest)
        own = _static(info, "scale")
        offsets = own / nonzero(np.linalg.norm(target_rest[:, :3, :3], axis=-2))
        if info.parent is not None:
            frame = np.linalg.norm(b.rest_world[info.parent][:3, :3], axis=-2)
            if compensate:
                frame = frame / nonzero(_static(b.nodes[info.parent], "scale"))
            offsets = offsets * nonzero(frame)  # the op divides by nonzero(frame)
    inputs = inputs + _read(b, item.driven, "scale")
    if compensate:
        inputs += _slots(info.parent, "scale")
    return ScaleConstraintOp(inputs=tuple(inputs), **common, offsets=offsets,
                             compensate=compensate)


def _aim_op(item: AimSpec, b: Builder, info: NodeInfo, inputs, common, rotation, target_rest):
    translate = [slots.attribute(item.driven, c) for c in CHANNELS["translate"]]
    inputs = inputs + translate + _rotation_inputs(b, info)
    if item.worldUpObject is not None:
        inputs.append(b.world(item.worldUpObject))
    aim, up = np.array(item.aimVector, float), np.array(item.upVector, float)
    world_up = np.array([0.0, 1.0, 0.0]) if item.worldUpType == "scene" else \
        np.array(item.worldUpVector, float)
    offsets = np.eye(3)
    if item.maintainOffset:
        rest = b.rest_world[item.driven]
        origin = rest[:3, 3]
        weights, _ = ck.normalized_weights(np.array([w for _, w in _targets(item)]))
        if item.worldUpType == "object":
            up_rest = b.rest_world[item.worldUpObject][:3, 3] - origin
        elif item.worldUpType == "objectRotation":
            up_rest = b.rest_world[item.worldUpObject][:3, :3] @ world_up
        else:
            up_rest = world_up
        own = _rest_rotation(b, info)
        rot, defined = ck.aim_rotation(weights @ target_rest[:, :3, 3] - origin, up_rest, aim, up,
                                       own @ up)
        if not defined:
            raise SpecError("maintainOffset: at the rest pose the aim target sits on the driven "
                            f"node '{item.driven}', so there is no aim direction to keep",
                            b.mark(item, "maintainOffset"))
        offsets = rot.T @ own
    return AimConstraintOp(inputs=tuple(inputs), **common, **rotation, offsets=offsets,
                           aim_vector=aim, up_vector=up, world_up_type=item.worldUpType,
                           world_up_vector=world_up)


def mirror(it):
    """A mirrored instance's copy. Names are all that change, except for an aim constraint
    on a mirrored node: its aim and up vectors (the driven's frame, whose axes all reverse)
    negate; a world up vector is reflected (M·v), or negated in a mirrored object's frame,
    or conjugated into an unmirrored one's (Rᵀ·M·R·v at rest); the scene up (+Y) becomes
    a vector when the plane flips Y."""
    item, m = it.copy, it.mirror
    if not isinstance(item, AimSpec) or not m.is_mirrored(item.driven):
        return item
    update = {"aimVector": tuple(-np.array(item.aimVector) + 0.0),
              "upVector": tuple(-np.array(item.upVector) + 0.0)}
    up = np.array(item.worldUpVector, dtype=np.float64)
    if item.worldUpType == "scene" and m.n == 1:
        update.update(worldUpType="vector", worldUpVector=tuple(m.reflect([0.0, 1.0, 0.0])))
    elif item.worldUpType == "vector":
        update["worldUpVector"] = tuple(m.reflect(up))
    elif item.worldUpType == "objectRotation" and m.is_mirrored(item.worldUpObject):
        update["worldUpVector"] = tuple(-up + 0.0)
    elif item.worldUpType == "objectRotation":
        R = m.world(item.worldUpObject)[:3, :3]
        R = R / np.linalg.norm(R, axis=0)
        update["worldUpVector"] = tuple(R.T @ m.M @ R @ up)
    return item.model_copy(update=update)


KINDS = [NodeKind(section="constraints", model=model, type=kind, declare=declare, drive=drive,
              lower=lower, mirror=mirror)
         for kind, model in (("orient", OrientSpec), ("point", PointSpec), ("parent", ParentSpec),
                             ("aim", AimSpec), ("scale", ScaleSpec))]
