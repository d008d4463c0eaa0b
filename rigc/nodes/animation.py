"""Keyframe animation: `animation: {node.attr: {keys: [[frame, value], ...]}}`.

Keys are (frame, value) or (frame, value, tangent); angles in degrees, as
every rotation in a spec. Curves become base values of their attributes.
`tangents: cyclic` is auto tangents whose end keys see across the loop
(`cyclicTangents: true` does that for any tangent rule; see rigc.kernels.curve).

A curve's keys may instead live in a curve file beside the spec
(`{file: walk.anim.npz, curve: hip.rotateX}`, rigc.io.curve_file), which is how
long imported clips stay under the spec size limit; the entry keeps the curve's
rules (tangents, infinity), so both forms build the same curve.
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


class CurveRules(StrictModel):
    """How a curve runs through its keys and beyond them (inline or from a file)."""

    tangents: Tangent | Literal["cyclic"] = "auto"  # cyclic: auto, ends across the loop
    cyclicTangents: bool = False
    infinity: Infinity | None = None  # shorthand for both pre and post
    preInfinity: Infinity = "constant"
    postInfinity: Infinity = "constant"


class CurveSpec(CurveRules):
    """A curve with its keys in the spec: `keys: [[frame, value(, tangent)], ...]`."""

    keys: list[Key] = Field(min_length=1)


class CurveFileSpec(CurveRules):
    """A curve whose keys are the (K, 2) array `curve` of the curve file `file`
    (relative to the spec, inside its folder; see rigc.io.curve_file)."""

    file: str
    curve: str


def curve_from_spec(c: CurveRules, mark, keys=None):
    """Build the kernel curve, relocating its errors to the spec; `keys` is the
    (K, 2) array of a CurveFileSpec's keys (a CurveSpec carries its own)."""
    rule = "auto" if c.tangents == "cyclic" else c.tangents
    if keys is None:
        times = [k[0] for k in c.keys]
        values = [k[1] for k in c.keys]
        tangents = [k[2] if len(k) == 3 else rule for k in c.keys]
    else:
        times, values, tangents = keys[:, 0], keys[:, 1], rule
    pre = c.infinity or c.preInfinity
    post = c.infinity or c.postInfinity
    cyclic = c.cyclicTangents or c.tangents == "cyclic"
    try:
        return build_curve(times, values, tangents, pre, post, cyclic)
    except SpecError as exc:
        raise SpecError(exc.message, mark) from None


def drive(curves: dict[str, CurveSpec | CurveFileSpec], b: Builder) -> None:
    from_files = _file_keys(curves, b)
    for address, c in curves.items():
        path = ("animation", address)
        slot = b.attr_address(address, b.doc.mark(path, key=True))
        if not b.attr_def(slot).animatable:
            raise SpecError(f"'{address}' is not animatable", b.doc.mark(path, key=True))
        if isinstance(c, CurveFileSpec):
            mark = b.doc.mark(path + ("curve",))
            try:
                curve = curve_from_spec(c, mark, from_files[address])
            except SpecError as exc:
                raise SpecError(f"curve '{c.curve}' in '{c.file}': {exc.message}", mark) from None
        else:
            curve = curve_from_spec(c, b.doc.mark(path + ("keys",)))
        b.animated[slot] = (curve, b.doc.mark(path, key=True))


def _file_keys(curves: dict[str, CurveSpec | CurveFileSpec], b: Builder) -> dict:
    """{address: (K, 2) keys} of the file curves, each curve file opened once (and
    counted in the spec hash through b.resolve_file)."""
    from rigc.io.curve_file import read_curves

    by_file: dict[str, dict[str, str]] = {}
    for address, c in curves.items():
        if isinstance(c, CurveFileSpec):
            by_file.setdefault(c.file, {})[address] = c.curve
    out = {}
    for name, entries in by_file.items():
        first = next(iter(entries))
        file_mark = b.doc.mark(("animation", first, "file"))
        wanted = {curve: b.doc.mark(("animation", address, "curve"))
                  for address, curve in entries.items()}
        keys = read_curves(b.resolve_file(name, file_mark), name, wanted, file_mark)
        out.update({address: keys[curve] for address, curve in entries.items()})
    return out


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


def mirror(it) -> dict:
    """A mirrored instance's animation: each curve's values mirror by the attribute's rule
    (rigc.spec.mirror.InstanceMirror.attr_rule: translate negated under a mirrored parent,
    the mirrored root channels, IK twist); a curve file's keys are taken as they are."""
    out = {}
    for address, curve in it.copy.items():
        s, o = it.mirror.attr_rule(address, it.mark(address, key=True))
        if isinstance(curve, CurveSpec) and (s, o) != (1.0, 0.0):
            curve = curve.model_copy(update={"keys": [(k[0], s * k[1] + o, *k[2:])
                                                      for k in curve.keys]})
        out[address] = curve
    return out


SECTIONS = [Section(name="animation", annotation=dict[AttrAddress, CurveSpec | CurveFileSpec],
                    default=dict,
                    drive=drive, mirror=mirror)]
