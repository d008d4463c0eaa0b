"""Marked values: spec data that remembers where every piece was written.

Component expansion (rigc.spec.components) copies, substitutes, mirrors and
merges values from several files; a `Node` carries each value together with
its `Mark` (with `via` set inside an instance), so the expanded Document has
exact mark tables again. Strings carry a `TextOrigin` mapping a (line, col)
inside the current text back to the file it came from, through every edit
made on the way (`${...}` substitution, `_L -> _R` renaming), so expression
errors inside a component point at the component's definition.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from rigc.errors import Mark
from rigc.spec.loader import Document


@dataclass(slots=True)
class Node:
    """A scalar, a list of Nodes or a dict of Nodes, with its mark."""

    value: Any
    mark: Mark
    keys: dict[str, Mark] | None = None  # dict nodes: where each key was written
    text: TextOrigin | None = None  # str nodes that came from a file's text

    @property
    def is_dict(self) -> bool:
        return isinstance(self.value, dict)

    @property
    def is_list(self) -> bool:
        return isinstance(self.value, list)

    def get(self, key: str) -> Node | None:
        return self.value.get(key) if isinstance(self.value, dict) else None

    def key_mark(self, key: str) -> Mark:
        return (self.keys or {}).get(key, self.mark)


def with_via(mark: Mark, via: Mark | None) -> Mark:
    """`mark` seen through an instantiation at `via` (appended to any chain it has)."""
    if via is None:
        return mark
    chain = via if mark.via is None else with_via(mark.via, via)
    return Mark(mark.file, mark.line, mark.col, chain)


def lift(doc: Document, data: Any = None, path: tuple = ()) -> Node:
    """A loaded document (or the part of it at `path`) as Nodes."""
    if not path and data is None:
        data = doc.data
    mark = doc.value_marks.get(path) or doc.mark(path)
    if isinstance(data, dict):
        return Node({k: lift(doc, v, path + (k,)) for k, v in data.items()}, mark,
                    keys={k: doc.key_marks.get(path + (k,), mark) for k in data})
    if isinstance(data, list):
        return Node([lift(doc, v, path + (i,)) for i, v in enumerate(data)], mark)
    return Node(data, mark, text=TextOrigin(doc, path) if isinstance(data, str) else None)


def plain(node: Node) -> Any:
    """The value without marks."""
    if isinstance(node.value, dict):
        return {k: plain(v) for k, v in node.value.items()}
    if isinstance(node.value, list):
        return [plain(v) for v in node.value]
    return node.value


def from_plain(value: Any, mark: Mark) -> Node:
    """A computed value (e.g. a list parameter) as Nodes, all at `mark`."""
    if isinstance(value, list):
        return Node([from_plain(v, mark) for v in value], mark)
    if isinstance(value, dict):
        return Node({k: from_plain(v, mark) for k, v in value.items()}, mark,
                    keys={k: mark for k in value})
    return Node(value, mark)


# -- text positions through edits ------------------------------------------------

def _line_starts(text: str) -> list[int]:
    return [0] + [m.end() for m in re.finditer("\n", text)]


@dataclass(frozen=True)
class Edit:
    """`old` became `new` by replacing pieces; maps positions in `new` back to `old`."""

    old: str
    new: str
    pieces: tuple[tuple[int, int, int, int], ...]  # (new_start, new_end, old_start, old_end)

    def back(self, line: int, col: int) -> tuple[int, int]:
        starts = _line_starts(self.new)
        line = min(max(line, 1), len(starts))
        i = starts[line - 1] + max(col, 1) - 1
        k = bisect.bisect_right([p[0] for p in self.pieces], i) - 1
        if k >= 0 and i < self.pieces[k][1]:
            j = self.pieces[k][2]  # inside a replacement: where it was written
        elif k >= 0:
            j = self.pieces[k][3] + (i - self.pieces[k][1])
        else:
            j = i
        old_starts = _line_starts(self.old)
        ln = bisect.bisect_right(old_starts, j)
        return ln, j - old_starts[ln - 1] + 1


def rewrite(text: str, pattern: re.Pattern,
            repl: Callable[[re.Match], str]) -> tuple[str, Edit | None]:
    """Replace every match of `pattern`; the Edit maps new positions to old ones."""
    out: list[str] = []
    pieces = []
    pos = new_len = 0
    for m in pattern.finditer(text):
        piece = repl(m)
        out.append(text[pos:m.start()])
        new_len += m.start() - pos
        pieces.append((new_len, new_len + len(piece), m.start(), m.end()))
        out.append(piece)
        new_len += len(piece)
        pos = m.end()
    if not pieces:
        return text, None
    out.append(text[pos:])
    new = "".join(out)
    return new, (Edit(text, new, tuple(pieces)) if new != text else None)


@dataclass(frozen=True)
class TextOrigin:
    """Where a string's text was written, and the edits made to it since."""

    doc: Document
    path: tuple
    via: Mark | None = None
    edits: tuple[Edit, ...] = ()

    def edited(self, edit: Edit | None, via: Mark | None = None) -> TextOrigin:
        edits = self.edits + ((edit,) if edit is not None else ())
        return TextOrigin(self.doc, self.path, via if via is not None else self.via, edits)

    def mapper(self) -> Callable[[int, int], Mark]:
        base = self.doc.source_map(self.path)

        def source(line: int, col: int) -> Mark:
            for e in reversed(self.edits):
                line, col = e.back(line, col)
            return with_via(base(line, col), self.via)

        return source


@dataclass
class ExpandedDocument(Document):
    """A Document built by expansion: marks point into every file that contributed."""

    texts: dict[tuple, TextOrigin] = field(default_factory=dict)
    includes: list[Path] = field(default_factory=list)  # resolved included files, in order

    def source_map(self, path: tuple):
        origin = self.texts.get(tuple(path))
        if origin is not None:
            return origin.mapper()
        mark = self.mark(path)
        return lambda line, col: mark


def lower(node: Node, doc: ExpandedDocument, path: tuple = ()) -> Any:
    """Plain data for `doc.data`, filling the document's mark tables on the way."""
    doc.value_marks[path] = node.mark
    if isinstance(node.value, dict):
        out = {}
        for k, v in node.value.items():
            doc.key_marks[path + (k,)] = node.key_mark(k)
            out[k] = lower(v, doc, path + (k,))
        return out
    if isinstance(node.value, list):
        return [lower(v, doc, path + (i,)) for i, v in enumerate(node.value)]
    if node.text is not None:
        doc.texts[path] = node.text
    return node.value
