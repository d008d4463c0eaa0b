"""Set-driven keys: driver attribute -> keyed curve -> driven attribute.

One item per driven attribute; its `curves` (each with its own driver) are
summed, as Maya's blendWeighted node does — the sum is explicit in the
spec, and a second item on the same attribute is a two-driver error.

    drivenKeys:
      - driven: bicep_corrective.weight
        curves:
          - {driver: elbow.rotateY, keys: [[0, 0], [-90, 1]], tangents: linear}
"""

from __future__ import annotations

from pydantic import Field

from rigc.compile.builder import Builder
from rigc.kernels.curve import curve_to_arrays
from rigc.nodes.animation import CurveSpec, curve_from_spec, mirror_key
from rigc.nodes.registry import NodeKind
from rigc.ops.driven_keys import DrivenKeysOp
from rigc.spec.base import AttrAddress, StrictModel


class DrivenCurve(CurveSpec):
    """A curve keyed on the driver's value: keys are [driverValue, drivenValue], any order."""

    driver: AttrAddress


class DrivenKeysSpec(StrictModel):
    driven: AttrAddress
    curves: list[DrivenCurve] = Field(min_length=1)


def drive(item: DrivenKeysSpec, b: Builder) -> None:
    slot = b.attr_address(item.driven, b.mark(item, "driven"))
    b.drive(slot, f"the driven keys at line {b.mark(item).line}", b.mark(item, "driven"),
            blends=False)


def lower(item: DrivenKeysSpec, b: Builder) -> None:
    slot = b.attr_address(item.driven, b.mark(item, "driven"))
    drivers, curves = [], []
    for i, c in enumerate(item.curves):
        drivers.append(b.attr_address(c.driver, b.mark(item, "curves", i, "driver")))
        # keys are sorted by driver value (riggers key the rest pose first, then the pose)
        ordered = c.model_copy(update={"keys": sorted(c.keys, key=lambda k: k[0])})
        curves.append(curve_to_arrays(curve_from_spec(ordered, b.mark(item, "curves", i, "keys"))))
    b.emit(DrivenKeysOp(label=f"driven keys on {item.driven}", inputs=tuple(drivers),
                        outputs=(slot,), origin=b.origin(b.mark(item)), curves=curves))


def mirror(it) -> DrivenKeysSpec:
    """A mirrored instance's driven keys: driver values mirror by the driver attribute's
    rule, driven values by the driven one's (rigc.spec.mirror.InstanceMirror.attr_rule)."""
    sy, oy = it.mirror.attr_rule(it.copy.driven, it.mark("driven"))
    curves = []
    for i, curve in enumerate(it.copy.curves):
        sx, ox = it.mirror.attr_rule(curve.driver, it.mark("curves", i, "driver"))
        keys = [mirror_key(k, sx, ox, sy, oy) for k in curve.keys]
        curves.append(curve.model_copy(update={"keys": keys}))
    return it.copy.model_copy(update={"curves": curves})


KINDS = [NodeKind(section="drivenKeys", model=DrivenKeysSpec, drive=drive, lower=lower,
                  mirror=mirror)]
