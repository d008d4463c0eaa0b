"""Safe YAML loading that keeps line/column marks.

libyaml (fast, C) parses the text into events; we compose the node tree from
them ourselves, without recursion (PyYAML's composers recurse, the C one on
the C stack: a deeply nested document kills the process), rejecting
anchors/aliases (no alias bombs) and absurd nesting as soon as the parser
reports them. The nodes are then converted to plain Python, rejecting
duplicate keys, tags, control characters in strings, non-finite and absurdly
large numbers, and remembering where every value came from. Nothing is ever
constructed from YAML tags.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rigc.errors import Mark, SpecError

MAX_FILE_BYTES = 16 * 1024 * 1024  # a spec larger than this is certainly a mistake
MAX_DEPTH = 64
MAX_NUMBER = 1e12  # no rig needs more (1e12 cm is 1e7 km); far below where products overflow
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_scalars = yaml.constructor.SafeConstructor()

Path_ = tuple  # a path into the document: keys and list indices


@dataclass
class Document:
    """A loaded YAML document: plain data plus where each piece came from."""

    file: str
    text: str
    data: Any
    value_marks: dict[tuple, Mark] = field(default_factory=dict)
    key_marks: dict[tuple, Mark] = field(default_factory=dict)
    block_starts: dict[tuple, tuple[str, Mark]] = field(default_factory=dict)

    def mark(self, path: tuple, key: bool = False) -> Mark:
        """The mark of `path` (or of its nearest recorded ancestor)."""
        path = tuple(path)
        while True:
            if key and path in self.key_marks:
                return self.key_marks[path]
            if path in self.value_marks:
                return self.value_marks[path]
            if not path:
                return Mark(self.file, 1, 1)
            path = path[:-1]

    def source_map(self, path: tuple):
        """Map (line, col) inside a string value at `path` to a file mark.

        Literal/folded block scalars (`|`, `>`) start on the line after the
        indicator, indented; quoted scalars start one column after the quote.
        """
        style, start = self.block_starts.get(tuple(path), ("", self.mark(path)))
        lines = self.text.splitlines()
        if style in ("|", ">"):
            first = start.line  # 1-based line of the indicator; content starts below
            indent = 0
            for ln in lines[first:]:
                if ln.strip():
                    indent = len(ln) - len(ln.lstrip(" "))
                    break

            def block_map(line: int, col: int) -> Mark:
                return Mark(self.file, first + line, indent + col)

            return block_map
        shift = 1 if style in ("'", '"') else 0

        def inline_map(line: int, col: int) -> Mark:
            if line == 1:
                return Mark(self.file, start.line, start.col + shift + col - 1)
            return Mark(self.file, start.line + line - 1, col)

        return inline_map


def _mark(file: str, node: yaml.Node) -> Mark:
    return Mark(file, node.start_mark.line + 1, node.start_mark.column + 1)


def load_yaml_file(path: str | Path, display: str | None = None) -> Document:
    """Read and parse a spec file; every failure is a located SpecError."""
    path = Path(path)
    name = display or str(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise SpecError(f"spec file '{name}' not found", Mark(name)) from None
    except OSError as exc:
        raise SpecError(f"cannot read '{name}': {exc.strerror}", Mark(name)) from None
    if size > MAX_FILE_BYTES:
        raise SpecError(f"'{name}' is {size} bytes; specs are limited to {MAX_FILE_BYTES} bytes",
                        Mark(name))
    try:
        with path.open("rb") as fh:  # read at most the cap: a device or pipe has no honest size
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read '{name}': {exc.strerror}", Mark(name)) from None
    if len(raw) > MAX_FILE_BYTES:
        raise SpecError(f"'{name}' holds more than {MAX_FILE_BYTES} bytes; specs are limited to "
                        f"{MAX_FILE_BYTES} bytes", Mark(name))
    return load_yaml_text(raw, name)


def load_yaml_text(raw: bytes | str, name: str) -> Document:
    if isinstance(raw, bytes):
        if b"\x00" in raw:
            raise SpecError("file is binary, not YAML text (contains NUL bytes)", Mark(name, 1, 1))
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line_start = raw.rfind(b"\n", 0, exc.start) + 1
            col = len(raw[line_start:exc.start].decode("utf-8", errors="replace")) + 1
            raise SpecError(f"file is not UTF-8 text (byte {exc.start})",
                            Mark(name, raw.count(b"\n", 0, exc.start) + 1, col)) from None
    else:
        text = raw
    if not text.strip():
        raise SpecError("spec file is empty", Mark(name, 1, 1))
    try:
        root = _compose(text, name)
    except yaml.MarkedYAMLError as exc:
        m = exc.problem_mark or exc.context_mark
        where = Mark(name, m.line + 1, m.column + 1) if m else Mark(name, 1, 1)
        problem = exc.problem or exc.context or "invalid YAML"
        raise SpecError(f"YAML syntax error: {problem}", where) from None
    except yaml.reader.ReaderError as exc:  # a character YAML forbids; libyaml counts bytes
        before = text.encode("utf-8")[:exc.position].decode("utf-8", errors="replace")
        where = Mark(name, before.count("\n") + 1, len(before) - before.rfind("\n"))
        raise SpecError(f"YAML syntax error: unacceptable character #x{exc.character:04x} "
                        f"({exc.reason})", where) from None
    except yaml.YAMLError as exc:
        raise SpecError(f"YAML syntax error: {exc}", Mark(name, 1, 1)) from None
    if root is None:
        raise SpecError("spec file is empty", Mark(name, 1, 1))
    doc = Document(file=name, text=text, data=None)
    doc.data = _Converter(doc).convert(root, ())
    return doc


_ALIASES = ("YAML anchors and aliases are not allowed in specs "
            "(write the value out, or use a component)")


def _compose(text: str, name: str) -> yaml.Node | None:
    """The one document's node tree, built from libyaml's events with an explicit stack.

    Fails at the first anchor or alias, at the first node more than MAX_DEPTH
    collections deep and at the start of a second document, so hostile input
    costs no more than the text it is written in.
    """
    loader = _Loader(text)
    try:
        root: yaml.Node | None = None
        stack: list[yaml.Node] = []  # open collections; a mapping collects keys and values flat
        documents = 0
        while True:
            event = loader.get_event()
            if isinstance(event, yaml.StreamEndEvent):
                return root
            if isinstance(event, yaml.DocumentStartEvent):
                documents += 1
                if documents > 1:
                    raise SpecError("a spec file holds one YAML document, found several",
                                    _mark(name, loader.peek_event()))
                continue
            if isinstance(event, (yaml.StreamStartEvent, yaml.DocumentEndEvent)):
                continue
            if isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                node = stack.pop()
                if isinstance(node, yaml.MappingNode):
                    flat = node.value
                    node.value = list(zip(flat[0::2], flat[1::2]))
                node.end_mark = event.end_mark
                continue
            if isinstance(event, yaml.AliasEvent) or event.anchor is not None:
                raise SpecError(_ALIASES, _mark(name, event))
            if len(stack) > MAX_DEPTH:
                raise SpecError(f"nesting deeper than {MAX_DEPTH} levels", _mark(name, event))
            node = _node(loader, event)
            if stack:
                stack[-1].value.append(node)
            else:
                root = node
            if not isinstance(node, yaml.ScalarNode):
                stack.append(node)
    finally:
        loader.dispose()


def _node(loader, event) -> yaml.Node:
    """A node for a scalar or collection-start event; tags resolved as PyYAML's composer does."""
    kind = {yaml.ScalarEvent: yaml.ScalarNode, yaml.SequenceStartEvent: yaml.SequenceNode,
            yaml.MappingStartEvent: yaml.MappingNode}[type(event)]
    tag = event.tag
    if kind is yaml.ScalarNode:
        if tag is None or tag == "!":
            tag = loader.resolve(kind, event.value, event.implicit)
        return kind(tag, event.value, event.start_mark, event.end_mark, style=event.style)
    if tag is None or tag == "!":
        tag = loader.resolve(kind, None, event.implicit)
    return kind(tag, [], event.start_mark, None, flow_style=event.flow_style)


class _Converter:
    def __init__(self, doc: Document):
        self.doc = doc

    def convert(self, node: yaml.Node, path: tuple) -> Any:
        """Recursive, but _compose has bounded the depth by MAX_DEPTH."""
        file = self.doc.file
        self.doc.value_marks[path] = _mark(file, node)
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, path)
        if node.tag not in _PLAIN_TAGS:
            raise SpecError(f"YAML tag '{node.tag}' is not allowed in specs", _mark(file, node))
        if isinstance(node, yaml.SequenceNode):
            return [self.convert(item, path + (i,))
                    for i, item in enumerate(node.value)]
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Any] = {}
            for knode, vnode in node.value:
                if knode.tag == "tag:yaml.org,2002:merge":
                    raise SpecError("YAML merge keys ('<<') are not allowed in specs",
                                    _mark(file, knode))
                if not isinstance(knode, yaml.ScalarNode):
                    raise SpecError("mapping keys must be plain names", _mark(file, knode))
                key = _text(knode, file)
                if key in out:
                    first = self.doc.key_marks[path + (key,)]
                    raise SpecError(f"duplicate key '{key}' (first given at line {first.line})",
                                    _mark(file, knode))
                self.doc.key_marks[path + (key,)] = _mark(file, knode)
                out[key] = self.convert(vnode, path + (key,))
            return out
        raise SpecError("unsupported YAML node", _mark(file, node))

    def scalar(self, node: yaml.ScalarNode, path: tuple) -> Any:
        mark = _mark(self.doc.file, node)
        if node.style:
            self.doc.block_starts[path] = (node.style, mark)
        if node.tag in (_STR, _TIMESTAMP):  # a date is text to rigc (YAML 1.2 has no dates)
            return _text(node, self.doc.file)
        if node.tag not in _PLAIN_TAGS:
            raise SpecError(f"YAML tag '{node.tag}' is not allowed in specs", mark)
        try:
            value = _scalars.construct_object(node)
        except (ValueError, KeyError, IndexError, yaml.YAMLError):  # !!int x, !!int, 5000 digits
            raise SpecError(f"{_shown(node.value)} is not a valid {node.tag.rsplit(':', 1)[-1]}",
                            mark) from None
        if isinstance(value, float) and not math.isfinite(value):
            raise SpecError(f"non-finite number {_shown(node.value)}", mark)
        if isinstance(value, (int, float)) and abs(value) > MAX_NUMBER:
            raise SpecError(f"number {_shown(node.value)} is too large (the limit is "
                            f"{MAX_NUMBER:g} in magnitude)", mark)
        return value


def _text(node: yaml.ScalarNode, file: str) -> str:
    """A string scalar, refused if an escape put a control character in it.

    A NUL would truncate a file name at the OS; terminal escapes would be echoed
    into error messages. Raw control characters are already YAML syntax errors.
    """
    bad = _CONTROL.search(node.value)
    if bad:
        raise SpecError(f"strings in specs may not contain control characters (found "
                        f"{bad.group()!r})", _mark(file, node))
    return node.value


def _shown(text: str) -> str:
    """A scalar quoted for a message, shortened when long."""
    return f"'{text}'" if len(text) <= 40 else f"'{text[:20]}...' ({len(text)} characters)"


_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f]")  # not tab, LF, CR, NEL
_STR = "tag:yaml.org,2002:str"
_TIMESTAMP = "tag:yaml.org,2002:timestamp"
_PLAIN_TAGS = {
    _STR,
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:seq",
    "tag:yaml.org,2002:map",
}
