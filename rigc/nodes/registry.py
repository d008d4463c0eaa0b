"""The one list of node kinds. A new node type is one module plus one entry here.

A *node kind* (NodeKind) is a typed item of a list section (`deformers: [{type:
skinCluster, ...}]`); a *section* is a top-level key with a value of its own shape
(`animation:`, `expressions:`). In rigc "kind" means only this, the kind of a node
(NodeKind here; NodeInfo.kind - joint, locator, ikHandle... - on a declared node); an
op's type is its OPCODE and an attribute's its value_type. Each may implement three
phases, called by the compiler in registry order, items in spec order:

* declare(item, builder) — add nodes and attributes, meshes;
* drive(item, builder)   — claim the attributes it writes;
* lower(item, builder)   — emit ops;
* finalize(item, builder, program) — optional, after scheduling: for data that
  needs the compiled rig itself (e.g. a corrective sculpted in pose space is
  inverted by evaluating the program at its sculpt pose); may update its own
  ops' arrays in place.

And, outside the compile phases, when a mirrored component instance is expanded:

* mirror(it: rigc.spec.mirror.MirrorItem) -> model — the mirrored copy of one item
  (`it.copy`, already renamed) as the kind's typed model, e.g. reflected positions;
  a Section's hook gets and returns its whole (typed) value. rigc.nodes.mirroring
  applies them; a kind or section without one cannot be mirrored (a located error).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable

MODULES = (
    "rigc.nodes.transforms",
    "rigc.nodes.meshes",
    "rigc.nodes.animation",
    "rigc.nodes.skin_cluster",
    "rigc.nodes.expressions",
    "rigc.nodes.driven_keys",
    "rigc.nodes.constraints",
    "rigc.nodes.twist",
    "rigc.nodes.ik",
    "rigc.nodes.ik_spline",
    "rigc.nodes.space_switch",
    "rigc.nodes.jiggle",
    "rigc.nodes.blend_shape",
    "rigc.nodes.corrective",
    "rigc.nodes.beast",
    "rigc.nodes.muscle",
    "rigc.nodes.pose_readers",
    "rigc.nodes.sliding",
    "rigc.nodes.dynamic_curves",
)


@dataclass(frozen=True)
class NodeKind:
    """One node kind: its section, spec model, `type:` value and compile phases."""

    section: str
    model: type
    type: str | None = None  # the `type:` value; None for a single-kind section
    declare: Callable | None = None
    drive: Callable | None = None
    lower: Callable | None = None
    finalize: Callable | None = None
    mirror: Callable | None = None  # (MirrorItem) -> the mirrored copy's model


@dataclass(frozen=True)
class Section:
    name: str
    annotation: Any
    default: Callable[[], Any]
    declare: Callable | None = None
    drive: Callable | None = None
    lower: Callable | None = None
    finalize: Callable | None = None
    mirror: Callable | None = None  # (MirrorItem of the whole section value) -> its mirror


def load() -> tuple[list[NodeKind], list[Section]]:
    kinds: list[NodeKind] = []
    sections: list[Section] = []
    for name in MODULES:
        module = importlib.import_module(name)
        kinds += getattr(module, "KINDS", [])
        sections += getattr(module, "SECTIONS", [])
    return kinds, sections
