"""Compile an expression block: tokenize, parse (building folded code as it goes), check the block.

Block-level checks live here: one writer per target and the total compiled size.
"""

from __future__ import annotations

from typing import Callable

from rigc.errors import Mark, SpecError
from rigc.expr.build import StatementBuilder
from rigc.expr.lexer import tokenize
from rigc.expr.limits import MAX_BLOCK_NODES, MAX_TEXT_CHARS
from rigc.expr.parser import Parser
from rigc.expr.statement import SourceMap, Statement, collect_reads


def compile_block(text: str, source_map: SourceMap,
                  resolve_read: Callable[[str, str, Mark], str],
                  resolve_write: Callable[[str, str, Mark], str]) -> list[Statement]:
    """Compile an expression block into self-contained statements, in source order.

    `resolve_read`/`resolve_write` map (node, attr, mark of the reference) to a slot key and
    raise SpecError themselves for unknown nodes or attributes. Every error is a SpecError
    located with `source_map(line, col)` (1-based, inside `text`).
    """
    if not isinstance(text, str):
        raise SpecError(f"expressions must be text, not {type(text).__name__}", source_map(1, 1))
    if len(text) > MAX_TEXT_CHARS:
        line = text.count("\n", 0, MAX_TEXT_CHARS) + 1
        col = MAX_TEXT_CHARS - (text.rfind("\n", 0, MAX_TEXT_CHARS) + 1) + 1
        raise SpecError(f"expression block is too long ({len(text)} characters; the limit is "
                        f"{MAX_TEXT_CHARS})", source_map(line, col))
    parser = Parser(tokenize(text, source_map), text, StatementBuilder(source_map),
                    resolve_read, resolve_write)
    statements: list[Statement] = []
    written: dict[str, Mark] = {}
    total = 0
    for target, expr, mark, source in parser.block():
        if target in written:
            first = written[target]
            raise SpecError(f"'{target}' is assigned twice in this block "
                            f"(line {first.line} and line {mark.line})", mark)
        written[target] = mark
        total += expr.size
        if total > MAX_BLOCK_NODES:
            raise SpecError(f"expression block is too large (more than {MAX_BLOCK_NODES} "
                            "operations after inlining locals)", mark)
        statements.append(Statement(target, collect_reads(expr.code), expr.code, mark, source))
    return statements
