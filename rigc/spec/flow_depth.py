"""rigc's own limit on flow nesting (`[` / `{`), checked on the raw text before parsing.

Why not count parser events, as for block nesting: libyaml looks up to 1024 characters
ahead in flow context and (PyYAML 6.0.5's wheels) has a flow-depth limit of its own, so
on `[` x 100 000 it fails with its own message after a handful of events, before an
event-based count reaches level 65. Which limit fired, and with what message, would then
depend on the PyYAML that pip picked. So the flow depth is counted here, over the UTF-8
bytes, in linear passes of `re` and numpy (a Python loop runs per quote, comment and
block scalar, never per character):

1. find what is text, not structure: quoted scalars ('it''s', "a\\"b"), comments (`#`
   at a line's start or after whitespace) and block scalars (`|`, `>`: the lines below
   the indicator indented deeper than the node that owns it). A quote opens a scalar
   only where a node starts (`it's` is a plain scalar);
2. class each `[` / `{` outside those by what precedes it (spaces skipped): at a block
   node's start (line start, `: `, `- `, `? `) it opens a collection; after `[`, `{`,
   `,` or a quoted key's `:` it does so only inside a flow collection; anywhere else it
   is part of a plain scalar (`x[0]`) and not counted;
3. walk +1 per opener, -1 per `]` / `}`, never below 0 (at depth 0 a closer is plain
   text), and report the first opener that reaches level `limit + 1`. numpy gives an
   upper bound first (every classed opener counted); only text whose bound exceeds the
   limit gets the exact walk, a Python loop over the brackets alone.

This is a lexer for the YAML specs are written in, not a parser: on text that is not
valid YAML it may count less than a parser would (the parser then reports the syntax
error); the one valid form it counts more in is a plain scalar continued onto a line
that starts with `[` or `{`.
"""

from __future__ import annotations

import re

import numpy as np

from rigc.errors import Mark, SpecError

# after a block scalar's indicator (`|`, `>`): only its indentation/chomping indicators
# and maybe a comment before the line ends
_HEADER_TAIL = re.compile(rb"[0-9+\-]*[ \t]*(?:#[^\n]*)?\r?(?:\n|\Z)")
_SINGLE = re.compile(rb"'[^']*(?:''[^']*)*'")
_DOUBLE = re.compile(rb'"[^"\\]*(?:\\[\s\S][^"\\]*)*"')
_HEADER_LEAD = re.compile(rb"(?P<lead>[ \t]*(?:-[ \t]+)*)(?P<key>[^\n]*?[:?][ \t]+)?\Z")
_CHUNK = 1 << 20  # bytes of text per round of numpy work
_LOOKBACK = 256  # spaces looked through for what precedes a quote or bracket
_NEWLINES = b"\r\n"
_BLOCK_INDICATORS = b":?-"  # followed by a space, they start a block node
_FLOW_INDICATORS = b"[{,"
_QUOTES = b"'\""
_LEXEMES = b"#'\"|>"  # may start a comment, a quoted or a block scalar


def check_flow_depth(raw: bytes, name: str, limit: int) -> None:
    """Raise a located SpecError at the first `[`/`{` nested `limit + 1` deep in `raw`.

    `raw` is the spec's UTF-8 text; `name` the file shown in the message. Work arrays are
    made per _CHUNK bytes, so memory stays near one byte per byte of text, whatever the text.
    """
    if raw.count(b"[") + raw.count(b"{") <= limit:  # cannot nest deeper: nothing to scan
        return
    codes = np.frombuffer(raw, dtype=np.uint8)
    text = _text_mask(raw, codes)
    bound = _Bound()
    for steps, _ in _bracket_steps(codes, text):
        if bound.exceeds(steps, limit):
            break
    else:
        return
    depth = 0  # past the bound: the exact walk, from the start
    for steps, brackets in _bracket_steps(codes, text):
        too_deep, depth = _first_too_deep(steps.tolist(), limit, depth)
        if too_deep is not None:
            raise SpecError(f"nesting deeper than {limit} levels",
                            _mark(raw, int(brackets[too_deep]), name))


def _chunks(codes: np.ndarray, chars: bytes):
    """Per _CHUNK bytes of `codes`: the sorted offsets of the bytes that are in `chars`."""
    for start in range(0, codes.size, _CHUNK):
        yield start + np.flatnonzero(_one_of(codes[start:start + _CHUNK], chars))


def _bracket_steps(codes: np.ndarray, text: np.ndarray):
    """Per chunk, (steps, offsets) of the brackets outside `text` that count (_steps)."""
    for brackets in _chunks(codes, b"[{]}"):
        brackets = brackets[~text[brackets]]
        steps = _steps(codes, brackets)
        counted = steps != 0
        yield steps[counted], brackets[counted]


class _Bound:
    """The upper bound's walk (every opener counted, floored at 0) carried across chunks.

    Counting more openers never lowers a walk floored at 0, so text whose bound stays
    within the limit (every real spec) needs no exact walk.
    """

    def __init__(self) -> None:
        self.walk, self.low = 0, 0  # the unfloored walk so far and its lowest value (<= 0)

    def exceeds(self, steps: np.ndarray, limit: int) -> bool:
        """Walk `steps` on; whether the floored walk went past `limit` in them."""
        if not steps.size:
            return False
        walk = self.walk + np.cumsum(np.sign(steps), dtype=np.int64)
        low = np.minimum(np.minimum.accumulate(walk), self.low)
        deepest = int((walk - low).max())
        self.walk, self.low = int(walk[-1]), int(low[-1])
        return deepest > limit


def _text_mask(raw: bytes, codes: np.ndarray) -> np.ndarray:
    """(len(raw),) bool: True on the bytes of quoted scalars, comments and block scalars,
    found left to right (a `#` inside quotes is no comment, a quote in a comment none)."""
    text = np.zeros(codes.size, dtype=bool)
    pos = 0
    for lexemes in _chunks(codes, _LEXEMES):
        for at in lexemes.tolist():
            if at < pos:  # inside the text just found
                continue
            end = _text_end(raw, at)
            if end is not None:
                text[at:end] = True
                pos = end
    return text


def _text_end(raw: bytes, at: int) -> int | None:
    """Where the comment, quoted or block scalar starting at `at` ends; None if none does."""
    char = raw[at]
    if char == ord("#"):
        if at == 0 or raw[at - 1] in b" \t\r\n":
            end = raw.find(b"\n", at)
            return len(raw) if end < 0 else end
        return None
    before, gap = _before(raw, at)
    if char in _QUOTES:
        if (before in _NEWLINES or before in _FLOW_INDICATORS
                or (gap and before in _BLOCK_INDICATORS)
                or (before == ord(":") and raw[at - 2:at - 1] in (b"'", b'"'))):
            quoted = (_SINGLE if char == ord("'") else _DOUBLE).match(raw, at)
            return quoted.end() if quoted else None  # unterminated: the parser says so
        return None
    if _HEADER_TAIL.match(raw, at + 1) and (before in _NEWLINES
                                            or (gap and before in _BLOCK_INDICATORS)):
        owner = _owner_indent(raw, at)
        return None if owner is None else _block_end(raw, at, owner)
    return None


def _before(raw: bytes, at: int) -> tuple[int, int]:
    """(byte, spaces) before offset `at`: the last non-space byte before it on the way
    back (a newline byte at the text's start) and how many spaces/tabs lie between."""
    window = raw[max(0, at - _LOOKBACK):at]
    stripped = window.rstrip(b" \t")
    return (stripped[-1] if stripped else ord("\n")), len(window) - len(stripped)


def _owner_indent(raw: bytes, at: int) -> int | None:
    """The column of the node that owns the block scalar whose indicator is at `at`.

    `key: |` and `- key: |` belong to the key's mapping (the key's column); `- |` to the
    sequence (the last dash's column); a bare `|` to whatever holds its line (one less
    than the line's indentation). The scalar's lines are the ones indented deeper.
    None if the line before the indicator is no such start (`a - |` is plain text).
    """
    line_start = raw.rfind(b"\n", 0, at) + 1
    head = _HEADER_LEAD.match(raw, line_start, at)
    if head is None:
        return None
    lead, key = head.group("lead"), head.group("key")
    if key:
        return len(lead)
    dash = lead.rfind(b"-")
    return dash if dash >= 0 else len(lead) - 1


def _block_end(raw: bytes, indicator: int, owner: int) -> int:
    """Offset of the newline ending a block scalar's last line: the header's line, then
    the lines after it that are blank or indented more than `owner` columns."""
    content = re.compile(rb"[^\n]*(?:\n(?:[ \t\r]*(?=\n|\Z)| {%d,}[^\n]*))*" % (owner + 1))
    return content.match(raw, indicator).end()


def _steps(codes: np.ndarray, brackets: np.ndarray) -> np.ndarray:
    """Per bracket: -1 a closer, +1 an opener at a block node's start, +2 an opener that
    opens only inside a flow collection (after `[`, `{`, `,`, a quoted key's `:`),
    0 an opener inside a plain scalar."""
    before, gap = _context(codes, brackets)
    block = _one_of(before, _NEWLINES) | ((gap > 0) & _one_of(before, _BLOCK_INDICATORS))
    quoted_key = ((before == ord(":")) & (gap == 0)
                  & _one_of(codes[np.maximum(brackets - 2, 0)], _QUOTES))
    flow = _one_of(before, _FLOW_INDICATORS) | quoted_key
    opener = _one_of(codes[brackets], b"[{")
    return np.where(opener, np.where(block, 1, np.where(flow, 2, 0)), -1).astype(np.int8)


def _one_of(values: np.ndarray, chars: bytes) -> np.ndarray:
    """Whether each byte in `values` is one of `chars` (np.isin is slower for a few)."""
    hit = values == chars[0]
    for char in chars[1:]:
        hit |= values == char
    return hit


def _context(codes: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(byte, spaces) before each offset in `at`, as _before, vectorised: each round
    looks one byte further back for the offsets still behind spaces."""
    before = np.full(at.shape, ord("\n"), dtype=np.uint8)
    gap = np.zeros(at.shape, dtype=np.int16)
    todo = np.arange(at.size)
    for back in range(1, _LOOKBACK + 1):
        where = at[todo] - back
        todo, where = todo[where >= 0], where[where >= 0]  # the text's start: a newline
        byte = codes[where]
        space = (byte == ord(" ")) | (byte == ord("\t"))
        before[todo[~space]], gap[todo[~space]] = byte[~space], back - 1
        todo = todo[space]
        if not todo.size:
            break
    gap[todo] = _LOOKBACK
    return before, gap


def _first_too_deep(steps: list[int], limit: int, depth: int) -> tuple[int | None, int]:
    """(index of the first opener reaching level limit + 1 or None, depth after `steps`),
    walking `steps` in order from `depth`.

    At depth 0 a closer is plain text, and so is an opener after `[`, `{` or `,`
    (`x[[0]]` in block context is one plain scalar).
    """
    for i, step in enumerate(steps):
        if step == 1 or (step == 2 and depth):
            depth += 1
            if depth > limit:
                return i, depth
        elif step == -1 and depth:
            depth -= 1
    return None, depth


def _mark(raw: bytes, at: int, name: str) -> Mark:
    """The 1-based line and column (in characters) of byte offset `at`."""
    line_start = raw.rfind(b"\n", 0, at) + 1
    col = len(raw[line_start:at].decode("utf-8", errors="replace")) + 1
    return Mark(name, raw.count(b"\n", 0, at) + 1, col)
