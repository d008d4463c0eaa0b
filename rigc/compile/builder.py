"""The state shared by node lowerings while a spec compiles.

Node kinds (rigc/nodes/*) talk to the compiler only through this object:
they declare nodes and attributes, claim attributes they drive, and emit
ops. The rule for who may write an attribute lives here:

* every attribute has one base value: its static value or its animation
  curve (or a --set override at evaluation time);
* at most one driver: an expression, a driven-key group, a constraint or an
  IK solver. A *replacing* driver (expression, driven key) owns the
  attribute outright, so it may not also be animated; a *blending* driver
  (constraint, IK) reads the base value from `slot@base` and blends with it.
"""

from __future__ import annotations

import difflib
import fnmatch
from dataclasses import dataclass, field
from pathlib import Path

from rigc import slots
from rigc.errors import Mark, SpecError
from rigc.evaluate.ops import Op
from rigc.spec.loader import Document


@dataclass(slots=True)  # slots: a transform has 15 attributes; a big rig, 100,000s
class AttrDef:
    """One attribute of a node: its static (base) value and limits."""

    default: float
    animatable: bool = True
    minimum: float | None = None
    maximum: float | None = None
    value_type: str = "float"  # float | int | bool | enum


@dataclass(slots=True)
class NodeInfo:
    name: str
    kind: str  # joint | transform | locator | ikHandle | deformer | muscle ...
    mark: Mark
    attrs: dict[str, AttrDef]
    aliases: dict[str, str] = field(default_factory=dict)  # short -> long
    parent: str | None = None
    is_transform: bool = False  # has a world matrix slot
    # True: the node's kind emits the op writing its world matrix (e.g. a muscle's influence
    # transform) and sets b.rest_world[name] itself in its drive phase; it has no channels'
    # TransformOp and may not have children
    world_op: bool = False
    extra_marks: dict[str, Mark] = field(default_factory=dict)  # e.g. where `parent:` was written
    rotate_order: str = "xyz"
    segment_scale_compensate: bool = False  # joints: IS = inverse parent scale


@dataclass(slots=True)
class Driver:
    label: str
    mark: Mark
    blends: bool


@dataclass
class MeshRecord:
    name: str
    mark: Mark
    rest: object  # (V, 3) float64 rest points, bind space
    faces: object
    uvs: object | None
    extra: dict = field(default_factory=dict)  # e.g. tube ring/param arrays for weights
    deformers: int = 0  # how many deformers are stacked so far
    stack: list[str] = field(default_factory=list)  # the deformer node of each stage, bottom up


class Builder:
    def __init__(self, spec, doc: Document, base_dir: Path, draft_sculpts: bool = False):
        self.spec = spec
        self.doc = doc
        self.base_dir = base_dir
        self.nodes: dict[str, NodeInfo] = {}
        self.drivers: dict[str, Driver] = {}
        self.animated: dict[str, tuple[object, Mark]] = {}  # slot -> (Curve, mark)
        self.ops: list[Op] = []
        self.meshes: dict[str, MeshRecord] = {}
        self.mesh_outputs: list[str] = []
        self.files: list[Path] = []  # every file the spec references (for hashes and caches)
        self.rest_world: dict[str, object] = {}  # node -> (4,4) rest world matrix (filled by transforms)
        self.state: dict[str, object] = {}  # per-kind scratch carried from drive to lower
        self.warnings: list[str] = []  # located `file:line:col: warning: ...` lines (build prints)
        # `rigc pose --at-pose`: a corrective sculpt that does not exist yet is a warning (its
        # target gets zero deltas) instead of an error, so its sculpt pose can be written
        self.draft_sculpts = draft_sculpts

    # -- locations -------------------------------------------------------
    def warn(self, message: str, mark: Mark) -> None:
        """Record a located warning: the compile goes on (program.summary["warnings"])."""
        self.warnings.append(f"{mark}: warning: {message}")

    def mark(self, item, *sub, key: bool = False) -> Mark:
        """Mark of a spec model item (or of one of its fields)."""
        # item._path, read without pydantic's __getattr__ fallback (a few µs, twice per node)
        return self.doc.mark(tuple(item.__pydantic_private__["_path"]) + sub, key=key)

    # -- nodes and attributes ----------------------------------------------
    def add_node(self, info: NodeInfo) -> NodeInfo:
        if info.name in self.nodes:
            first = self.nodes[info.name].mark
            raise SpecError(f"duplicate name '{info.name}' (first defined at line {first.line})",
                            info.mark)
        self.nodes[info.name] = info
        return info

    def node(self, name: str, mark: Mark, transform: bool = False, what: str = "node") -> NodeInfo:
        info = self.nodes.get(name)
        if info is None:
            pool = [n for n, i in self.nodes.items() if i.is_transform or not transform]
            close = difflib.get_close_matches(name, pool, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SpecError(f"unknown {what} '{name}'{hint}", mark)
        if transform and not info.is_transform:
            raise SpecError(f"'{name}' is a {info.kind}, not a transform", mark)
        return info

    def expand_names(self, names, mark_of, what: str = "transform node") -> list[tuple[str, Mark]]:
        """(name, mark) per entry of a list of names where entries with wildcards (fnmatch,
        case-sensitive: `arm_*`, `twist_?`, `sh_[1-3]`) become the transform nodes they
        match, in the order the spec declares them. A name given plainly is not added
        again by a pattern, nor is one an earlier pattern matched; a pattern that matches
        nothing is an error at its mark. Plain names are returned unchecked."""
        plain = {n for n in names if not any(c in n for c in "*?[")}
        out: list[tuple[str, Mark]] = []
        taken: set[str] = set()
        for i, name in enumerate(names):
            if name in plain:
                out.append((name, mark_of(i)))
                continue
            matched = [n for n, info in self.nodes.items() if info.is_transform
                       and fnmatch.fnmatchcase(n, name)]
            if not matched:
                raise SpecError(f"pattern '{name}' matches no {what} (names are "
                                "case-sensitive)", mark_of(i))
            found = [n for n in matched if n not in plain and n not in taken]
            taken.update(found)
            out += [(n, mark_of(i)) for n in found]
        return out

    def attr(self, node: str, attr: str, mark: Mark) -> str:
        """Resolve `node.attr` (long name or short alias) to its slot."""
        info = self.node(node, mark)
        long = info.aliases.get(attr, attr)
        if long not in info.attrs:
            names = list(info.attrs) + list(info.aliases)
            close = difflib.get_close_matches(attr, names, n=1)
            hint = f" (did you mean '{info.aliases.get(close[0], close[0])}'?)" if close else ""
            raise SpecError(f"node '{node}' has no attribute '{attr}'{hint}", mark)
        return slots.attribute(node, long)

    def attr_address(self, address: str, mark: Mark) -> str:
        node, _, attr = address.partition(".")
        return self.attr(node, attr, mark)

    def attr_def(self, slot: str) -> AttrDef:
        """The definition of the attribute a slot ('node.attr' or 'node.attr@base') names."""
        record = slots.Slot.parse(slot)
        return self.nodes[record.node].attrs[record.attribute]

    def world(self, node: str) -> str:
        return slots.world(node)

    # -- drivers -----------------------------------------------------------
    def drive(self, slot: str, label: str, mark: Mark, blends: bool) -> None:
        """Claim `slot` for a driver; a second driver is a compile error."""
        if not self.attr_def(slot).animatable:
            raise SpecError(f"'{slot}' cannot be driven", mark)
        if slot in self.drivers:
            first = self.drivers[slot]
            where = "" if "line" in first.label else f" (line {first.mark.line})"
            raise SpecError(f"'{slot}' has two drivers: {first.label}{where} and {label}", mark)
        self.drivers[slot] = Driver(label, mark, blends)

    def base(self, slot: str) -> str:
        """The slot holding the attribute's base value (for blending drivers)."""
        d = self.drivers.get(slot)
        return slots.base(slot) if d is not None and d.blends else slot

    # -- ops and meshes ----------------------------------------------------
    def emit(self, op: Op) -> Op:
        self.ops.append(op)
        return op

    @staticmethod
    def origin(mark: Mark) -> tuple[str, int, int]:
        return (mark.file, mark.line, mark.col)

    def add_mesh(self, record: MeshRecord) -> None:
        if record.name in self.meshes or record.name in self.nodes:
            raise SpecError(f"duplicate name '{record.name}'", record.mark)
        self.meshes[record.name] = record

    def mesh(self, name: str, mark: Mark) -> MeshRecord:
        if name not in self.meshes:
            close = difflib.get_close_matches(name, list(self.meshes), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SpecError(f"unknown mesh '{name}'{hint}", mark)
        return self.meshes[name]

    def points_slot(self, mesh: str) -> str:
        """The slot holding the mesh's points after the deformers stacked so far."""
        return slots.points(mesh, self.meshes[mesh].deformers)

    def push_deformer(self, mesh: str, node: str) -> tuple[str, str]:
        """Reserve the next stage of a mesh's deformer stack for the deformer node `node`:
        (input slot, output slot)."""
        src = self.points_slot(mesh)
        self.meshes[mesh].deformers += 1
        self.meshes[mesh].stack.append(node)
        return src, self.points_slot(mesh)

    # -- files ---------------------------------------------------------------
    def resolve_file(self, relative: str, mark: Mark) -> Path:
        """A file a spec references: relative to the spec, and inside its folder."""
        rel = Path(relative)
        if rel.is_absolute():
            raise SpecError(f"file reference '{relative}' is absolute; use a path relative to "
                            "the spec's folder", mark)
        path = (self.base_dir / rel).resolve()
        root = self.base_dir.resolve()
        if root not in path.parents and path != root:
            raise SpecError(f"file reference '{relative}' escapes the spec's folder", mark)
        self.files.append(path)
        return path
