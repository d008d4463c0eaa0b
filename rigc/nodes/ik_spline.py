"""Spline IK handles (`ik:` items with `type: spline`): a joint chain follows a B-spline.

    ik:
      - type: spline
        name: shoulder_ik
        startJoint: sh_1
        endJoint: sh_12
        curve:
          through: chain            # or [node, ...]: interpolate their rest positions
          # points: [[x, y, z], ...]  rest control points instead (clamped uniform knots)
          # cvs: [loc_1, loc_2, ...]  or live control points: these nodes' world positions
          skin: {influences: [clav, arm], weights: auto}   # the curve's CVs are skinned
          degree: 3

The curve: `through` fits an interpolating B-spline (rigc.kernels.bspline:
chord-length parameters, averaged knots) through the rest positions, so at
rest the curve passes through the chain and the chain keeps its rest pose.
Its control points stay put unless `skin` binds them to joints (linear
blend skinning from the rest pose; weights `auto` | {auto, power} |
{along: [...]} | {joint: w or [[cv, w], ...]}, as for skin clusters, on the
CVs). `cvs` makes each control point follow a node instead.

Each evaluation places joint 0 at the curve start and each next joint at the
first point further along the curve whose straight distance (chord) to the
previous joint is its bone length (Maya's ikSplineSolver); found on dense
samples, then refined on the exact curve by safeguarded Newton, so joints
lie on the curve and chords equal bone lengths to ~1e-12. With `stretch`
(attribute 0/1) every bone is scaled by one factor per frame, found so the
end joint lands on the curve's end (it starts from arc length / chain length).
When the curve is shorter than the chain (without stretch), the rest
of the chain runs straight on along the curve's end tangent (the chord
direction, or the FK end bone, for a degenerate curve).

Rotations: each joint turns by the smallest rotation taking its FK bone onto
its new bone (half a turn about its Z or Y axis if exactly reversed), then
rolls about the new bone by `roll + twist * i / (N - 2)` degrees (i = 0 the
start, N - 2 the last joint with a bone; a one-bone chain gets roll +
twist), in the sense of the joint's X axis: for a chain whose X axes point
back along its bones the roll turns the other way, as Maya's does. The
handle's own position is not used. ikBlend and the write-back:
rigc.nodes.ik_chain.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rigc.compile.builder import AttrDef, Builder
from rigc.errors import SpecError
from rigc.kernels import weights as wk
from rigc.kernels.bspline import averaged_knots, chord_params, interpolation_matrix
from rigc.nodes.ik_chain import (HandleSpec, chain_fields, claim_chain, declare_handle,
                                 place_handle, resolve_chain)
from rigc.nodes.registry import NodeKind
from rigc.nodes.skin_cluster import AutoWeights, ChainWeights, InlineWeights
from rigc.ops.ik_spline import SplineIkOp
from rigc.spec.base import Identifier, NamePattern, StrictModel, Vec3
from rigc import slots


class CurveSkin(StrictModel):
    influences: list[NamePattern] = Field(min_length=1)  # names or wildcards
    weights: Literal["auto"] | AutoWeights | ChainWeights | InlineWeights = "auto"
    maxInfluences: int = Field(4, ge=1, le=16)


class SplineCurveSpec(StrictModel):
    through: Literal["chain"] | list[Identifier] | None = None
    points: list[Vec3] | None = None
    cvs: list[Identifier] | None = None
    skin: CurveSkin | None = None
    degree: int = Field(3, ge=1, le=7)

    @model_validator(mode="after")
    def _one_source(self):
        given = [k for k in ("through", "points", "cvs") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("a curve needs exactly one of 'through', 'points', 'cvs'"
                             + (f" (got {', '.join(given)})" if given else ""))
        if self.cvs is not None and self.skin is not None:
            raise ValueError("'cvs' follow their nodes; 'skin' is for 'through' or 'points'")
        for k in ("through", "points", "cvs"):
            value = getattr(self, k)
            if isinstance(value, list) and len(value) < 2:
                raise ValueError(f"'{k}' needs at least 2 entries")
        return self


class SplineSpec(HandleSpec):
    type: Literal["spline"]
    curve: SplineCurveSpec
    roll: float = 0.0  # degrees


# -- build -----------------------------------------------------------------------

def declare(item: SplineSpec, b: Builder) -> None:
    declare_handle(item, b, {"roll": AttrDef(default=item.roll)}, {"rol": "roll"})


def drive(item: SplineSpec, b: Builder) -> None:
    chain = resolve_chain(item, b)
    place_handle(item, b, chain)
    claim_chain(b, chain, f"spline IK handle {item.name}", b.mark(item, "name"),
                move_start=True)
    b.state[f"ik:{item.name}"] = chain


def _nodes(b: Builder, item: SplineSpec, path: tuple, names: list[str], what: str) -> list[str]:
    """The nodes named (wildcards expanded), each checked to be a transform."""
    found = b.expand_names(names, lambda i: b.mark(item, "curve", *path, i), what)
    for name, mark in found:
        b.node(name, mark, transform=True, what=what)
    return [name for name, _ in found]


def _rest_curve(item: SplineSpec, b: Builder, chain: list[str]):
    """(knots, degree, rest control points (C,3))."""
    curve = item.curve
    if curve.points is not None or curve.cvs is not None:
        if curve.points is not None:
            ctrl = np.array(curve.points, dtype=np.float64)
        else:
            ctrl = np.array([b.rest_world[n][:3, 3] for n in
                             _nodes(b, item, ("cvs",), curve.cvs, "curve CV node")])
        degree = min(curve.degree, len(ctrl) - 1)
        inner = np.linspace(0.0, 1.0, len(ctrl) - degree + 1)[1:-1]
        knots = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
        return knots, degree, ctrl
    names = chain if curve.through == "chain" else \
        _nodes(b, item, ("through",), curve.through, "curve point node")
    rest = np.array([b.rest_world[n][:3, 3] for n in names])
    try:
        params = chord_params(rest)
    except ValueError:
        raise SpecError("the curve's 'through' nodes include two consecutive ones at the same "
                        "rest position", b.mark(item, "curve", "through")) from None
    degree = min(curve.degree, len(rest) - 1)
    return averaged_knots(params, degree), degree, interpolation_matrix(params, degree) @ rest


def _skin_weights(item: SplineSpec, b: Builder, ctrl: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Influences and dense (C, J) weights of the curve's control points."""
    skin = item.curve.skin
    mark = b.mark(item, "curve", "skin", "weights")
    infl = _nodes(b, item, ("skin", "influences"), skin.influences, "curve influence")
    if len(set(infl)) != len(infl):
        raise SpecError("a curve influence is listed twice", b.mark(item, "curve", "skin"))
    w = skin.weights
    if w == "auto" or isinstance(w, AutoWeights):
        power = w.power if isinstance(w, AutoWeights) else 4.0
        dense = wk.auto_weights(ctrl, [_segment(b, n) for n in infl], power)
    elif isinstance(w, ChainWeights):
        missing = [n for n in w.along if n not in infl]
        if missing:
            raise SpecError(f"chain joint '{missing[0]}' is not a curve influence", mark)
        chain = np.array([b.rest_world[n][:3, 3] for n in w.along])
        if np.any(np.linalg.norm(np.diff(chain, axis=0), axis=1) == 0):
            raise SpecError("two consecutive chain joints are at the same place", mark)
        dense = wk.chain_weights_columns(ctrl, chain, [infl.index(n) for n in w.along],
                                         len(infl))
    else:
        dense = np.zeros((len(ctrl), len(infl)))
        for name, value in w.items():
            if name not in infl:
                raise SpecError(f"weights name '{name}', which is not a curve influence", mark)
            if isinstance(value, float | int):
                dense[:, infl.index(name)] = value
                continue
            for cv, weight in value:
                if not 0 <= cv < len(ctrl):
                    raise SpecError(f"control point {cv} is out of range: the curve has "
                                    f"{len(ctrl)}", mark)
                dense[cv, infl.index(name)] = weight
        if not np.isfinite(dense).all() or (dense < 0).any():
            raise SpecError("curve weights must be finite and not negative", mark)
    index, weight = wk.top_k(dense, skin.maxInfluences)
    if np.any(weight.sum(axis=1) <= 0):
        raise SpecError(f"{int((weight.sum(axis=1) <= 0).sum())} of {len(ctrl)} curve control "
                        "points have no weight", mark)
    out = np.zeros_like(dense)
    np.put_along_axis(out, index, weight, axis=1)
    return infl, out


def _segment(b: Builder, joint: str) -> tuple[np.ndarray, np.ndarray]:
    """An influence's bone: from it to its first child (a point for a leaf)."""
    start = b.rest_world[joint][:3, 3]
    for n in b.nodes.values():
        if n.parent == joint and n.is_transform:
            return start, b.rest_world[n.name][:3, 3]
    return start, start


def lower(item: SplineSpec, b: Builder) -> None:
    chain = b.state[f"ik:{item.name}"]
    fields = chain_fields(b, chain, move_start=True)
    inputs = fields.pop("inputs") + [slots.attribute(item.name, a) for a in
                                     ("roll", "twist", "ikBlend", "stretch")]
    knots, degree, ctrl = _rest_curve(item, b, chain)
    curve = dict(knots=knots, degree=int(degree), ctrl_rest=ctrl, mode="static",
                 samples=int(max(64, 16 * (len(ctrl) - degree), 8 * len(chain)) + 1))
    if item.curve.cvs is not None:
        curve["mode"] = "nodes"
        inputs += [b.world(n) for n in item.curve.cvs]
    elif item.curve.skin is not None:
        infl, weights = _skin_weights(item, b, ctrl)
        bind = np.array([b.rest_world[n] for n in infl])
        if np.any(np.abs(np.linalg.det(bind[:, :3, :3])) < 1e-12):
            raise SpecError("a curve influence's rest matrix is singular",
                            b.mark(item, "curve", "skin"))
        curve.update(mode="skin", bind_inverse=np.linalg.inv(bind), weights=weights)
        inputs += [b.world(n) for n in infl]
    b.emit(SplineIkOp(label=f"spline IK {item.name}", inputs=tuple(inputs),
                      outputs=tuple(fields.pop("outputs")),
                      origin=b.origin(b.mark(item, "name")), **fields, **curve))


def mirror(it) -> SplineSpec:
    """A mirrored instance's spline handle: translate as a transform's, curve points
    reflected; roll and twist unchanged (they turn in the sense of each joint's X)."""
    item, m = it.copy, it.mirror
    if not m.is_mirrored(item.name):
        return item
    m.set_twist_rule(item.name, 1.0, 0.0)
    update = {}
    if item.translate is not None:
        update |= vector_update(item, "translate", m.translate(item.name, item.translate))
    if item.curve.points is not None:
        points = [tuple(m.reflect(p) + 0.0) for p in item.curve.points]
        update["curve"] = item.curve.model_copy(update={"points": points})
    return item.model_copy(update=update)


KINDS = [NodeKind(section="ik", model=SplineSpec, type="spline", declare=declare, drive=drive,
              lower=lower, mirror=mirror)]
