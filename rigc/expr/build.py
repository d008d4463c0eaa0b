"""Build compiled code trees: constant folding, flat left-to-right chains, size limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rigc.errors import SpecError
from rigc.expr.functions import OPS
from rigc.expr.lexer import Token
from rigc.expr.limits import MAX_DEPTH, MAX_NODES
from rigc.expr.statement import SourceMap

CHAINS = frozenset({"add", "mul", "div", "fmod", "and", "or", "min", "max"})
"""Left-associative opcodes stored n-ary: `a + b + c` is one node, so long sums stay shallow."""


@dataclass(frozen=True, slots=True)
class Expr:
    """A compiled subtree with its depth and node count (for the limits).

    `value` is known when every input is a constant; a non-finite value stays as code
    (JSON has no inf/nan) but still folds into its parents, so `0 ? 1/0 : 5` is 5.0.
    """

    code: object
    depth: int
    size: int
    value: float | None = None


def _fold(op: str, values: list[float]) -> float:
    with np.errstate(all="ignore"):
        return float(OPS[op].impl(*(np.float64(v) for v in values)))


class StatementBuilder:
    """Makes `Expr`s; errors are located through `mark_at(line, col)`."""

    def __init__(self, mark_at: SourceMap):
        self.mark_at = mark_at

    @staticmethod
    def const(value: float) -> Expr:
        return Expr(float(value), 1, 1, float(value))

    @staticmethod
    def leaf(code: list) -> Expr:
        return Expr(code, 1, 1)

    def apply(self, op: str, args: list[Expr], tok: Token) -> Expr:
        """`[op, *args]`, folded when its arguments are constants, merged into a same-op left chain."""
        n_const = next((i for i, a in enumerate(args) if a.value is None), len(args))
        value = None
        if n_const == len(args) or (op in CHAINS and n_const >= 2):
            folded = _fold(op, [a.value for a in args[:n_const]])
            if math.isfinite(folded):
                if n_const == len(args):
                    return self.const(folded)
                args = [self.const(folded), *args[n_const:]]
            elif n_const == len(args):
                value = folded
        codes = [a.code for a in args]
        first = args[0]
        if op in CHAINS and isinstance(first.code, list) and first.code[0] == op:
            code = [*first.code, *codes[1:]]
            depth = max(first.depth, 1 + max(a.depth for a in args[1:]))
            size = first.size + sum(a.size for a in args[1:])
        else:
            code = [op, *codes]
            depth = 1 + max(a.depth for a in args)
            size = 1 + sum(a.size for a in args)
        if depth > MAX_DEPTH:
            raise SpecError(f"expression is nested too deeply (more than {MAX_DEPTH} levels)",
                            self.mark_at(tok.line, tok.col))
        if size > MAX_NODES:
            raise SpecError(f"expression is too large (more than {MAX_NODES} operations "
                            "after inlining locals)", self.mark_at(tok.line, tok.col))
        return Expr(code, depth, size, value)
