"""Pose readers: a cone reader and an RBF pose-space driver, for correctives.

    poseReaders:
      - type: cone
        name: elbow_cone
        node: wrist_aim            # reads this node's axis ...
        axis: x
        space: elbow_parent        # ... in this node's frame (default: its parent; world if none)
        target: [0, 0, 1]          # weight 1 here (default: the axis at rest, in `space`)
        angle: 90                  # half-angle of the cone (degrees) where the weight reaches 0
        falloff: smooth            # linear | smooth (3x² - 2x³)
      - type: rbf
        name: shoulder_psd
        inputs: [shoulder.rotateY, shoulder.rotateZ]
        outputs: [arm_correctives.up, arm_correctives.forward]
        poses:                     # example poses: input values -> output values
          - {input: [0, 0], output: [0, 0]}
          - {input: [0, 80], output: [1, 0]}
        kernel: thin_plate_spline  # any scipy RBFInterpolator kernel
        epsilon: 1.0               # shape parameter (kernels that need one)
        clip: [0, 1]               # optional output range

The cone reader writes `<name>.angle` (degrees between the axis and the
target, from atan2, so exact near 0 and 180) and `<name>.weight`
= falloff(1 - angle / cone angle), 0 outside the cone. The RBF driver
interpolates the example poses with scipy.interpolate.RBFInterpolator
(refitted lazily from the stored poses when a program is loaded) and
*replaces* its outputs, like a driven key.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.nodes.registry import NodeKind
from rigc.ops.pose_readers import ConeReaderOp, RbfOp, interpolator
from rigc.spec.base import AttrAddress, Identifier, StrictModel, Vec2, Vec3
from rigc import slots

KERNELS = ("linear", "thin_plate_spline", "cubic", "quintic", "multiquadric",
           "inverse_multiquadric", "inverse_quadratic", "gaussian")


class ConeSpec(StrictModel):
    type: Literal["cone"]
    name: Identifier
    node: Identifier
    axis: Literal["x", "y", "z"] = "x"
    space: Identifier | None = None
    target: Vec3 | None = None
    angle: float = Field(gt=0, le=180)
    falloff: Literal["linear", "smooth"] = "smooth"


class RbfPose(StrictModel):
    input: list[float] = Field(min_length=1)
    output: list[float] = Field(min_length=1)


class RbfSpec(StrictModel):
    type: Literal["rbf"]
    name: Identifier
    inputs: list[AttrAddress] = Field(min_length=1)
    outputs: list[AttrAddress] = Field(min_length=1)
    poses: list[RbfPose] = Field(min_length=1)
    kernel: Literal[KERNELS] = "thin_plate_spline"  # type: ignore[valid-type]
    epsilon: float = Field(1.0, gt=0)
    smoothing: float = Field(0.0, ge=0)
    clip: Vec2 | None = None

    @model_validator(mode="after")
    def _sizes(self):
        for i, p in enumerate(self.poses):
            if len(p.input) != len(self.inputs) or len(p.output) != len(self.outputs):
                raise ValueError(f"pose {i} has {len(p.input)} inputs and {len(p.output)} "
                                 f"outputs; the driver has {len(self.inputs)} and "
                                 f"{len(self.outputs)}")
        if self.clip is not None and self.clip[0] > self.clip[1]:
            raise ValueError("clip must be [low, high]")
        return self


# -- cone ------------------------------------------------------------------------

def declare_cone(item: ConeSpec, b: Builder) -> None:
    b.add_node(NodeInfo(name=item.name, kind="coneReader", mark=b.mark(item, "name"),
                        attrs={"angle": AttrDef(default=0.0), "weight": AttrDef(default=0.0)}))


def drive_cone(item: ConeSpec, b: Builder) -> None:
    for a in ("angle", "weight"):
        b.drive(slots.attribute(item.name, a), f"cone reader {item.name}", b.mark(item, "name"), blends=False)


def lower_cone(item: ConeSpec, b: Builder) -> None:
    node = b.node(item.node, b.mark(item, "node"), transform=True)
    space = item.space if item.space is not None else node.parent
    if space is not None:
        b.node(space, b.mark(item, "space" if item.space else "node"), transform=True,
               what="space")
    axis = "xyz".index(item.axis)
    if item.target is None:
        rest = b.rest_world[item.node][:3, axis]
        target = rest if space is None else np.linalg.solve(b.rest_world[space][:3, :3], rest)
    else:
        target = np.array(item.target, dtype=np.float64)
    norm = np.linalg.norm(target)
    if not norm > 1e-12:
        raise SpecError("the cone's target direction is zero", b.mark(item, "target"))
    b.emit(ConeReaderOp(label=f"cone reader {item.name}",
                        inputs=(b.world(item.node),) + ((b.world(space),) if space else ()),
                        outputs=(slots.attribute(item.name, "angle"), slots.attribute(item.name, "weight")),
                        origin=b.origin(b.mark(item, "name")), axis=axis, target=target / norm,
                        cone=float(item.angle), smooth=item.falloff == "smooth"))


# -- rbf -------------------------------------------------------------------------

def _outputs(item: RbfSpec, b: Builder) -> list[str]:
    return [b.attr_address(a, b.mark(item, "outputs", i)) for i, a in enumerate(item.outputs)]


def drive_rbf(item: RbfSpec, b: Builder) -> None:
    for i, slot in enumerate(_outputs(item, b)):
        b.drive(slot, f"the RBF driver {item.name}", b.mark(item, "outputs", i), blends=False)


def lower_rbf(item: RbfSpec, b: Builder) -> None:
    inputs = [b.attr_address(a, b.mark(item, "inputs", i)) for i, a in enumerate(item.inputs)]
    centres = np.array([p.input for p in item.poses], dtype=np.float64)
    values = np.array([p.output for p in item.poses], dtype=np.float64)
    _, first, counts = np.unique(centres, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        k = int(np.sort(first[counts > 1])[0])
        raise SpecError("two poses have the same inputs", b.mark(item, "poses", k))
    try:
        interpolator(centres, values, item.kernel, item.epsilon, item.smoothing)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise SpecError(f"RBF driver '{item.name}' cannot interpolate its poses: {exc}",
                        b.mark(item, "poses")) from None
    b.emit(RbfOp(label=f"RBF driver {item.name}", inputs=tuple(inputs),
                 outputs=tuple(_outputs(item, b)), origin=b.origin(b.mark(item, "name")),
                 centres=centres, values=values, kernel=item.kernel, epsilon=item.epsilon,
                 smoothing=item.smoothing, clip=list(item.clip) if item.clip else None))


def declare_rbf(item: RbfSpec, b: Builder) -> None:
    b.add_node(NodeInfo(name=item.name, kind="rbfDriver", mark=b.mark(item, "name"), attrs={}))


KINDS = [
    NodeKind(section="poseReaders", model=ConeSpec, type="cone", declare=declare_cone,
         drive=drive_cone, lower=lower_cone),
    NodeKind(section="poseReaders", model=RbfSpec, type="rbf", declare=declare_rbf, drive=drive_rbf,
         lower=lower_rbf),
]
