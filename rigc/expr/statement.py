"""A compiled statement and its JSON record form.

Code is a plain tree: a number (float), `["read", slot]`, `["frame"]`, `["time"]`,
or `[opcode, arg, ...]` with an opcode of `functions.OPS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from rigc.errors import Mark, SpecError
from rigc.expr.functions import OPS
from rigc.expr.limits import MAX_DEPTH

SourceMap = Callable[[int, int], Mark]
"""(line, col) inside the expression text, both 1-based -> position in the YAML file."""


@dataclass(frozen=True)
class Statement:
    """One compiled `node.attr = expr` with locals inlined: self-contained."""

    target: str
    reads: tuple[str, ...]
    code: object
    mark: Mark
    text: str


def statement_to_record(st: Statement) -> dict:
    """A JSON-serialisable dict; `statement_from_record` rebuilds an equal Statement."""
    return {
        "target": st.target,
        "reads": list(st.reads),
        "code": st.code,
        "mark": [st.mark.file, st.mark.line, st.mark.col],
        "text": st.text,
    }


def statement_from_record(d: dict) -> Statement:
    """Rebuild a Statement from `statement_to_record` output; SpecError if the record is malformed."""
    try:
        file, line, col = d["mark"]
        mark = Mark(str(file), int(line), int(col))
        target, text, reads, code = d["target"], d["text"], d["reads"], d["code"]
    except (KeyError, TypeError, ValueError) as e:
        raise SpecError(f"malformed compiled expression record: {e!r}") from None
    if not (isinstance(target, str) and isinstance(text, str) and isinstance(reads, list)
            and all(isinstance(r, str) for r in reads)):
        raise SpecError("malformed compiled expression record: bad target, text or reads", mark)
    code = _checked(code, 1, mark)
    found = sorted(set(_reads(code)))
    if found != reads:
        raise SpecError(f"malformed compiled expression record: reads {reads} != {found}", mark)
    return Statement(target, tuple(reads), code, mark, text)


def collect_reads(code: object) -> tuple[str, ...]:
    """Sorted unique slot keys read by `code`."""
    return tuple(sorted(set(_reads(code))))


def _reads(code: object):
    if isinstance(code, list):
        if code[0] == "read":
            yield code[1]
        else:
            for arg in code[1:]:
                yield from _reads(arg)


def _checked(code: object, depth: int, mark: Mark) -> object:
    """Validate one code tree (structure, opcodes, arity, depth); return it with numbers as floats."""
    def bad(why: str) -> SpecError:
        return SpecError(f"malformed compiled expression record: {why}", mark)

    if depth > MAX_DEPTH:
        raise bad("code nested too deeply")
    if isinstance(code, (int, float)) and not isinstance(code, bool):
        if not math.isfinite(code):
            raise bad("non-finite constant")
        return float(code)
    if not isinstance(code, list) or not code or not isinstance(code[0], str):
        raise bad(f"unexpected node {code!r:.60}")
    op, args = code[0], code[1:]
    if op == "read":
        if len(args) != 1 or not isinstance(args[0], str):
            raise bad("'read' takes one slot name")
        return code
    if op in ("frame", "time"):
        if args:
            raise bad(f"'{op}' takes no arguments")
        return code
    spec = OPS.get(op)
    if spec is None:
        raise bad(f"unknown opcode {op!r}")
    if len(args) < spec.min_args or (spec.max_args is not None and len(args) > spec.max_args):
        raise bad(f"wrong number of arguments for {op!r}")
    return [op, *(_checked(a, depth + 1, mark) for a in args)]
