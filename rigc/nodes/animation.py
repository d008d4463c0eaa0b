"""Keyframe animation: `animation: {node.attr: {keys: [[frame, value], ...]}}`.

Keys are (frame, value) or (frame, value, tangent); angles in degrees, as
every rotation in a spec. Curves become base values of their attributes.
`tangents: cyclic` is auto tangents whose end keys see across the loop
(`cyclicTangents: true` does that for any tangent rule; see rigc.kernels.curve).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Callable, Literal

from pydantic import BeforeValidator, Field

from rigc.compile.builder import Builder
from rigc.errors import Mark, SpecError
from rigc.kernels.curve import INFINITIES, TANGENTS, build_curve
from rigc.nodes.registry import Section
from rigc.spec.base import AttrAddress, StrictModel, _list_to_tuple

Tangent = Literal[TANGENTS]  # type: ignore[valid-type]
Infinity = Literal[INFINITIES]  # type: ignore[valid-type]
Key = Annotated[tuple[float, float] | tuple[float, float, Tangent], BeforeValidator(_list_to_tuple)]


class CurveSpec(StrictModel):
    keys: list[Key] = Field(min_length=1)
    tangents: Tangent | Literal["cyclic"] = "auto"  # cyclic: auto, ends across the loop
    cyclicTangents: bool = False
    infinity: Infinity | None = None  # shorthand for both pre and post
    preInfinity: Infinity = "constant"
    postInfinity: Infinity = "constant"


def curve_from_spec(c: CurveSpec, mark):
    """Build the kernel curve, relocating its errors to the spec."""
    times = [k[0] for k in c.keys]
    values = [k[1] for k in c.keys]
    rule = "auto" if c.tangents == "cyclic" else c.tangents
    tangents = [k[2] if len(k) == 3 else rule for k in c.keys]
    pre = c.infinity or c.preInfinity
    post = c.infinity or c.postInfinity
    cyclic = c.cyclicTangents or c.tangents == "cyclic"
    try:
        return build_curve(times, values, tangents, pre, post, cyclic)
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


@dataclass
class AnimationLayer:
    """A separate animation (`--anim FILE`) layered onto a rig without editing its spec.

    `curves(b)` runs after the drive phase with the builder (so a BVH or glTF
    clip can be mapped onto the rig's joints) and returns (address, curve,
    mark) triples; each replaces the spec's own curve on that attribute.
    `notes` collects what the mapping wants the user to know.
    """

    source: Path
    curves: Callable[[Builder], list[tuple[str, CurveSpec, Mark]]]
    notes: list[str] = field(default_factory=list)


def apply_layer(layer: AnimationLayer, b: Builder) -> None:
    b.files.append(Path(layer.source).resolve())
    for address, c, mark in layer.curves(b):
        slot = b.attr_address(address, mark)
        if not b.attr_def(slot).animatable:
            raise SpecError(f"'{address}' is not animatable", mark)
        b.animated[slot] = (curve_from_spec(c, mark), mark)


class AnimationFile(StrictModel):
    """rigc's own animation file: `rigc: 1` and an `animation:` section of curves."""

    rigc: Literal[1]
    description: str | None = None
    animation: dict[AttrAddress, CurveSpec]


def yaml_layer(path: str | Path) -> AnimationLayer:
    """An animation YAML file as a layer; errors located in that file."""
    from pydantic import ValidationError

    from rigc.spec.loader import load_yaml_file
    from rigc.spec.schema import located_error

    doc = load_yaml_file(path)
    if not isinstance(doc.data, dict):
        raise SpecError("an animation file is a mapping with 'rigc: 1' and 'animation:'",
                        doc.mark(()))
    try:
        parsed = AnimationFile.model_validate(doc.data)
    except ValidationError as exc:
        raise located_error(exc, doc, AnimationFile) from None
    found = [(a, c, doc.mark(("animation", a), key=True)) for a, c in parsed.animation.items()]
    return AnimationLayer(source=Path(path), curves=lambda b: found)


SECTIONS = [Section(name="animation", annotation=dict[AttrAddress, CurveSpec], default=dict,
                    drive=drive)]
