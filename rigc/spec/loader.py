"""Safe YAML loading that keeps line/column marks.

libyaml (fast, C) parses the text into events; we build plain Python data
from them ourselves, in one pass and without recursion (PyYAML's composers
recurse, the C one on the C stack: a deeply nested document kills the
process), rejecting anchors/aliases (no alias bombs) and absurd block nesting
as soon as the parser reports them. Flow nesting (`[`, `{`) is counted on the raw
text before parsing (rigc.spec.flow_depth: libyaml's look-ahead and its own depth
limit would otherwise answer first, with a message that depends on PyYAML's
version). On the way we reject duplicate keys, tags,
control characters in strings, non-finite and absurdly large numbers, and
remember where every value came from. Nothing is ever constructed from YAML
tags.

A problem with a value (say a duplicate key) is reported only once the whole
text has parsed, so a syntax error, an anchor or too deep nesting anywhere in
the file is reported first, wherever it is.
"""

from __future__ import annotations

import gc
import math
import re
import types
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rigc.bounds import MAX_NUMBER
from rigc.errors import Mark, SpecError
from rigc.regular_files import open_regular
from rigc.spec.flow_depth import check_flow_depth

MAX_FILE_BYTES = 16 * 1024 * 1024  # a spec larger than this is certainly a mistake
MAX_DEPTH = 64
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_scalars = yaml.constructor.SafeConstructor()

Path_ = tuple  # a path into the document: keys and list indices


class MarkTable(MutableMapping):
    """path -> Mark, each Mark made on first read from the parser's own mark.

    A spec has a mark per key and per value but only a few are ever read (a
    node's own location, an error's): making them all up front cost more
    than parsing the text.
    """

    __slots__ = ("file", "raw")

    def __init__(self, file: str):
        self.file = file
        self.raw: dict[tuple, Any] = {}  # Mark, or a parser mark (0-based .line, .column)

    def __getitem__(self, path: tuple) -> Mark:
        m = self.raw[path]
        if not isinstance(m, Mark):
            m = self.raw[path] = Mark(self.file, m.line + 1, m.column + 1)
        return m

    def get(self, path: tuple, default: Any = None) -> Any:
        return self[path] if path in self.raw else default

    def __contains__(self, path: object) -> bool:
        return path in self.raw

    def __setitem__(self, path: tuple, mark: Mark) -> None:
        self.raw[path] = mark

    def __delitem__(self, path: tuple) -> None:
        del self.raw[path]

    def __iter__(self) -> Iterator[tuple]:
        return iter(self.raw)

    def __len__(self) -> int:
        return len(self.raw)


@dataclass
class Document:
    """A loaded YAML document: plain data plus where each piece came from."""

    file: str
    text: str
    data: Any
    value_marks: MutableMapping[tuple, Mark] = field(default_factory=dict)
    key_marks: MutableMapping[tuple, Mark] = field(default_factory=dict)
    styles: dict[tuple, str] = field(default_factory=dict)  # quoted/block strings: ' " | >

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
        style, start = self.styles.get(tuple(path), ""), self.mark(path)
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


@contextmanager
def collector_paused():
    """Loading and compiling make many small objects and keep nearly all of them: the
    cyclic collector would scan the growing heap over and over (a fifth of the time for a
    10,000-joint spec) to find almost nothing. Reference counting still frees what dies."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _mark(file: str, event) -> Mark:
    return Mark(file, event.start_mark.line + 1, event.start_mark.column + 1)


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
    try:  # regular files only (a FIFO blocks, a device never ends); at most the cap
        with open_regular(path) as fh:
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
    check_flow_depth(raw if isinstance(raw, bytes) else text.encode("utf-8", "replace"), name,
                     MAX_DEPTH)
    doc = Document(file=name, text=text, data=None, value_marks=MarkTable(name),
                   key_marks=MarkTable(name))
    loader = _Loader(text)
    try:
        with collector_paused():
            found = _read(loader, doc)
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
    finally:
        loader.dispose()
    if not found:
        raise SpecError("spec file is empty", Mark(name, 1, 1))
    return doc


_ALIASES = ("YAML anchors and aliases are not allowed in specs "
            "(write the value out, or use a component)")
_SCALAR, _SEQ, _MAP = yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent
_ENDS = (yaml.SequenceEndEvent, yaml.MappingEndEvent)
_KEY = object()  # the third item of a mapping's stack entry while it waits for a key
_UNSEEN = object()


class _Late(SpecError):
    """A problem with a value: raised once the rest of the text has parsed."""


def _read(loader, doc: Document) -> bool:
    """Fill doc.data and its mark tables from the parser's events; False if no document.

    One pass with an explicit stack of open collections, each entry
    [container, path, key]: for a mapping the key its next value goes under
    (_KEY while it waits for a key), None for a sequence. Plain scalars
    repeat (keys, 0, 1, true), so their values are cached by text.
    """
    name = doc.file
    values, keys, styles = doc.value_marks.raw, doc.key_marks.raw, doc.styles
    tags: dict[str, str] = {}  # plain scalar text -> resolved tag
    names: set[str] = set()  # plain scalar texts known to be fine as keys
    plain: dict[str, Any] = {}  # plain scalar text -> its value
    stack: list[list] = []
    documents = 0
    get_event = loader.get_event
    try:
        while True:
            event = get_event()
            cls = event.__class__
            if cls is not _SCALAR and cls is not _SEQ and cls is not _MAP:
                if cls in _ENDS:
                    stack.pop()
                elif cls is yaml.StreamEndEvent:
                    return documents > 0
                else:
                    documents = _structure(loader, event, name, documents)
                continue
            if event.anchor is not None or len(stack) > MAX_DEPTH:
                _open(event, len(stack), name)
            if stack:
                top = stack[-1]
                container, key = top[0], top[2]
                if key is _KEY:
                    if cls is not _SCALAR:
                        stack.append([None, (), None])  # still counts for the nesting limit
                        _collection_key(event, name)
                    key = event.value
                    untagged = event.tag is None and event.implicit[0]
                    if not untagged or key not in names:
                        _key(loader, event, tags, name)
                        if untagged:  # then whether it is fine depends on the text alone
                            names.add(key)
                    path = top[1] + (key,)
                    if key in container:
                        raise _Late(f"duplicate key '{key}' (first given at line "
                                    f"{doc.key_marks[path].line})", _mark(name, event))
                    keys[path] = event.start_mark
                    top[2] = key
                    continue
                if key is None:
                    key = len(container)
                else:
                    top[2] = _KEY
                path = top[1] + (key,)
            else:
                container, path = None, ()
            values[path] = event.start_mark
            if cls is _SCALAR:
                if event.tag is None and event.implicit[0] and not event.style:
                    value = plain.get(event.value, _UNSEEN)
                    if value is _UNSEEN:
                        value = plain[event.value] = _value(event, _tag(loader, event, tags), name)
                else:
                    if event.style:
                        styles[path] = event.style
                    value = _value(event, _tag(loader, event, tags), name)
            else:
                value = {} if cls is _MAP else []
                stack.append([value, path, _KEY if cls is _MAP else None])
                tag = event.tag
                if tag is not None and tag != "!" and tag not in _PLAIN_TAGS:
                    raise _Late(f"YAML tag '{tag}' is not allowed in specs", _mark(name, event))
            if container is None:
                doc.data = value
            elif key.__class__ is int:
                container.append(value)
            else:
                container[key] = value
    except _Late as late:
        _drain(loader, name, len(stack), documents)
        raise SpecError(late.message, late.mark) from None


def _open(event, depth: int, name: str) -> None:
    """A node event at `depth` open collections: refuse anchors and too deep nesting."""
    if event.anchor is not None:
        raise SpecError(_ALIASES, _mark(name, event))
    if depth > MAX_DEPTH:
        raise SpecError(f"nesting deeper than {MAX_DEPTH} levels", _mark(name, event))


def _structure(loader, event, name: str, documents: int) -> int:
    """A stream, document or alias event: the number of documents begun so far."""
    cls = event.__class__
    if cls is yaml.DocumentStartEvent:
        if documents:
            raise SpecError("a spec file holds one YAML document, found several",
                            _mark(name, loader.peek_event()))
        return 1
    if cls is yaml.AliasEvent:
        raise SpecError(_ALIASES, _mark(name, event))
    return documents


def _drain(loader, name: str, depth: int, documents: int) -> None:
    """Parse the rest of the text after a value's problem, still checking its structure."""
    while True:
        event = loader.get_event()
        cls = event.__class__
        if cls in _ENDS:
            depth -= 1
        elif cls is _SCALAR or cls is _SEQ or cls is _MAP:
            _open(event, depth, name)
            depth += cls is not _SCALAR
        elif cls is yaml.StreamEndEvent:
            return
        else:
            documents = _structure(loader, event, name, documents)


def _tag(loader, event, cache: dict[str, str]) -> str:
    """A scalar's tag, resolved as PyYAML's composer does (cached for untagged plain text)."""
    tag = event.tag
    if tag is None and event.implicit[0]:  # then the tag depends on the text alone
        tag = cache.get(event.value)
        if tag is None:
            tag = cache[event.value] = loader.resolve(yaml.ScalarNode, event.value,
                                                      event.implicit)
    elif tag is None or tag == "!":
        tag = loader.resolve(yaml.ScalarNode, event.value, event.implicit)
    return tag


def _collection_key(event, name: str) -> None:
    """A mapping's key that is itself a collection: refused."""
    if event.tag == _MERGE:
        raise _Late(_MERGE_KEYS, _mark(name, event))
    raise _Late("mapping keys must be plain names", _mark(name, event))


def _key(loader, event, tags: dict[str, str], name: str) -> None:
    """Refuse a scalar mapping key that is a merge key or holds control characters."""
    if _tag(loader, event, tags) == _MERGE:
        raise _Late(_MERGE_KEYS, _mark(name, event))
    _text(event, name)


def _value(event, tag: str, name: str) -> Any:
    """A scalar's value: text, or a number, bool or null checked against the limits."""
    if tag == _STR or tag == _TIMESTAMP:  # a date is text to rigc (YAML 1.2 has no dates)
        return _text(event, name)
    if tag not in _PLAIN_TAGS:
        raise _Late(f"YAML tag '{tag}' is not allowed in specs", _mark(name, event))
    node = yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark, event.style)
    try:
        value = _scalars.yaml_constructors[tag](_scalars, node)
        if isinstance(value, types.GeneratorType):  # !!seq or !!map on a scalar: empty
            value = next(value)
    except (ValueError, KeyError, IndexError, yaml.YAMLError):  # !!int x, !!int, 5000 digits
        raise _Late(f"{_shown(event.value)} is not a valid {tag.rsplit(':', 1)[-1]}",
                    _mark(name, event)) from None
    if isinstance(value, float) and not math.isfinite(value):
        raise _Late(f"non-finite number {_shown(event.value)}", _mark(name, event))
    if isinstance(value, (int, float)) and abs(value) > MAX_NUMBER:
        raise _Late(f"number {_shown(event.value)} is too large (the limit is "
                    f"{MAX_NUMBER:g} in magnitude)", _mark(name, event))
    return value


def _text(event, file: str) -> str:
    """A string scalar, refused if an escape put a control character in it.

    A NUL would truncate a file name at the OS; terminal escapes would be echoed
    into error messages. Raw control characters are already YAML syntax errors.
    """
    bad = _CONTROL.search(event.value)
    if bad:
        raise _Late(f"strings in specs may not contain control characters (found "
                    f"{bad.group()!r})", _mark(file, event))
    return event.value


def _shown(text: str) -> str:
    """A scalar quoted for a message, shortened when long."""
    return f"'{text}'" if len(text) <= 40 else f"'{text[:20]}...' ({len(text)} characters)"


_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f]")  # not tab, LF, CR, NEL
_STR = "tag:yaml.org,2002:str"
_TIMESTAMP = "tag:yaml.org,2002:timestamp"
_MERGE = "tag:yaml.org,2002:merge"
_MERGE_KEYS = "YAML merge keys ('<<') are not allowed in specs"
_PLAIN_TAGS = {
    _STR,
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:seq",
    "tag:yaml.org,2002:map",
}
