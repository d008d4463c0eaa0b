"""Keyframe animation: `animation: {node.attr: {keys: [[frame, value], ...]}}`.

Keys are (frame, value) or (frame, value, tangent); angles in degrees, as
every rotation in a spec. Curves become base values of their attributes.
`tangents: cyclic` is auto tangents whose end keys see across the loop
(`cyclicTangents: true` does that for any tangent rule; see rigc.kernels.curve).

A curve's keys may instead live in a curve file beside the spec
(`{file: walk.anim.npz, curve: hip.rotateX}`, rigc.io.curve_file), which is how
long imported clips stay under the spec size limit; the entry keeps the curve's
rules (tangents, infinity), so both forms build the same curve.

A node with `rotateInterpolation: quaternion` has its rotation animated as one
quaternion curve on `node.rotate` (rigc.kernels.quat_curve): keys
`[frame, [x, y, z, w]]` or `[frame, [rx, ry, rz]]` (degrees in the node's
rotateOrder), `interpolation: linear | step | cubicSpline` (cubicSpline keys add
`[in tangent], [out tangent]` in quaternion components per frame). The curve is the
rotation's base value, as Euler curves are their channels': constraints and IK that
take the whole rotation blend with it; a driver or curve on one of its rotate
channels alone is a compile error naming both (check_rotation_writers).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Callable, Literal

import numpy as np
from pydantic import BeforeValidator, Discriminator, Field, Tag

from rigc import slots
from rigc.compile.builder import Builder
from rigc.errors import Mark, SpecError
from rigc.kernels.curve import INFINITIES, TANGENTS, build_curve, with_slopes
from rigc.kernels.quat_curve import (INTERPOLATIONS, QUAT_INFINITIES, build_quat_curve,
                                     quat_curve_to_arrays)
from rigc.kernels.rotation import euler_to_matrix, quat_from_matrix
from rigc.nodes.registry import Section
from rigc.nodes.transforms import QUATERNION_NODES
from rigc.ops.quaternion_curves import QuaternionCurvesOp
from rigc.spec.base import CHANNELS, AttrAddress, StrictModel, Vec3, _list_to_tuple

Tangent = Literal[TANGENTS]  # type: ignore[valid-type]
Infinity = Literal[INFINITIES]  # type: ignore[valid-type]
# [frame, value], [frame, value, tangent rule] or [frame, value, in slope, out slope]
# (slopes in value per frame: a key whose tangents a file states, e.g. glTF CUBICSPLINE)
Key = Annotated[tuple[float, float] | tuple[float, float, Tangent]
                | tuple[float, float, float, float], BeforeValidator(_list_to_tuple)]


class CurveRules(StrictModel):
    """How a curve runs through its keys and beyond them (inline or from a file)."""

    tangents: Tangent | Literal["cyclic"] = "auto"  # cyclic: auto, ends across the loop
    cyclicTangents: bool = False
    infinity: Infinity | None = None  # shorthand for both pre and post
    preInfinity: Infinity = "constant"
    postInfinity: Infinity = "constant"


class CurveSpec(CurveRules):
    """A curve with its keys in the spec: `keys: [[frame, value(, tangent)], ...]`; a key
    `[frame, value, inSlope, outSlope]` gives its own slopes (value per frame)."""

    keys: list[Key] = Field(min_length=1)


class CurveFileSpec(CurveRules):
    """A curve whose keys are the (K, 2) array `curve` of the curve file `file`
    (relative to the spec, inside its folder; see rigc.io.curve_file), or (K, 4) with
    each key's in and out slope."""

    file: str
    curve: str


Vec4 = Annotated[tuple[float, float, float, float], BeforeValidator(_list_to_tuple)]
QuatKey = Annotated[tuple[float, Vec4 | Vec3] | tuple[float, Vec4, Vec4, Vec4],
                    BeforeValidator(_list_to_tuple)]
QuatInfinity = Literal[QUAT_INFINITIES]  # type: ignore[valid-type]


class QuatCurveRules(StrictModel):
    """How a quaternion rotation curve runs through its keys and beyond them."""

    interpolation: Literal[INTERPOLATIONS] = "linear"  # type: ignore[valid-type]
    infinity: QuatInfinity | None = None  # shorthand for both pre and post
    preInfinity: QuatInfinity = "constant"
    postInfinity: QuatInfinity = "constant"


class QuatCurveSpec(QuatCurveRules):
    """`node.rotate` of a node with rotateInterpolation: quaternion, keys in the spec:
    [frame, [x, y, z, w]] or [frame, [rx, ry, rz]] (degrees in the node's rotateOrder);
    cubicSpline: [frame, [x, y, z, w], [in tangent], [out tangent]] (per frame)."""

    keys: list[QuatKey] = Field(min_length=1)


class QuatCurveFileSpec(QuatCurveRules):
    """A quaternion curve whose keys are the array `curve` of the curve file `file`:
    (K, 5) rows [frame, x, y, z, w], (K, 4) [frame, rx, ry, rz] in degrees, or for
    cubicSpline (K, 13) [frame, x, y, z, w, 4 in-tangent, 4 out-tangent components]."""

    file: str
    quaternionCurve: str


QUAT_COLUMNS = (5, 4, 13)  # the row widths a quaternion curve file array may have


def curve_from_spec(c: CurveRules, mark, keys=None):
    """Build the kernel curve, relocating its errors to the spec; `keys` is the
    (K, 2) array of a CurveFileSpec's keys (a CurveSpec carries its own)."""
    rule = "auto" if c.tangents == "cyclic" else c.tangents
    if keys is None:
        times = [k[0] for k in c.keys]
        values = [k[1] for k in c.keys]
        tangents = [k[2] if len(k) == 3 else rule for k in c.keys]
        sloped = [i for i, k in enumerate(c.keys) if len(k) == 4]
        slopes = [[c.keys[i][2] for i in sloped], [c.keys[i][3] for i in sloped]]
    else:
        times, values, tangents = keys[:, 0], keys[:, 1], rule
        sloped = list(range(len(keys))) if keys.shape[1] == 4 else []
        slopes = [keys[:, 2], keys[:, 3]] if sloped else [[], []]
    pre = c.infinity or c.preInfinity
    post = c.infinity or c.postInfinity
    cyclic = c.cyclicTangents or c.tangents == "cyclic"
    try:
        curve = build_curve(times, values, tangents, pre, post, cyclic)
        return with_slopes(curve, sloped, *slopes) if sloped else curve
    except SpecError as exc:
        raise SpecError(exc.message, mark) from None


def quat_curve_from_spec(c: QuatCurveRules, node: str, b: Builder, mark, keys=None):
    """The kernel quaternion curve of `node.rotate`; `keys` is a QuatCurveFileSpec's array
    (see its docstring), a QuatCurveSpec carries its own. Errors relocated to `mark`."""
    order = b.nodes[node].rotate_order
    cubic = c.interpolation == "cubicSpline"
    if keys is None:
        rows = c.keys
        times = [k[0] for k in rows]
        if {len(k) for k in rows} != {4 if cubic else 2}:
            raise SpecError(f"{c.interpolation} keys are [frame, rotation]"
                            + (" with [in tangent], [out tangent] after it" if cubic else
                               " (tangents are for interpolation: cubicSpline)"), mark)
        values = [k[1] for k in rows]
        tangents = (np.array([k[2] for k in rows]), np.array([k[3] for k in rows])) \
            if cubic else (None, None)
    else:
        times = keys[:, 0]
        values = keys[:, 1:4] if keys.shape[1] == 4 else keys[:, 1:5]
        if cubic != (keys.shape[1] == 13):
            raise SpecError(f"a {c.interpolation} curve's file array has rows of "
                            f"{13 if cubic else '4 or 5'} numbers, not {keys.shape[1]}", mark)
        tangents = (keys[:, 5:9], keys[:, 9:13]) if cubic else (None, None)
    euler = np.array([len(v) == 3 for v in values], dtype=bool)
    if cubic and euler.any():
        raise SpecError("cubicSpline keys give the rotation as a quaternion "
                        "[x, y, z, w] (their tangents are quaternion components)", mark)
    quats = np.zeros((len(values), 4))
    if (~euler).any():
        quats[~euler] = [v for v, e in zip(values, euler) if not e]
    if euler.any():
        degrees = np.array([v for v, e in zip(values, euler) if e], dtype=np.float64)
        quats[euler] = quat_from_matrix(euler_to_matrix(np.radians(degrees), order))
    try:
        return build_quat_curve(times, quats, c.interpolation, *tangents,
                                c.infinity or c.preInfinity, c.infinity or c.postInfinity)
    except SpecError as exc:
        raise SpecError(exc.message, mark) from None


def _rotation_node(address: str, b: Builder, mark) -> str:
    """The node whose whole rotation `address` (`node.rotate`) animates, checked."""
    node, _, attr = address.partition(".")
    info = b.node(node, mark)
    if attr != "rotate":
        raise SpecError(f"'{address}' has quaternion keys; a quaternion curve animates a "
                        f"node's whole rotation: write it as '{node}.rotate'", mark)
    if node not in b.state.get(QUATERNION_NODES, {}) or not info.is_transform:
        raise SpecError(f"'{address}' is a quaternion rotation curve, but '{node}' has "
                        "rotateInterpolation: euler; give it rotateInterpolation: quaternion "
                        "(or key rotateX, rotateY and rotateZ as separate curves)", mark)
    return node


ROTATION_CURVES = "rotate:curves"  # b.state key: {node: (QuatCurve, mark)}


def set_rotation_curve(b: Builder, node: str, curve, mark) -> None:
    b.state.setdefault(ROTATION_CURVES, {})[node] = (curve, mark)


def drive(curves: dict, b: Builder) -> None:
    from_files = _file_keys(curves, b)
    for address, c in curves.items():
        path = ("animation", address)
        if isinstance(c, QuatCurveRules):
            key_mark = b.doc.mark(path, key=True)
            node = _rotation_node(address, b, key_mark)
            if isinstance(c, QuatCurveFileSpec):
                mark = b.doc.mark(path + ("quaternionCurve",))
                try:
                    curve = quat_curve_from_spec(c, node, b, mark, from_files[address])
                except SpecError as exc:
                    raise SpecError(f"curve '{c.quaternionCurve}' in '{c.file}': "
                                    f"{exc.message}", mark) from None
            else:
                curve = quat_curve_from_spec(c, node, b, b.doc.mark(path + ("keys",)))
            set_rotation_curve(b, node, curve, key_mark)
            continue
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

    by_file: dict[str, dict[str, tuple[str, str]]] = {}
    for address, c in curves.items():
        if isinstance(c, CurveFileSpec):
            by_file.setdefault(c.file, {})[address] = (c.curve, "curve")
        elif isinstance(c, QuatCurveFileSpec):
            by_file.setdefault(c.file, {})[address] = (c.quaternionCurve, "quaternionCurve")
    out = {}
    for name, entries in by_file.items():
        first = next(iter(entries))
        file_mark = b.doc.mark(("animation", first, "file"))
        wanted = {curve: b.doc.mark(("animation", address, field))
                  for address, (curve, field) in entries.items()}
        widths = {curve: QUAT_COLUMNS if field == "quaternionCurve" else (2, 4)
                  for curve, field in entries.values()}
        keys = read_curves(b.resolve_file(name, file_mark), name, wanted, file_mark, widths)
        out.update({address: keys[curve] for address, (curve, _) in entries.items()})
    return out


def rotation_curve_slots(b: Builder) -> set[str]:
    """The rotate channels whose base values QuaternionCurvesOp writes (not attributeSources)."""
    return {slots.attribute(node, c) for node in b.state.get(ROTATION_CURVES, {})
            for c in CHANNELS["rotate"]}


def rotation_curves_op(b: Builder) -> QuaternionCurvesOp | None:
    """The op writing every quaternion-animated node's rotate channels (their base slots
    when a constraint or IK blends over the rotation); None if the rig has none."""
    curves = b.state.get(ROTATION_CURVES, {})
    if not curves:
        return None
    outputs = tuple(b.base(slots.attribute(node, c)) for node in curves
                    for c in CHANNELS["rotate"])
    count = f"{len(curves)} node" + ("s" if len(curves) != 1 else "")
    return QuaternionCurvesOp(label=f"quaternion rotation curves ({count})",
                              inputs=(), outputs=outputs, origin=(b.doc.file, 1, 1),
                              curves=[quat_curve_to_arrays(c) for c, _ in curves.values()],
                              rotate_orders=[b.nodes[n].rotate_order for n in curves])


def check_rotation_writers(b: Builder) -> None:
    """The one-driver rule for a node whose rotation is one quaternion: its base value is
    its quaternion curve (or its static rotate); a driver may take the whole rotation
    only (one blending driver on all three rotate channels: a constraint, IK) and blends
    with that base value as with Euler curves. A curve, --anim curve or driver on some of
    its channels is an error naming both."""
    curves = b.state.get(ROTATION_CURVES, {})
    for node, where in b.state.get(QUATERNION_NODES, {}).items():
        what = f"'{node}' has rotateInterpolation: quaternion (line {where.line}): its " \
               "rotation is one quaternion"
        chans = [slots.attribute(node, c) for c in CHANNELS["rotate"]]
        for slot in chans:
            if slot in b.animated:
                raise SpecError(f"'{slot}' is animated as a curve of its own, but {what}; "
                                f"animate '{node}.rotate' with quaternion or Euler keys "
                                "instead", b.animated[slot][1])
        drivers = [b.drivers.get(s) for s in chans]
        given = [d for d in drivers if d is not None]
        if not given:
            continue
        first = given[0]
        same = all(d is not None and d.label == first.label and d.mark == first.mark
                   for d in drivers)
        if not same or not first.blends:
            slot = chans[[d is not None for d in drivers].index(True)]
            how = "takes the whole rotation" if same else "writes only some of its channels"
            raise SpecError(f"{first.label} writes '{slot}', but {what}; a driver may only "
                            "blend over the whole rotation (a constraint or IK on all three "
                            f"rotate channels), and this one {how}"
                            + (" replacing the quaternion curve" if same and node in curves
                               else "") + "; or give the node rotateInterpolation: euler",
                            first.mark)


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
        if isinstance(c, QuatCurveSpec):
            node = _rotation_node(address, b, mark)
            set_rotation_curve(b, node, quat_curve_from_spec(c, node, b, mark), mark)
            continue
        slot = b.attr_address(address, mark)
        if not b.attr_def(slot).animatable:
            raise SpecError(f"'{address}' is not animatable", mark)
        b.animated[slot] = (curve_from_spec(c, mark), mark)


class AnimationFile(StrictModel):
    """rigc's own animation file: `rigc: 1` and an `animation:` section of inline curves
    (scalar curves, and quaternion curves on `node.rotate` for nodes of the rig with
    rotateInterpolation: quaternion)."""

    rigc: Literal[1]
    description: str | None = None
    animation: dict[AttrAddress, "InlineEntry"]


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


def refuse_channel_overrides(section, b: Builder, program) -> None:
    """`--set` of one rotate channel of a quaternion node is refused, naming both: the
    channels are read-only views of one rotation (Program.resolve_override words it)."""
    from rigc.evaluate.program import AttributeInfo

    for node, where in b.state.get(QUATERNION_NODES, {}).items():
        label = (f"the rotation of '{node}', one quaternion (rotateInterpolation: quaternion, "
                 f"line {where.line}), whose channels can be read but not set one by one")
        for c in CHANNELS["rotate"]:
            slot = slots.attribute(node, c)
            info = program.attributes[slot]
            program.attributes[slot] = AttributeInfo(None, label, info.minimum, info.maximum)


def _entry_form(value) -> str:
    """Which of the four entry forms an `animation:` entry is (the model's name, which is
    how error locations and key suggestions name a union's branch), so a mistake in one is
    reported against that form alone: a rotation curve has `quaternionCurve:`,
    `interpolation:` or keys whose values are lists."""
    if not isinstance(value, dict):
        return type(value).__name__
    if "quaternionCurve" in value:
        return QuatCurveFileSpec.__name__
    if "file" in value:
        return CurveFileSpec.__name__
    keys = value.get("keys")
    first = keys[0] if isinstance(keys, list) and keys else None
    listed = isinstance(first, list) and len(first) > 1 and isinstance(first[1], list)
    return QuatCurveSpec.__name__ if listed or "interpolation" in value else CurveSpec.__name__


def mirror_key(key: tuple, sx: float, ox: float, sy: float, oy: float) -> tuple:
    """A key [x, y(, tangent | inSlope, outSlope)] with x -> sx·x + ox and y -> sy·y + oy
    (mirroring: s is ±1): stated slopes (dy/dx) scale by sy / sx, a tangent rule stays."""
    x, y, *rest = key
    if len(rest) == 2:
        rest = [r * sy / sx for r in rest]
    return (sx * x + ox, sy * y + oy, *rest)


def mirror(it) -> dict:
    """A mirrored instance's animation: each curve's values mirror by the attribute's rule
    (rigc.spec.mirror.InstanceMirror.attr_rule: translate negated under a mirrored parent,
    the mirrored root channels, IK twist); a curve file's keys are taken as they are. A
    quaternion curve (`node.rotate`) keeps its keys, right for joints, whose rotations
    mirror unchanged; on a mirrored root control it is refused (not mirrored yet)."""
    out = {}
    for address, curve in it.copy.items():
        mark = it.mark(address, key=True)
        if isinstance(curve, (QuatCurveSpec, QuatCurveFileSpec)):
            node = address.split(".")[0]
            if it.mirror.attr_rule(f"{node}.rotateY", mark) != (1.0, 0.0):
                raise SpecError(f"cannot mirror the quaternion rotation curve '{address}' of "
                                "a mirrored root control yet (its mirrored rotation is not the "
                                "same one); animate a child of it instead", mark)
        s, o = it.mirror.attr_rule(address, mark)
        if isinstance(curve, CurveSpec) and (s, o) != (1.0, 0.0):
            curve = curve.model_copy(update={"keys": [mirror_key(k, 1.0, 0.0, s, o)
                                                      for k in curve.keys]})
        out[address] = curve
    return out


def _tagged(*models) -> object:
    """The union of `models`, each tagged by its name, told apart by _entry_form."""
    branches = [Annotated[m, Tag(m.__name__)] for m in models]
    union = branches[0]
    for branch in branches[1:]:
        union = union | branch
    return Annotated[union, Discriminator(_entry_form)]


AnimationEntry = _tagged(CurveSpec, CurveFileSpec, QuatCurveSpec, QuatCurveFileSpec)
InlineEntry = _tagged(CurveSpec, QuatCurveSpec)
AnimationFile.model_rebuild()

SECTIONS = [Section(name="animation", annotation=dict[AttrAddress, AnimationEntry],
                    default=dict,
                    drive=drive, finalize=refuse_channel_overrides, mirror=mirror)]
