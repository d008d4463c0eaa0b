"""Tokenizer for rigc expressions: one regular-expression scan, ASCII only.

Newlines are tokens only outside parentheses (a statement may end at the end of a
line); inside parentheses they are whitespace. `node.attr` is a single token, so
attribute chains (`a.b.c`) and dangling dots are rejected here with a clear message.
"""

from __future__ import annotations

import math
import re
from typing import Callable, NamedTuple

from rigc.errors import Mark, SpecError

MarkAt = Callable[[int, int], Mark]

KEYWORDS = frozenset({"let", "float", "and", "or", "not"})

_TOKEN_RE = re.compile(
    r"""
     (?P<ws>[ \t\r\f\v]+)
    |(?P<nl>\n)
    |(?P<comment>(?://|\#)[^\n]*)
    |(?P<num>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)
    |(?P<local>\$[A-Za-z_][A-Za-z0-9_]*)
    |(?P<name>[A-Za-z_][A-Za-z0-9_]*)
    |(?P<op>\*\*|<=|>=|==|!=|&&|\|\||[-+*/%^()?:<>=!,;])
    """,
    re.VERBOSE | re.ASCII,
)
_IDENT_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*", re.ASCII)
_WORD_RE = re.compile(r"[A-Za-z0-9_.]*", re.ASCII)

_BAD_CHARS = {
    '"': "string literals are not supported",
    "'": "string literals are not supported",
    "[": "indexing is not supported",
    "]": "indexing is not supported",
    "{": "braces are not supported",
    "}": "braces are not supported",
    "&": "unexpected '&' (did you mean '&&'?)",
    "|": "unexpected '|' (did you mean '||'?)",
    ".": "unexpected '.' (attribute references are written node.attr, numbers like .5)",
}


class Token(NamedTuple):
    """One token. `value`: float for num, str for name/local (without '$')/op/kw, (node, attr) for attr."""

    kind: str  # num name local attr op kw nl eof
    value: object
    line: int
    col: int
    start: int
    end: int

    def describe(self) -> str:
        if self.kind == "nl":
            return "end of line"
        if self.kind == "eof":
            return "end of text"
        if self.kind == "attr":
            return f"'{self.value[0]}.{self.value[1]}'"
        if self.kind == "local":
            return f"'${self.value}'"
        if self.kind == "name":
            return f"name '{self.value}'"
        if self.kind == "num":
            return "a number"
        return f"'{self.value}'"


def tokenize(text: str, mark_at: MarkAt) -> list[Token]:
    """Split `text` into tokens ending with one 'eof' token; raise SpecError at the first bad character."""
    tokens: list[Token] = []
    pos, line, line_start, parens, n = 0, 1, 0, 0, len(text)

    def fail(message: str, at: int) -> SpecError:
        return SpecError(message, mark_at(line, at - line_start + 1))

    def add(kind: str, value: object, start: int, end: int) -> None:
        tokens.append(Token(kind, value, line, start - line_start + 1, start, end))

    while pos < n:
        m = _TOKEN_RE.match(text, pos)
        if m is None:
            ch = text[pos]
            raise fail(_BAD_CHARS.get(ch, f"unexpected character {ch!r}"), pos)
        kind, end = m.lastgroup, m.end()
        if kind == "nl":
            if parens == 0 and tokens and tokens[-1].kind != "nl":
                add("nl", "\n", pos, end)
            line, line_start = line + 1, end
        elif kind == "num":
            stop = _WORD_RE.match(text, end).end()
            if stop > end:
                raise fail(f"malformed number '{text[pos:stop]}'", pos)
            value = float(m.group())
            if not math.isfinite(value):
                raise fail(f"number '{m.group()}' is too large", pos)
            add("num", value, pos, end)
        elif kind == "local":
            if end < n and text[end] == ".":
                raise fail(f"local '{m.group()}' has no attributes", end)
            add("local", m.group()[1:], pos, end)
        elif kind == "name":
            end = _name_or_attr(text, m, add, fail)
        elif kind == "op":
            op = m.group()
            parens = parens + 1 if op == "(" else max(parens - 1, 0) if op == ")" else parens
            add("op", op, pos, end)
        pos = end
    tokens.append(Token("eof", None, line, n - line_start + 1, n, n))
    return tokens


def _name_or_attr(text: str, m: re.Match, add: Callable, fail: Callable) -> int:
    """Emit a name, keyword or `node.attr` token starting at match `m`; return the end offset."""
    start, end, name = m.start(), m.end(), m.group()
    if end >= len(text) or text[end] != ".":
        add("kw" if name in KEYWORDS else "name", name, start, end)
        return end
    attr = _IDENT_RE.match(text, end + 1)
    if attr is None:
        raise fail(f"expected an attribute name after '{name}.'", end + 1)
    stop = attr.end()
    if stop < len(text) and text[stop] == ".":
        chain = text[start:_WORD_RE.match(text, stop).end()]
        raise fail(f"attribute chains like '{chain}' are not supported (write node.attr)", stop)
    add("attr", (name, attr.group()), start, stop)
    return stop
