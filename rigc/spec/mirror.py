"""Mirroring an expanded instance across a plane through the origin (Maya's "behaviour").

With M the reflection (YZ plane: diag(-1, 1, 1)) every mirrored transform
gets the world matrix W' = M̂ · W · N̂, N̂ = diag(-1, -1, -1, 1): position
M·p, rotation -M·R (all three axes reflected and reversed, so a rotation
by θ about a mirrored axis is the mirror image of the same rotation about
the original: the *same* rotate values give the mirrored pose). Locally,
L' = G · L · N̂ with G = N̂ when the parent is mirrored too, else
G = W_p'^-1 · M̂ · W_p (p the original parent, p' the renamed one, at the
rest pose; M̂ for a parent on the mirror plane, symmetric about it).

This module renames the copy and computes every mirrored transform's G
(InstanceMirror: the rest worlds, local_mirror, attr_rule for attribute
values). What each kind does with them is the kind's own mirror hook
(NodeKind.mirror / Section.mirror, in rigc/nodes/<kind>.py, applied on typed
models by rigc.nodes.mirroring, which the expansion is handed since this layer
cannot import the kinds); a section without a hook cannot be mirrored (a
located error). The rules the hooks implement:

* joint under a mirrored parent: rotate, jointOrient, rotateAxis, scale
  unchanged, translate negated (all three);
* root joint: translate G·t (for a symmetric parent on the plane:
  (-tx, ty, tz)), jointOrient' = P·JO as matrices (P = -G's linear part,
  Rx(180°) for YZ), rotate unchanged;
* root transform (locator, control): translate as a root joint's, rotate
  channels mirrored (YZ: (rx, -ry, -rz)) and rotateAxis' = M·R^T·M·P·R·RA
  (Rx(180°)·RA for a symmetric parent);
* IK handles: positions (translate, poleVector [x, y, z], spline curve
  points) mirrored; `twist` negated (it turns about start -> handle, right
  hand), except a one-bone rotatePlane with a pole, whose roll aims the
  joint's Y at the pole: 180 - twist (the mirrored joint's Y points away);
  spline roll/twist unchanged (they turn in the sense of each joint's X);
  an IK handle's children cannot be mirrored;
* aim/up vectors (the driven's frame) negate; worldUpVector is a world
  direction (M·v) or, for objectRotation, in the object's frame; scene up
  becomes a world vector when the plane flips +Y;
* skin bind poses: W' = M̂·W·N̂; gravity and mesh centres: M·v;
* muscles: sections are transforms (under mirrored parents only), their
  `points` (in the section's frame) negate and a circle becomes its sampled
  points, negated: the lofted mesh is the mirror image vertex for vertex;
* animation, driven keys: same values, except translate channels (negated
  under a mirrored parent, G's diagonal for roots), the channels above for
  root transforms and IK twist; corrective poses like animation values;
* per-vertex data (skin weight lists and files, blendWeights, blend-shape
  targets, corrective sculpts and offsets): the copy gets `mirror: {mesh:
  <original mesh>, plane, replace}` and keeps the original's data, which
  rigc.nodes.symmetry carries through the vertex symmetry map at lowering
  (the meshes exist only then); jiggle maps, mesh files and joints'
  position/orient cannot be mirrored yet (a located error);
* names: every identifier and `node.attr` address (not file names or
  descriptions) and all expression text get the replace pairs (substring
  replacement, longest first, like Maya's search/replace). Expressions are
  otherwise unchanged: right for rotations; an expression driving a
  translate channel needs its sign flipped by hand.

Exact for rest poses and for poses with the same (mirrored) values, to
rounding, when every unmirrored parent stays where it was at rest or moves
symmetrically. Procedural meshes in a mirrored instance are rebuilt from the
mirrored joints: the same surface reflected, in their own vertex order.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.spec.marked import Node, rewrite

PLANES = {"yz": 0, "xz": 1, "xy": 2}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)?")
_KEEP_TEXT = ("file", "sculpt", "description")  # strings under these keys are not names
_N = np.diag([-1.0, -1.0, -1.0, 1.0])
_SNAP = 1e-12


@dataclass(frozen=True)
class MirrorSpec:
    plane: str = "yz"
    replace: tuple[tuple[str, str], ...] = (("_L", "_R"),)
    keep: bool = True  # also keep the original instance


@dataclass
class _Info:
    """A mirrored transform-like node and its local mirror G (4x4)."""

    section: str  # joints | transforms | ik
    item: Node  # the renamed copy (edited in place)
    orig: Node
    G: np.ndarray = None
    P: np.ndarray = None  # -G's linear part: a rotation
    child: bool = False  # G == N̂: under a mirrored parent
    twist: tuple[float, float] = (1.0, 0.0)


SectionHook = Callable[[str, Node, "Node | None", "InstanceMirror"], bool]


def mirror_fragments(frags: list[Node], spec: MirrorSpec,
                     index: Callable[[], dict[str, tuple[str, Node]]],
                     items: SectionHook | None = None) -> list[Node]:
    """Mirrored copies of an instance's expanded fragments (the originals are untouched).

    `items(section, copy, original, mirror)` mirrors a renamed section in place through
    the node kinds' own hooks and says whether it did (rigc.nodes.mirroring: the spec
    layer cannot import the kinds); the sections it leaves are mirrored here."""
    return InstanceMirror(spec, index, items).run(frags)


@dataclass(frozen=True)
class MirrorItem:
    """What a kind's mirror hook (NodeKind.mirror) gets for one item of a mirrored
    instance: the renamed copy and the original as the kind's typed model, the mirror
    (plane, reflection, rest worlds, attribute rules) and the copy's marks."""

    copy: Any
    original: Any
    mirror: "InstanceMirror"
    node: Node  # the copy as Nodes

    def mark(self, *path, key: bool = False) -> Mark:
        """Mark of a value in the copy (`key`: of the last dict key), or of the nearest
        enclosing value that exists."""
        node = self.node
        for i, step in enumerate(path):
            if node.is_dict and step in node.value:
                if key and i == len(path) - 1:
                    return node.key_mark(step)
                node = node.value[step]
            elif node.is_list and isinstance(step, int) and 0 <= step < len(node.value):
                node = node.value[step]
            else:
                break
        return node.mark


class InstanceMirror:
    """One mirrored instance: names, the mirrored transforms' local mirrors, rules."""

    def __init__(self, spec: MirrorSpec, index, items: SectionHook | None = None):
        self.spec = spec
        self.items = items
        self.n = PLANES[spec.plane]
        self.M = np.eye(3)
        self.M[self.n, self.n] = -1.0
        self.Mh = np.eye(4)
        self.Mh[self.n, self.n] = -1.0
        pairs = sorted(spec.replace, key=lambda p: -len(p[0]))
        self.table = dict(pairs)
        self.pattern = re.compile("|".join(re.escape(a) for a, _ in pairs))
        self._index_fn = index
        self._index: dict | None = None
        self._worlds: dict[str, np.ndarray] = {}
        self._visiting: set[str] = set()
        self.nodes: dict[str, _Info] = {}

    # -- names -------------------------------------------------------------------
    def rename(self, text: str) -> str:
        return self.pattern.sub(lambda m: self.table[m.group()], text)

    def copy(self, node: Node, key: str | None = None, expr: bool = False) -> Node:
        v = node.value
        if isinstance(v, dict):
            out, keys = {}, {}
            for k, child in v.items():
                k2 = self.rename(k) if _NAME.fullmatch(k) else k
                out[k2] = self.copy(child, k, expr)
                keys[k2] = node.key_mark(k)
            return Node(out, node.mark, keys=keys)
        if isinstance(v, list):
            return Node([self.copy(c, key, expr) for c in v], node.mark)
        if isinstance(v, str):
            if expr:
                new, edit = rewrite(v, self.pattern, lambda m: self.table[m.group()])
                return Node(new, node.mark, text=node.text.edited(edit) if node.text else None)
            if key not in _KEEP_TEXT and _NAME.fullmatch(v):
                return Node(self.rename(v), node.mark, text=node.text)
        return Node(v, node.mark, text=node.text)

    # -- the pass ----------------------------------------------------------------
    def run(self, frags: list[Node]) -> list[Node]:
        copies = []
        for f in frags:
            copies.append(Node({self.rename(k) if _NAME.fullmatch(k) else k:
                                self.copy(v, k, expr=(k == "expressions"))
                                for k, v in f.value.items()}, f.mark,
                               keys={k: f.key_mark(k) for k in f.value}))
        for orig, new in zip(frags, copies):
            for section in ("joints", "transforms", "ik"):
                for o, c in zip(_items(orig.get(section)), _items(new.get(section))):
                    name = _text(c.get("name"))
                    if name is not None:
                        self.nodes[name] = _Info(section, c, o)
            for o, c in zip(_items(orig.get("muscles")), _items(new.get("muscles"))):
                for i, (so, sc) in enumerate(zip(_items(o.get("sections")),
                                                 _items(c.get("sections")))):
                    name = _text(sc.get("name")) or f"{_text(c.get('name'))}_section{i}"
                    self.nodes[name] = _Info("transforms", sc, so)
        self.check_names(frags, copies)
        for info in list(self.nodes.values()):
            self.place(info)
        for orig, f in zip(frags, copies):
            for section, node in f.value.items():
                if self.items is None or not self.items(section, node, orig.get(section), self):
                    raise SpecError(f"mirroring is not defined for '{section}' yet (mirror the "
                                    "instance without it, or instantiate each side)",
                                    f.key_mark(section))
        return copies

    def check_names(self, frags: list[Node], copies: list[Node]) -> None:
        if not self.spec.keep:
            return
        pairs = ", ".join(f"{a} -> {b}" for a, b in self.spec.replace)
        for orig, new in zip(frags, copies):
            for section, items in orig.value.items():
                for o, c in zip(_items(items), _items(new.get(section))):
                    name = _text(o.get("name"))
                    if name is not None and name == _text(c.get("name")):
                        raise SpecError(f"the mirrored copy of '{name}' would have the same name: "
                                        f"no replace pair ({pairs}) occurs in it",
                                        o.value["name"].mark)

    # -- rest worlds -------------------------------------------------------------
    def index(self) -> dict[str, tuple[str, Node]]:
        if self._index is None:
            self._index = self._index_fn()
        return self._index

    def world(self, name: str | None) -> np.ndarray:
        """Rest world matrix of an expanded node from its static channels (identity if unknown)."""
        if name is None:
            return np.eye(4)
        if name in self._worlds:
            return self._worlds[name]
        entry = self.index().get(name)
        if entry is None or name in self._visiting:
            return np.eye(4)  # an unknown parent or a cycle: the compiler reports it
        self._visiting.add(name)
        section, item = entry
        parent = _text(item.get("parent"))
        pw = self.world(parent)
        self._visiting.discard(name)
        w = pw @ self.local(section, item, parent, pw)
        self._worlds[name] = w
        return w

    def local(self, section: str, item: Node, parent: str | None, pw: np.ndarray) -> np.ndarray:
        from rigc.kernels.xform import local_matrix

        if section == "ik":
            t = item.get("translate")
            if t is None or t.value is None:
                end = self.world(_text(item.get("endJoint")))
                local = np.eye(4)
                local[:3, 3] = (np.linalg.inv(pw) @ end[:, 3])[:3]
                return local
            return local_matrix(_vec(item, "translate", 0.0), np.zeros(3), np.ones(3))
        ips = None
        ssc = item.get("segmentScaleCompensate")
        if section == "joints" and parent is not None and (ssc is None or ssc.value is True):
            entry = self.index().get(parent)
            if entry is not None:
                ips = _vec(entry[1], "scale", 1.0)
        order = _text(item.get("rotateOrder")) or "xyz"
        jo = _vec(item, "jointOrient", 0.0) if section == "joints" else None
        return local_matrix(_vec(item, "translate", 0.0), _vec(item, "rotate", 0.0),
                            _vec(item, "scale", 1.0), order, jo, _vec(item, "rotateAxis", 0.0),
                            ips)

    def place(self, info: _Info) -> None:
        """G for a mirrored node: N̂ under a mirrored parent, else from the rest worlds."""
        p, p2 = _text(info.orig.get("parent")), _text(info.item.get("parent"))
        if p2 is not None and p2 in self.nodes:
            if self.nodes[p2].section == "ik":
                raise SpecError(f"cannot mirror '{_text(info.item.get('name'))}': its parent "
                                f"'{p2}' is an IK handle", info.item.value["parent"].mark)
            info.G, info.P, info.child = _N, np.eye(3), True
            return
        else:
            try:
                G = np.linalg.inv(self.world(p2)) @ self.Mh @ self.world(p)
            except np.linalg.LinAlgError:
                G = np.full((4, 4), np.nan)
            lin = G[:3, :3]
            if not np.abs(lin.T @ lin - np.eye(3)).max() <= 1e-9:
                raise SpecError(f"cannot mirror '{_text(info.item.get('name'))}': its parent "
                                f"'{p2}' is scaled non-uniformly at rest", info.item.mark)
            lin[np.abs(lin) < _SNAP] = 0.0
            lin[np.abs(np.abs(lin) - 1.0) < _SNAP] = np.sign(lin[np.abs(np.abs(lin) - 1.0) < _SNAP])
            scale = 1.0 + np.abs(G[:3, 3]).max()
            G[:3, 3][np.abs(G[:3, 3]) < _SNAP * scale] = 0.0
            info.G, info.P = G, -G[:3, :3] + 0.0
        info.child = bool(np.array_equal(info.P, np.eye(3)) and not info.G[:3, 3].any())

    # -- for the kinds' hooks ----------------------------------------------------------
    def is_mirrored(self, name: str | None) -> bool:
        """Is `name` a transform of this instance (renamed, mirrored)?"""
        return name in self.nodes

    def reflect(self, v) -> np.ndarray:
        """A world position or direction (3,) reflected: M·v."""
        return self.M @ np.asarray(v, dtype=np.float64)

    def bind(self, matrix) -> np.ndarray:
        """A mirrored node's world matrix at bind (4, 4): M̂·W·N̂."""
        return self.Mh @ np.asarray(matrix, dtype=np.float64) @ _N

    def local_mirror(self, name: str) -> tuple[np.ndarray, np.ndarray, bool]:
        """(G (4, 4), P (3, 3), under a mirrored parent) of a mirrored transform: its local
        matrix mirrors as L' = G·L·N̂, P = -G's linear part (see the module docstring)."""
        info = self.nodes[name]
        return info.G, info.P, info.child

    def translate(self, name: str, t) -> np.ndarray:
        """A mirrored transform's translate: negated under a mirrored parent, else G·t."""
        info = self.nodes[name]
        t = np.asarray(t, dtype=np.float64)
        return (-t if info.child else info.G[:3, :3] @ t + info.G[:3, 3]) + 0.0

    def parent_of(self, name: str | None) -> str | None:
        """The parent an expanded node has (a mirrored one's renamed parent; None if
        unknown)."""
        if name in self.nodes:
            return _text(self.nodes[name].item.get("parent"))
        entry = self.index().get(name) if name is not None else None
        return None if entry is None else _text(entry[1].get("parent"))

    def set_twist_rule(self, handle: str, scale: float, offset: float) -> None:
        """How the IK handle's twist values mirror (s · value + o), for its animation and
        driven keys (attr_rule): the handle kind's hook knows it."""
        self.nodes[handle].twist = (scale, offset)

    def rest_scale(self, name: str | None) -> np.ndarray | None:
        """The static scale of an expanded node (None if unknown)."""
        entry = self.index().get(name) if name is not None else None
        return None if entry is None else _vec(entry[1], "scale", 1.0)

    # -- attribute values ----------------------------------------------------------
    def attr_rule(self, address: str, mark: Mark) -> tuple[float, float]:
        """(s, o): a mirrored value of this attribute is s * value + o."""
        from rigc.spec.base import CHANNELS, SHORT

        node, _, attr = address.partition(".")
        info = self.nodes.get(node)
        if info is None:
            return 1.0, 0.0
        for vec, names in CHANNELS.items():
            for axis, long in enumerate(names):
                if attr in (long, SHORT[vec] + "xyz"[axis]):
                    return self.channel_rule(info, vec, axis, address, mark)
        if info.section == "ik":
            if attr in ("twist", "twi"):
                return info.twist
            for axis, c in enumerate("XYZ"):
                if attr in ("poleVector" + c, "pv" + c.lower()):
                    return (-1.0, 0.0) if axis == self.n else (1.0, 0.0)
        return 1.0, 0.0

    def channel_rule(self, info: _Info, vec: str, axis: int, address: str,
                     mark: Mark) -> tuple[float, float]:
        if vec == "translate":
            if info.child:
                return -1.0, 0.0
            lin = info.G[:3, :3]
            if np.count_nonzero(lin[axis]) == 1 and lin[axis, axis] != 0:
                return float(lin[axis, axis]), float(info.G[axis, 3])
            raise SpecError(f"cannot mirror the animation of '{address}': its node's parent is "
                            "not symmetric about the mirror plane, so translate channels mix",
                            mark)
        if info.child or info.section == "ik" or vec == "scale":
            return 1.0, 0.0
        if vec == "rotate" and info.section == "joints":
            return 1.0, 0.0
        if vec == "rotate" and np.array_equal(info.P, -self.M):
            return (1.0, 0.0) if axis == self.n else (-1.0, 0.0)
        if vec == "rotateAxis" and info.section == "joints":
            return 1.0, 0.0
        raise SpecError(f"cannot mirror the animation of '{address}' on a mirrored root "
                        f"{info.section[:-1]} (its mirrored value is not a function of this channel "
                        "alone); animate a child of it instead", mark)

# -- per-section rules (edit the renamed copy in place) ----------------------------

# -- writing a kind's mirrored model back ------------------------------------------

def vector_update(model, key: str, values, angles: bool = False) -> dict:
    """{key: (x, y, z)} for a hook's model_copy(update=...): cleaned (no -0.0), angles
    within 1e-11° of an integer snapped; {} when the model leaves `key` at its default and
    the value is zero (the default already, so the expanded spec does not grow)."""
    vals = [float(v) for v in values]
    if angles:
        vals = [float(round(v)) if abs(v - round(v)) < 1e-11 else v for v in vals]
    vals = tuple(_clean(v) for v in vals)
    if key not in model.model_fields_set and not any(vals):
        return {}
    return {key: vals}


def write_back(node: Node, new: Any, old: Any) -> None:
    """Write the plain values of a kind's mirrored model (`new`) into the copy's Nodes
    where they differ from the unmirrored copy's (`old`), so every untouched value keeps
    its mark, text and spelling; a changed number keeps an int spelling when it is whole,
    and never becomes -0.0. Keys the hook dropped are removed, new ones added."""
    if isinstance(new, dict) and node.is_dict:
        before = old if isinstance(old, dict) else {}
        for k in [k for k in node.value if k in before and k not in new]:
            del node.value[k]
        for k, v in new.items():
            if k in node.value:
                write_back(node.value[k], v, before.get(k, _ABSENT))
            else:
                node.value[k] = _fresh(v, node.mark)
                node.keys = {**(node.keys or {}), k: node.mark}
        return
    if isinstance(new, (list, tuple)) and node.is_list and isinstance(old, (list, tuple)) \
            and len(new) == len(old) == len(node.value):
        for child, v, o in zip(node.value, new, old):
            write_back(child, v, o)
        return
    if old is not _ABSENT and _same(new, old):
        return
    fresh = _fresh(new, node.mark)
    if _is_num(new) and _is_num(node.value):
        fresh.value = int(fresh.value) if isinstance(node.value, int) and float(
            fresh.value).is_integer() else fresh.value
    node.value, node.keys, node.text = fresh.value, fresh.keys, None


_ABSENT = object()


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b or (_is_num(a) and _is_num(b) and a == b)


def _fresh(value: Any, mark: Mark) -> Node:
    """A computed plain value as Nodes at `mark` (tuples as lists, numbers cleaned)."""
    if isinstance(value, dict):
        return Node({k: _fresh(v, mark) for k, v in value.items()}, mark,
                    keys={k: mark for k in value})
    if isinstance(value, (list, tuple)):
        return Node([_fresh(v, mark) for v in value], mark)
    if _is_num(value):
        return Node(_clean(value), mark)
    return Node(value, mark)


# -- small helpers -----------------------------------------------------------------

def _items(node: Node | None) -> list[Node]:
    if node is None or not node.is_list:
        return []
    return [c for c in node.value if c.is_dict]


def _text(node: Node | None) -> str | None:
    return node.value if node is not None and isinstance(node.value, str) else None


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _clean(x: float) -> float:
    """No negative zeros in the expanded spec."""
    return x + 0 if isinstance(x, int) else float(x) + 0.0


def _vec(item: Node, key: str, default) -> np.ndarray:
    node = item.get(key)
    if node is None or node.value is None:
        return np.broadcast_to(np.asarray(default, dtype=np.float64), (3,)).copy()
    if not (node.is_list and len(node.value) == 3 and all(_is_num(c.value) for c in node.value)):
        raise SpecError(f"'{key}' must be three numbers [x, y, z] to be mirrored", node.mark)
    return np.array([c.value for c in node.value], dtype=np.float64)
