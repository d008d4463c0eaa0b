"""Keyframe animation: `animation: {node.attr: {keys: [[frame, value], ...]}}`.

Keys are (frame, value) or (frame, value, tangent); angles in degrees, as
every rotation in a spec. Curves become base values of their attributes.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field

from rigc.compile.builder import Builder
from rigc.errors import SpecError
from rigc.kernels.curve import INFINITIES, TANGENTS, build_curve
from rigc.nodes.registry import Section
from rigc.spec.base import AttrAddress, StrictModel, _list_to_tuple

Tangent = Literal[TANGENTS]  # type: ignore[valid-type]
Infinity = Literal[INFINITIES]  # type: ignore[valid-type]
Key = Annotated[tuple[float, float] | tuple[float, float, Tangent], BeforeValidator(_list_to_tuple)]


class CurveSpec(StrictModel):
    keys: list[Key] = Field(min_length=1)
    tangents: Tangent = "auto"
    infinity: Infinity | None = None  # shorthand for both pre and post
    preInfinity: Infinity = "constant"
    postInfinity: Infinity = "constant"


def curve_from_spec(c: CurveSpec, mark):
    """Build the kernel curve, relocating its errors to the spec."""
    times = [k[0] for k in c.keys]
    values = [k[1] for k in c.keys]
    tangents = [k[2] if len(k) == 3 else c.tangents for k in c.keys]
    pre = c.infinity or c.preInfinity
    post = c.infinity or c.postInfinity
    try:
        return build_curve(times, values, tangents, pre, post)
    except SpecError as exc:
        raise SpecError(exc.message, mark) from None


def drive(curves: dict[str, CurveSpec], b: Builder) -> None:
    for address, c in curves.items():
        path = ("animation", address)
        slot = b.attr_address(address, b.doc.mark(path, key=True))
        if not b.attr_def(slot).animatable:
            raise SpecError(f"'{address}' is not animatable", b.doc.mark(path, key=True))
        b.animated[slot] = (curve_from_spec(c, b.doc.mark(path + ("keys",))),
                            b.doc.mark(path, key=True))


SECTIONS = [Section(name="animation", annotation=dict[AttrAddress, CurveSpec], default=dict,
                    drive=drive)]
