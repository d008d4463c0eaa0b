"""Includes, components, instances and repetition: expanded before validation.

    include: [parts/arm.yaml]             # paths relative to the top-level spec's folder
    components:
      arm:
        params:
          length: {type: float, default: 28, min: 1}
          twists: {type: int, default: 3, min: 1, max: 12}
        body:                             # any spec sections, and nested instances
          joints:
            - {name: "shoulder${suffix}", translate: [16, 9, 0]}
            - {name: "elbow${suffix}", parent: "shoulder${suffix}", translate: ["${length}", 0, 0]}
            - forEach: i
              range: [1, "${twists}"]
              item: {name: "twist_${i}${suffix}", parent: "elbow${suffix}",
                     translate: ["${25 * i / (twists + 1)}", 0, 0]}
    instances:                            # or `use:`
      - {component: arm, suffix: _L, parent: chest, params: {length: 30},
         mirror: {plane: yz, replace: [_L, _R]}}

`rigc.spec.components.expand_document` turns the loaded Document into a new
one holding a plain spec (what `rigc build --expand` prints), with mark
tables that point into every contributing file: a value from a component's
body keeps the mark of its definition, with `via` set to the instance that
made it (so errors print the definition line and a `note: instantiated
here` line per level of nesting).

Rules
* include: a path or a list of paths, relative to the top-level spec's
  folder — every path in every file (includes, mesh and weight files) is,
  and must stay inside it (no absolute paths, no `..` or symlink escapes).
  Included files hold sections, `components:`, `instances:`, further
  `include:` and an optional `description:`, never the header. A file
  included twice is read once; a cycle is an error naming the chain.
* Order: per file, its includes first (in order), then its instances (in
  order; a mirrored instance's copy right after it), then its own sections.
  List sections are concatenated in that order, mapping sections
  (`animation`) merged (a key given twice is an error naming both places),
  expression blocks become a list of blocks.
* A component has typed parameters (float | int | str | bool | list, with
  default, min, max); an instance gives `component:` and optionally
  `params:`, `name:`, `prefix:`, `suffix:` (strings, available as
  `${name}` (default: the component's name), `${prefix}`, `${suffix}`),
  `parent:` (set as the parent of every body *joint* without one — controls,
  locators and IK handles stay where the body puts them — and available as
  `${parent}`), `mirror:`. Unknown, missing, mistyped or out of range
  parameters are located errors (at the instance). Components may
  instantiate other components (not themselves, 16 levels at most); bodies
  use the top-level spec's units.
* `${...}` substitution (everywhere, also outside components; `$${` is a
  literal `${`): rigc.spec.template. Names are not rewritten implicitly:
  the body writes `${prefix}`/`${suffix}` where it wants them.
* Repetition: a list item `{forEach: var, range: [first, last], item: X}`
  (integers, both ends included, empty when last < first) or `{forEach:
  var, in: LIST, items: [X, Y]}` is replaced by its item(s) once per value,
  with `${var}` bound; loops nest. At most 10,000 values per loop and
  1,000,000 expanded values in all.
* Mirroring: rigc.spec.mirror (both sides by default; `keepOriginal: false`
  gives only the mirrored one).

Specs with none of these features are returned unchanged (no cost).
"""

from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rigc.errors import Mark, SpecError
from rigc.spec.loader import Document, load_yaml_file
from rigc.spec.marked import ExpandedDocument, Node, from_plain, lift, lower, plain, with_via
from rigc.spec.mirror import PLANES, MirrorSpec, mirror_fragments
from rigc.spec.template import has_template, substitute

FEATURE_KEYS = ("include", "components", "instances", "use")
INSTANCE_KEYS = ("component", "name", "prefix", "suffix", "parent", "params", "mirror")
COMPONENT_KEYS = ("params", "body", "description")
PARAM_KEYS = ("type", "default", "min", "max", "description")
PARAM_TYPES = ("float", "int", "str", "bool", "list")
FOREACH_KEYS = ("forEach", "range", "in", "item", "items")
MIRROR_KEYS = ("plane", "replace", "keepOriginal")
BUILTINS = ("name", "prefix", "suffix", "parent")
MAX_LOOP = 10_000
MAX_VALUES = 1_000_000
MAX_NESTING = 16
MAX_INCLUDE_DEPTH = 32


def needs_expansion(doc: Document) -> bool:
    data = doc.data
    return isinstance(data, dict) and (any(k in data for k in FEATURE_KEYS)
                                       or "${" in doc.text or "forEach" in doc.text)


def expand_document(doc: Document, spec_path: str | Path, mirror_items=None) -> Document:
    """The spec with includes, instances and loops expanded (or `doc` itself if none).

    `mirror_items`: the node kinds' mirror hooks (rigc.nodes.mirroring.kind_mirror(); the
    spec layer cannot import the kinds), needed by mirrored instances whose sections the
    kinds mirror (rigc.spec.mirror.mirror_fragments)."""
    if not needs_expansion(doc):
        return doc
    return _Expander(doc, Path(spec_path), mirror_items).run()


def expanded_yaml(spec_path: str | Path, mirror_items=None) -> str:
    """The fully expanded spec as YAML text (what `rigc build --expand` prints)."""
    doc = expand_document(load_yaml_file(spec_path), spec_path, mirror_items)
    header = f"# {Path(spec_path).name}, expanded by rigc build --expand\n"
    return header + yaml.dump(doc.data, Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                              width=100)


# -- the expander -----------------------------------------------------------------

@dataclass
class _Param:
    name: str
    type: str
    default: Any
    minimum: float | None
    maximum: float | None
    required: bool


@dataclass
class _Component:
    name: str
    params: dict[str, _Param]
    body: Node
    mark: Mark


@dataclass
class _Job:
    """A mirrored instance: its expanded fragments, mirrored once everything is expanded."""

    children: list
    spec: MirrorSpec
    result: list | None = None


def _header_keys() -> tuple[str, ...]:
    from rigc.spec.schema import Header

    return tuple(Header.model_fields)


def _suggest(word: str, names) -> str:
    close = difflib.get_close_matches(word, list(names), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _unknown_keys(node: Node, allowed, what: str) -> None:
    for key in node.value:
        if key not in allowed:
            raise SpecError(f"unknown key '{key}' in {what}" + _suggest(key, allowed),
                            node.key_mark(key))


class _Expander:
    def __init__(self, top: Document, spec_path: Path, mirror_items=None):
        self.top = top
        self.mirror_items = mirror_items
        self.root = spec_path.parent.resolve()
        self.top_path = spec_path.resolve()
        self.header_keys = _header_keys()
        self.docs: list[tuple[Document, Node]] = []
        self.loaded: set[Path] = set()
        self.includes: list[Path] = []
        self.components: dict[str, _Component] = {}
        self.values = 0
        self.tree: list = []
        self._index: dict[str, tuple[str, Node]] | None = None

    def run(self) -> ExpandedDocument:
        top = lift(self.top)
        self.loaded.add(self.top_path)
        self.collect(self.top, top, [(self.top_path, self.top.file, top.mark)])
        header: dict[str, Node] = {}
        for doc, node in self.docs:
            own = {k: v for k, v in node.value.items() if k not in ("include", "components")}
            if doc is self.top:
                header = {k: own.pop(k) for k in list(own) if k in self.header_keys}
            else:
                own.pop("description", None)
            frag = self.subst(Node(own, node.mark, keys=node.keys), {}, None)
            self.tree += self.fragment(frag, ())
        frags = self.resolve(self.tree)
        return self.assemble({k: self.subst(v, {}, None) for k, v in header.items()}, top, frags)

    # -- files ---------------------------------------------------------------
    def collect(self, doc: Document, node: Node, chain: list[tuple[Path, str, Mark]]) -> None:
        """Load includes depth-first (each file after its includes) and register components.

        `chain`: the files being included, with the include entry that led to each; a
        cycle is reported at the top-level spec's entry that starts it.
        """
        inc = node.get("include")
        if inc is not None:
            items = [inc] if isinstance(inc.value, str) else inc.value if inc.is_list else None
            if items is None:
                raise SpecError("'include' is a file name or a list of file names", inc.mark)
            for item in items:
                path, display = self.resolve_include(item)
                if any(path == p for p, _, _ in chain):
                    names = " -> ".join([d for _, d, _ in chain] + [display])
                    start = chain[1][2] if len(chain) > 1 else item.mark
                    raise SpecError(f"include cycle: {names} (closed at {item.mark})", start)
                if path in self.loaded:
                    continue
                if len(chain) > MAX_INCLUDE_DEPTH:
                    raise SpecError(f"includes nested deeper than {MAX_INCLUDE_DEPTH} files",
                                    item.mark)
                self.loaded.add(path)
                sub = load_yaml_file(path, display)
                self.includes.append(path)
                sub_node = lift(sub)
                self.check_included(sub_node, display)
                self.collect(sub, sub_node, chain + [(path, display, item.mark)])
        self.docs.append((doc, node))
        comps = node.get("components")
        if comps is not None:
            self.register(comps)

    def resolve_include(self, item: Node) -> tuple[Path, str]:
        rel = item.value
        if not isinstance(rel, str) or not rel.strip():
            raise SpecError("an include is a file name (a string)", item.mark)
        if os.path.isabs(rel) or Path(rel).is_absolute() or rel.startswith(("/", "\\")):
            raise SpecError(f"include '{rel}' is absolute; use a path relative to the spec's "
                            "folder", item.mark)
        path = (self.root / rel).resolve()
        if self.root not in path.parents:
            raise SpecError(f"include '{rel}' escapes the spec's folder", item.mark)
        if not path.exists():  # a folder, FIFO or device: load_yaml_file says what it is
            raise SpecError(f"included file '{rel}' not found", item.mark)
        display = os.path.normpath(os.path.join(os.path.dirname(self.top.file), rel))
        return path, display

    def check_included(self, node: Node, display: str) -> None:
        if not node.is_dict:
            raise SpecError("an included file must be a mapping of sections", node.mark)
        for key in node.value:
            if key in self.header_keys and key != "description":
                raise SpecError(f"'{key}' belongs in the top-level spec: an included file holds "
                                "only sections, components and instances", node.key_mark(key))

    # -- components ----------------------------------------------------------
    def register(self, comps: Node) -> None:
        if not comps.is_dict:
            raise SpecError("'components' is a mapping: name -> {params: ..., body: ...}",
                            comps.mark)
        for name, defn in comps.value.items():
            mark = comps.key_mark(name)
            _identifier(name, mark, "component name")
            if name in self.components:
                raise SpecError(f"component '{name}' is defined twice (first at "
                                f"{self.components[name].mark})", mark)
            if not defn.is_dict:
                raise SpecError(f"component '{name}' must be a mapping with 'body:' (and "
                                "'params:')", defn.mark)
            _unknown_keys(defn, COMPONENT_KEYS, f"component '{name}'")
            body = defn.get("body")
            if body is None or not body.is_dict:
                raise SpecError(f"component '{name}' needs 'body:', a mapping of sections",
                                (body or defn).mark)
            for key in body.value:
                if key in self.header_keys or key in ("include", "components"):
                    raise SpecError(f"'{key}' cannot be in a component's body (only sections "
                                    "and instances)", body.key_mark(key))
            self.components[name] = _Component(name, self.params(name, defn.get("params")),
                                               body, mark)

    def params(self, comp: str, node: Node | None) -> dict[str, _Param]:
        if node is None:
            return {}
        if not node.is_dict:
            raise SpecError(f"'params' of component '{comp}' is a mapping: name -> {{type: ...}}",
                            node.mark)
        out = {}
        for name, spec in node.value.items():
            mark = node.key_mark(name)
            _identifier(name, mark, "parameter name")
            if name in BUILTINS:
                raise SpecError(f"'{name}' is a built-in instance argument, not a parameter",
                                mark)
            if not spec.is_dict:
                raise SpecError(f"parameter '{name}' needs {{type: float|int|str|bool|list}}",
                                spec.mark)
            _unknown_keys(spec, PARAM_KEYS, f"parameter '{name}'")
            kind = spec.get("type")
            if kind is None or kind.value not in PARAM_TYPES:
                raise SpecError(f"parameter '{name}': type must be one of "
                                f"{', '.join(PARAM_TYPES)}", (kind or spec).mark)
            bounds = []
            for key in ("min", "max"):
                b = spec.get(key)
                if b is not None and (kind.value not in ("float", "int") or not _is_num(b.value)):
                    raise SpecError(f"parameter '{name}': {key} must be a number (for float or "
                                    "int parameters)", b.mark)
                bounds.append(None if b is None else b.value)
            p = _Param(name, kind.value, None, bounds[0], bounds[1], "default" not in spec.value)
            if not p.required:
                p.default = _check_value(p, plain(spec.value["default"]),
                                         spec.value["default"].mark, comp)
            out[name] = p
        return out

    # -- instances -----------------------------------------------------------
    def fragment(self, d: Node, stack: tuple[str, ...]) -> list:
        """A substituted file or body: its instances' output, then its own sections."""
        out: list = []
        if "instances" in d.value and "use" in d.value:
            raise SpecError("give 'instances' or its synonym 'use', not both", d.key_mark("use"))
        for key in ("instances", "use"):
            n = d.get(key)
            if n is None:
                continue
            if not n.is_list:
                raise SpecError(f"'{key}' is a list of {{component: name, ...}} items", n.mark)
            for inst in n.value:
                out += self.instance(inst, stack)
        own = {k: v for k, v in d.value.items() if k not in ("instances", "use")}
        out.append(Node(own, d.mark, keys=d.keys))
        return out

    def instance(self, inst: Node, stack: tuple[str, ...]) -> list:
        if not inst.is_dict:
            raise SpecError("an instance is a mapping {component: name, params: {...}}", inst.mark)
        _unknown_keys(inst, INSTANCE_KEYS, "an instance")
        cname = inst.get("component")
        if cname is None or not isinstance(cname.value, str):
            raise SpecError("an instance needs 'component: <name>'", (cname or inst).mark)
        comp = self.components.get(cname.value)
        if comp is None:
            known = ", ".join(sorted(self.components)) or "none defined"
            raise SpecError(f"unknown component '{cname.value}'"
                            + _suggest(cname.value, self.components) + f"; known: {known}",
                            cname.mark)
        if comp.name in stack:
            raise SpecError("component instantiates itself: " + " -> ".join(stack + (comp.name,)),
                            cname.mark)
        if len(stack) >= MAX_NESTING:
            raise SpecError(f"components nested deeper than {MAX_NESTING} levels", cname.mark)
        scope = self.arguments(comp, inst)
        body = self.subst(comp.body, scope, inst.mark)
        parent = inst.get("parent")
        joints = body.get("joints")
        if parent is not None and joints is not None and joints.is_list:
            for j in joints.value:
                if j.is_dict and "parent" not in j.value:
                    _insert_after(j, "name", "parent", Node(parent.value, parent.mark),
                                  inst.key_mark("parent"))
        children = self.fragment(body, stack + (comp.name,))
        mirror = inst.get("mirror")
        if mirror is None or mirror.value is False:
            return children
        return [_Job(children, _mirror_spec(mirror))]

    def arguments(self, comp: _Component, inst: Node) -> dict[str, Any]:
        scope: dict[str, Any] = {"name": comp.name, "prefix": "", "suffix": ""}
        for key in BUILTINS:
            n = inst.get(key)
            if n is None:
                continue
            if not isinstance(n.value, str):
                raise SpecError(f"instance '{key}' must be a string", n.mark)
            if key == "parent":
                _identifier(n.value, n.mark, "parent")
            scope[key] = n.value
        given = inst.get("params")
        values = {}
        if given is not None:
            if not given.is_dict:
                raise SpecError("instance 'params' is a mapping: name -> value", given.mark)
            for name, n in given.value.items():
                p = comp.params.get(name)
                if p is None:
                    known = ", ".join(comp.params) or "none"
                    raise SpecError(f"component '{comp.name}' has no parameter '{name}'"
                                    + _suggest(name, comp.params) + f"; its parameters: {known}",
                                    given.key_mark(name))
                values[name] = _check_value(p, plain(n), n.mark, comp.name)
        for name, p in comp.params.items():
            if name in values:
                scope[name] = values[name]
            elif p.required:
                raise SpecError(f"component '{comp.name}' needs parameter '{name}' ({p.type})",
                                (given or inst).mark)
            else:
                scope[name] = p.default
        return scope

    # -- substitution and loops ------------------------------------------------
    def count(self, mark: Mark) -> None:
        self.values += 1
        if self.values > MAX_VALUES:
            raise SpecError(f"the expanded spec has more than {MAX_VALUES} values (a forEach "
                            "range too large?)", mark)

    def subst(self, node: Node, scope: dict[str, Any], via: Mark | None) -> Node:
        """A copy with `${...}` substituted, loops expanded and marks seen through `via`.

        Outside instances (via None) unchanged nodes are returned as they are.
        """
        self.count(node.mark)
        v = node.value
        mark = with_via(node.mark, via)
        if isinstance(v, dict):
            out: dict[str, Node] = {}
            keys: dict[str, Mark] = {}
            same = via is None
            for k, child in v.items():
                kmark = with_via(node.key_mark(k), via)
                k2 = k
                if has_template(k):
                    k2, _, exact = substitute(k, scope, kmark)
                    if not isinstance(k2, str):
                        raise SpecError(f"key '{k}' must become a name, got a "
                                        f"{type(k2).__name__}", kmark)
                    if k2 in out:
                        raise SpecError(f"key '{k2}' appears twice after substitution", kmark)
                    same = False
                out[k2] = self.subst(child, scope, via)
                keys[k2] = kmark
                same = same and out[k2] is child
            return node if same else Node(out, mark, keys=keys)
        if isinstance(v, list):
            items = self.items(v, scope, via)
            same = via is None and len(items) == len(v) and all(a is b for a, b in zip(items, v))
            return node if same else Node(items, mark)
        if isinstance(v, str) and has_template(v):
            value, edit, exact = substitute(v, scope, mark)
            if exact:
                return from_plain(value, mark)
            return Node(value, mark, text=node.text.edited(edit, via) if node.text else None)
        if via is None:
            return node
        return Node(v, mark, text=node.text.edited(None, via) if node.text else None)

    def items(self, children: list[Node], scope: dict[str, Any], via: Mark | None) -> list[Node]:
        out = []
        for child in children:
            if child.is_dict and "forEach" in child.value:
                out += self.for_each(child, scope, via)
            else:
                out.append(self.subst(child, scope, via))
        return out

    def for_each(self, node: Node, scope: dict[str, Any], via: Mark | None) -> list[Node]:
        mark = with_via(node.mark, via)
        _unknown_keys(node, FOREACH_KEYS, "a forEach item")
        var = node.value["forEach"]
        if not isinstance(var.value, str):
            raise SpecError("forEach names a loop variable", with_via(var.mark, via))
        _identifier(var.value, with_via(var.mark, via), "loop variable")
        if var.value in scope:
            raise SpecError(f"loop variable '{var.value}' hides a parameter or an outer loop "
                            "variable of the same name", with_via(var.mark, via))
        sources = [k for k in ("range", "in") if k in node.value]
        bodies = [k for k in ("item", "items") if k in node.value]
        if len(sources) != 1 or len(bodies) != 1:
            raise SpecError("a forEach item needs one of 'range: [first, last]' / 'in: list' and "
                            "one of 'item:' / 'items: [...]'", mark)
        src = self.subst(node.value[sources[0]], scope, via)
        values = plain(src)
        if sources[0] == "range":
            if (not isinstance(values, list) or len(values) != 2
                    or not all(isinstance(x, int) and not isinstance(x, bool) for x in values)):
                raise SpecError("forEach range is [first, last], two integers (both included)",
                                src.mark)
            if values[1] - values[0] + 1 > MAX_LOOP:
                raise SpecError(f"forEach range has more than {MAX_LOOP} values", src.mark)
            values = list(range(values[0], values[1] + 1))
        elif not isinstance(values, list):
            raise SpecError("forEach 'in' must be a list", src.mark)
        elif len(values) > MAX_LOOP:
            raise SpecError(f"forEach 'in' has more than {MAX_LOOP} values", src.mark)
        body = node.value[bodies[0]]
        templates = [body] if bodies[0] == "item" else body.value if body.is_list else None
        if templates is None:
            raise SpecError("forEach 'items' must be a list", with_via(body.mark, via))
        out = []
        for value in values:
            out += self.items(templates, {**scope, var.value: value}, via)
        return out

    # -- mirroring and merging ---------------------------------------------------
    def resolve(self, items: list) -> list[Node]:
        """Mirror every job (innermost first); the flat fragment list."""
        out = []
        for it in items:
            if isinstance(it, _Job):
                inner = self.resolve(it.children)
                it.children = inner
                mirrored = mirror_fragments(inner, it.spec, self.index, self.mirror_items)
                it.result = (inner if it.spec.keep else []) + mirrored
                if self._index is not None:  # keep the index current, cheaply
                    if not it.spec.keep:
                        gone = _named(inner)
                        self._index = {k: v for k, v in self._index.items() if k not in gone}
                    for name, entry in _named(mirrored).items():
                        self._index.setdefault(name, entry)
                out += it.result
            else:
                out.append(it)
        return out

    def index(self) -> dict[str, tuple[str, Node]]:
        """Every transform-like item expanded so far: name -> (section, item)."""
        if self._index is None:
            found: dict[str, tuple[str, Node]] = {}

            def walk(items):
                for it in items:
                    if isinstance(it, _Job):
                        walk(it.result if it.result is not None else it.children)
                    else:
                        for name, entry in _named([it]).items():
                            found.setdefault(name, entry)

            walk(self.tree)
            self._index = found
        return self._index

    def assemble(self, header: dict[str, Node], top: Node, frags: list[Node]) -> ExpandedDocument:
        out: dict[str, Node] = dict(header)
        keys: dict[str, Mark] = {k: top.key_mark(k) for k in header}
        for frag in frags:
            for name, value in frag.value.items():
                if value.value is None:
                    continue
                if name not in out:
                    out[name] = _fresh(value)
                    keys[name] = frag.key_mark(name)
                else:
                    out[name] = _merge(name, out[name], value, frag.key_mark(name))
        doc = ExpandedDocument(file=self.top.file, text=self.top.text, data=None)
        doc.data = lower(Node(out, Mark(self.top.file, 1, 1), keys=keys), doc)
        doc.includes = list(self.includes)
        return doc


def _named(frags: list[Node]) -> dict[str, tuple[str, Node]]:
    """Transform-like items of fragments by name (the first of a name wins)."""
    found: dict[str, tuple[str, Node]] = {}
    for frag in frags:
        for section in ("joints", "transforms", "ik"):
            n = frag.get(section)
            for item in (n.value if n is not None and n.is_list else ()):
                name = item.get("name") if item.is_dict else None
                if name is not None and isinstance(name.value, str):
                    found.setdefault(name.value, (section, item))
    return found


def _insert_after(d: Node, after: str, key: str, value: Node, mark: Mark) -> None:
    """Add `key` right after `after` (or first), so expanded items read naturally."""
    out = {} if after in d.value else {key: value}
    for k, v in d.value.items():
        out[k] = v
        if k == after:
            out[key] = value
    d.value = out
    d.keys[key] = mark


def _fresh(n: Node) -> Node:
    """A new container (merging must not change the fragment's own)."""
    if n.is_list:
        return Node(list(n.value), n.mark)
    if n.is_dict:
        return Node(dict(n.value), n.mark, keys=dict(n.keys or {}))
    return n


def _merge(name: str, a: Node, b: Node, where: Mark) -> Node:
    if a.is_list and b.is_list:
        a.value.extend(b.value)
        return a
    if a.is_dict and b.is_dict:
        for k, v in b.value.items():
            if k in a.value:
                raise SpecError(f"'{k}' is given twice in '{name}' (first at {a.key_mark(k)})",
                                b.key_mark(k))
            a.value[k] = v
            a.keys[k] = b.key_mark(k)
        return a
    text = (str,)
    if (isinstance(a.value, text) or a.is_list) and (isinstance(b.value, text) or b.is_list):
        blocks = a.value if a.is_list else [a]
        return Node(blocks + (b.value if b.is_list else [b]), a.mark)
    raise SpecError(f"section '{name}' cannot be merged: a {_kind(b)} here, a {_kind(a)} before",
                    where)


def _kind(n: Node) -> str:
    return "list" if n.is_list else "mapping" if n.is_dict else type(n.value).__name__


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _identifier(name: str, mark: Mark, what: str) -> None:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise SpecError(f"{what} '{name}' is not a valid name (letters, digits and '_', not "
                        "starting with a digit)", mark)


def _check_value(p: _Param, value: Any, mark: Mark, comp: str) -> Any:
    what = f"parameter '{p.name}' of component '{comp}'"
    ok = {"float": _is_num(value), "int": isinstance(value, int) and not isinstance(value, bool),
          "str": isinstance(value, str), "bool": isinstance(value, bool),
          "list": isinstance(value, list)}[p.type]
    if not ok:
        got = "null" if value is None else type(value).__name__
        raise SpecError(f"{what} must be a {p.type}, got {got} {value!r}", mark)
    if p.type == "float":
        value = float(value)
    if p.minimum is not None and value < p.minimum:
        raise SpecError(f"{what} is {value}, below its minimum {p.minimum}", mark)
    if p.maximum is not None and value > p.maximum:
        raise SpecError(f"{what} is {value}, above its maximum {p.maximum}", mark)
    return value


def _mirror_spec(node: Node) -> MirrorSpec:
    if node.value is True:
        return MirrorSpec()
    if not node.is_dict:
        raise SpecError("mirror is true or {plane: yz|xz|xy, replace: [from, to], "
                        "keepOriginal: true}", node.mark)
    _unknown_keys(node, MIRROR_KEYS, "mirror")
    plane = node.get("plane")
    if plane is not None and (not isinstance(plane.value, str) or plane.value not in PLANES):
        raise SpecError(f"mirror plane must be one of {', '.join(PLANES)}", plane.mark)
    rep = node.get("replace")
    pairs: list[tuple[str, str]] = [("_L", "_R")]
    if rep is not None:
        raw = plain(rep)
        if isinstance(raw, list) and len(raw) == 2 and all(isinstance(x, str) for x in raw):
            raw = [raw]
        if (not isinstance(raw, list) or not raw or not all(
                isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) and x for x in p)
                and p[0] != p[1] for p in raw)):
            raise SpecError("mirror replace is [from, to] or a list of such pairs (non-empty, "
                            "different strings)", rep.mark)
        pairs = [tuple(p) for p in raw]
    keep = node.get("keepOriginal")
    if keep is not None and not isinstance(keep.value, bool):
        raise SpecError("keepOriginal is true or false", keep.mark)
    return MirrorSpec(plane=plane.value if plane is not None else "yz", replace=tuple(pairs),
                      keep=True if keep is None else keep.value)


# -- YAML output for --expand -------------------------------------------------------

class _Dumper(yaml.SafeDumper):
    """Block style, flow for short scalar lists, literal blocks for multi-line text, no aliases."""

    def ignore_aliases(self, data) -> bool:
        return True


def _represent_str(dumper: yaml.SafeDumper, text: str):
    style = "|" if "\n" in text else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", text, style=style)


def _represent_list(dumper: yaml.SafeDumper, seq: list):
    def short(x) -> bool:
        return not isinstance(x, (dict, list)) and not (isinstance(x, str) and "\n" in x)

    flow = all(short(x) or (isinstance(x, list) and len(x) <= 4 and all(map(short, x)))
               for x in seq)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", seq, flow_style=flow)


_Dumper.add_representer(str, _represent_str)
_Dumper.add_representer(list, _represent_list)
