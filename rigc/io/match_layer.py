"""The animation layer `rigc match` writes: the rig's curves with the matching keys set.

A layer given with `--anim` replaces the spec's curve on every attribute it names
(rigc.nodes.animation.apply_layer). So a match layer holds, for every attribute it
keys, the whole curve the rig had there (the `--anim` file's if it names the
attribute, else the spec's, else none: the attribute's static value), with keys set
at the matched frames, and it carries every other curve of the `--anim` file
unchanged: applied in place of that file, it changes the rig only through the new
keys. Setting a key is what an animator's "set key" does: a key already at that frame
(within 1e-9) gets the new value, others are inserted in frame order, and the curve's
tangent rules and infinities are kept, so the curve still passes through all its old
keys. The spec's curves that get no key stay out of the layer (the spec has them).

Curves are plain data in the layer's YAML shape: {address: {"keys": [[frame, value
(, tangent)], ...], <rules>}}, addresses canonical (`node.longAttribute`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from rigc import slots
from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_write_text

SAME_FRAME = 1e-9  # keys closer than this (frames) are one key


def canonical(program, address: str, mark: Mark) -> str:
    """`node.attr` with the attribute's long name, checked to exist in `program`."""
    node, _, attr = address.partition(".")
    slot = slots.attribute(node, program.aliases.get(attr, attr))
    if slot not in program.attributes:
        raise SpecError(f"unknown attribute '{address}'", mark)
    return slot


def rig_curves(spec: str | Path, program,
               anim: str | Path | None) -> tuple[dict, set[str], set[str]]:
    """({address: curve} of the spec's animation, replaced by the `--anim` file's curves,
    the addresses the `--anim` file names, the nodes whose rotation is a quaternion curve).
    Curves from curve files come back inline; quaternion curves stay the spec's (a layer
    holds Euler curves only)."""
    from rigc.compile.spec_model import validate
    from rigc.nodes.animation import QuatCurveFileSpec, QuatCurveSpec
    from rigc.spec.components import expand_document
    from rigc.spec.loader import load_yaml_file

    spec = Path(spec)
    doc = expand_document(load_yaml_file(spec), spec)
    parsed = validate(doc)
    curves, quaternion = {}, set()
    for address, c in parsed.animation.items():
        if isinstance(c, QuatCurveSpec | QuatCurveFileSpec):
            quaternion.add(address.partition(".")[0])
            continue
        mark = doc.mark(("animation", address), key=True)
        curves[canonical(program, address, mark)] = _plain(c, spec.parent, mark)
    layered: set[str] = set()
    if anim is not None:
        curves_in, turned = _anim_curves(program, anim)
        curves.update(curves_in)
        layered = set(curves_in)
        quaternion |= turned
    return curves, layered, quaternion


def refuse_quaternion_keys(keyed: list[str], quaternion: set[str], mark: Mark) -> None:
    """A located error if a key would go on a rotate channel of a node whose rotation is
    one quaternion curve (its channels have no curves of their own)."""
    for address in keyed:
        slot = slots.Slot.parse(address)
        if slot.node in quaternion and slot.attribute.startswith("rotate"):
            raise SpecError(f"'{slot.node}' is animated by a quaternion rotation curve "
                            "(rotateInterpolation: quaternion); rigc match keys Euler rotate "
                            f"channels, so it cannot key '{address}'", mark)


def _anim_curves(program, anim: str | Path) -> tuple[dict, set[str]]:
    """The curves of an animation YAML file (the only --anim format a layer can carry),
    and the nodes whose `node.rotate` quaternion curve it holds (carried as they are)."""
    from rigc.nodes.animation import QuatCurveSpec, yaml_layer

    if Path(anim).suffix.lower() not in (".yaml", ".yml"):
        raise SpecError(f"rigc match carries an --anim layer into the one it writes, so it "
                        f"must be an animation YAML file, not '{anim}' (import a clip with "
                        "`rigc import` first)", Mark("--anim"))
    curves, turned = {}, set()
    for address, c, mark in yaml_layer(anim).curves(None):
        if isinstance(c, QuatCurveSpec):
            turned.add(address.partition(".")[0])
            curves[address] = _plain(c, None, mark)
        else:
            curves[canonical(program, address, mark)] = _plain(c, None, mark)
    return curves, turned


def _plain(c, folder: Path | None, mark: Mark) -> dict:
    """A CurveSpec / CurveFileSpec as the layer's plain data (keys inline)."""
    out = c.model_dump(exclude_defaults=True, exclude={"keys", "file", "curve"})
    if getattr(c, "file", None) is None:
        out["keys"] = [_lists(k) for k in c.keys]
    else:
        from rigc.io.curve_file import read_curves

        keys = read_curves(folder / c.file, c.file, {c.curve: mark}, mark)[c.curve]
        out["keys"] = [[float(t), float(v)] for t, v in keys]
    return out


def _lists(value):
    """Tuples (a key, a quaternion in a key) as lists, for the YAML writer."""
    return [_lists(v) for v in value] if isinstance(value, tuple | list) else value


def set_keys(curves: dict, address: str, frames: np.ndarray, values: np.ndarray,
             tangent: str | None = None) -> None:
    """Key `address` at `frames` (K,) with `values` (K,), in place (a new curve, with
    auto tangents, if it had none); `tangent` gives the new keys a tangent of their own."""
    curve = curves.setdefault(address, {"keys": []})
    keys = curve["keys"]
    for f, v in zip(np.asarray(frames, float).tolist(), np.asarray(values, float).tolist()):
        key = [f, v] if tangent is None else [f, v, tangent]
        times = [k[0] for k in keys]
        i = int(np.searchsorted(times, f - SAME_FRAME))
        if i < len(keys) and abs(keys[i][0] - f) <= SAME_FRAME:
            old = keys[i]
            keys[i] = [old[0], v] + (old[2:] if tangent is None else [tangent])
        else:
            keys.insert(i, key)


def write_layer(path: str | Path, curves: dict, description: str) -> None:
    """Write the layer as rigc's animation YAML (floats as Python reprs: they read back
    bit for bit)."""
    for address, c in curves.items():
        numbers = [x for k in c["keys"] for x in np.ravel(np.array(k[:2], dtype=object))
                   if not isinstance(x, str)]
        if not all(np.isfinite(np.asarray(x, dtype=float)).all() for x in numbers):
            raise SpecError(f"a key of '{address}' is not finite", Mark("-o"))
    data = {"rigc": 1, "description": description, "animation": curves}
    atomic_write_text(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None,
                                           width=100))
