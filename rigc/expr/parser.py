"""Pratt parser for expression blocks; builds compiled code directly through
`StatementBuilder`.

Each nesting level costs a few Python frames and is counted (limit MAX_DEPTH), so no
input can exhaust the stack. Left-associative chains are parsed by a loop into one
n-ary node. Locals are inlined where they are used.
"""

from __future__ import annotations

import difflib
from typing import Callable, Iterator

from rigc.errors import Mark, SpecError
from rigc.expr.build import Expr, StatementBuilder
from rigc.expr.functions import FUNCTIONS
from rigc.expr.lexer import Token
from rigc.expr.limits import MAX_DEPTH, MAX_STATEMENTS, MAX_TOKENS

Resolve = Callable[[str, str, Mark], str]

# binding powers: higher binds tighter
_TERNARY, _OR, _AND, _NOT_OPERAND, _CMP, _ADD, _MUL, _UNARY, _POW = 1, 2, 3, 3, 5, 6, 7, 8, 9
_INFIX = {
    "?": _TERNARY, "or": _OR, "||": _OR, "and": _AND, "&&": _AND,
    "<": _CMP, "<=": _CMP, ">": _CMP, ">=": _CMP, "==": _CMP, "!=": _CMP,
    "+": _ADD, "-": _ADD, "*": _MUL, "/": _MUL, "%": _MUL, "**": _POW, "^": _POW,
}
_CHAIN_OPCODE = {"+": "add", "-": "add", "*": "mul", "/": "div", "%": "fmod",
                 "and": "and", "&&": "and", "or": "or", "||": "or"}
_CMP_OPCODE = {"<": "lt", "<=": "le", ">": "gt", ">=": "ge", "==": "eq", "!=": "ne"}
_VARIABLES = ("frame", "time")


def _arity_text(lo: int, hi: int | None) -> str:
    n = f"at least {lo}" if hi is None else str(lo)
    return f"{n} argument{'' if lo == 1 and hi == 1 else 's'}"


def _suggest(name: str, choices) -> str:
    match = difflib.get_close_matches(name, sorted(choices), n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""


class Parser:
    """Parses one block; `block()` yields (target slot, Expr, Mark, statement text)."""

    def __init__(self, tokens: list[Token], text: str, builder: StatementBuilder,
                 resolve_read: Resolve, resolve_write: Resolve):
        self.toks, self.text, self.b = tokens, text, builder
        self.resolve_read, self.resolve_write = resolve_read, resolve_write
        self.i = self.stmt_start = self.depth = 0
        self.locals: dict[str, tuple[Expr, Mark]] = {}

    # -- tokens -----------------------------------------------------------------
    @property
    def tok(self) -> Token:
        return self.toks[self.i]

    def mark(self, t: Token) -> Mark:
        return self.b.mark_at(t.line, t.col)

    def error(self, message: str, t: Token) -> SpecError:
        return SpecError(message, self.mark(t))

    def advance(self) -> Token:
        t = self.toks[self.i]
        if t.kind != "eof":
            self.i += 1
            if self.i - self.stmt_start > MAX_TOKENS:
                raise self.error(f"statement is too long (more than {MAX_TOKENS} tokens)", t)
        return t

    def is_op(self, value: str, t: Token | None = None) -> bool:
        t = t or self.tok
        return t.kind in ("op", "kw") and t.value == value

    def expect(self, value: str, context: str) -> Token:
        if not self.is_op(value):
            raise self.error(f"expected '{value}' {context}, found {self.tok.describe()}", self.tok)
        return self.advance()

    def skip_newlines(self) -> None:
        while self.tok.kind == "nl":
            self.i += 1

    # -- statements -----------------------------------------------------------------
    def block(self) -> Iterator[tuple[str, Expr, Mark, str]]:
        count = 0
        while True:
            while self.tok.kind == "nl" or self.is_op(";"):
                self.i += 1
            if self.tok.kind == "eof":
                return
            count += 1
            if count > MAX_STATEMENTS:
                raise self.error(f"too many statements in one block (limit {MAX_STATEMENTS})", self.tok)
            self.stmt_start = self.i
            first = self.tok
            result = self.statement()
            end = self.tok
            if not (end.kind in ("nl", "eof") or self.is_op(";")):
                hint = " (did you mean '=='?)" if self.is_op("=") else ""
                raise self.error(f"expected ';' or a new line after the expression, "
                                 f"found {end.describe()}{hint}", end)
            if result is not None:
                last = self.toks[self.i - 1]
                yield (*result, self.mark(first), self.text[first.start:last.end])

    def statement(self) -> tuple[str, Expr] | None:
        t = self.tok
        nxt = self.toks[self.i + 1]  # `block` never calls this at eof
        if t.kind == "attr":
            self.advance()
            self.expect_assign(f"{t.value[0]}.{t.value[1]}")
            slot = self.resolve_write(t.value[0], t.value[1], self.mark(t))
            return slot, self.expr(0)
        if t.kind == "kw" and t.value in ("let", "float"):
            self.advance()
            self.define_local(t.value)
            return None
        if t.kind in ("name", "local") and self.is_op("=", nxt):
            shown = f"${t.value}" if t.kind == "local" else t.value
            if t.value in self.locals:
                raise self.error(f"local '{shown}' is already defined (line "
                                 f"{self.locals[t.value][1].line}); locals cannot be reassigned", t)
            raise self.error(f"cannot assign to '{shown}': write 'let {t.value} = ...' for a local "
                             "or node.attr = ... for an attribute", t)
        raise self.error("expected a statement: 'node.attr = expression' or 'let name = expression', "
                         f"found {t.describe()}", t)

    def expect_assign(self, target: str) -> None:
        t = self.tok
        if (t.kind == "op" and t.value in ("+", "-", "*", "/", "%", "**", "^")
                and self.is_op("=", self.toks[self.i + 1])):
            raise self.error(f"compound assignment '{t.value}=' is not supported; "
                             f"write '{target} = {target} {t.value} ...'", t)
        self.expect("=", f"after '{target}'")

    def define_local(self, keyword: str) -> None:
        t = self.tok
        if t.kind not in ("name", "local"):
            raise self.error(f"expected a local name after '{keyword}', found {t.describe()}", t)
        name = t.value
        if name in _VARIABLES:
            raise self.error(f"'{name}' is a read-only built-in variable and cannot be a local", t)
        if name in FUNCTIONS:
            raise self.error(f"'{name}' is a function name and cannot be a local", t)
        if name in self.locals:
            raise self.error(f"local '{name}' is already defined (line "
                             f"{self.locals[name][1].line})", t)
        self.advance()
        self.expect_assign(name)
        self.locals[name] = (self.expr(0), self.mark(t))

    # -- expressions ------------------------------------------------------------------
    def expr(self, min_bp: int) -> Expr:
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:
                raise self.error(f"expression is nested too deeply (more than {MAX_DEPTH} levels)",
                                 self.tok)
            return self._infix_loop(self.prefix(min_bp), min_bp)
        finally:
            self.depth -= 1

    def peek_infix(self) -> Token | None:
        """The next infix operator, looking across a line break only if the next line continues."""
        t = self.tok
        if t.kind == "nl":
            j = self.i
            while self.toks[j].kind == "nl":
                j += 1
            nxt = self.toks[j]
            if not (nxt.kind in ("op", "kw") and (nxt.value in _INFIX or nxt.value == ":")):
                return None
            self.i, t = j, nxt
        return t if t.kind in ("op", "kw") and t.value in _INFIX else None

    def _infix_loop(self, left: Expr, min_bp: int) -> Expr:
        after_cmp = False
        while (t := self.peek_infix()) is not None and _INFIX[t.value] > min_bp:
            self.advance()
            op = t.value
            if op == "?":
                then = self.expr(0)
                self.skip_newlines()
                self.expect(":", "in 'condition ? a : b'")
                left = self.b.apply("where", [left, then, self.expr(0)], t)
            elif op in _CMP_OPCODE:
                if after_cmp:
                    raise self.error("comparisons cannot be chained; write 'a < b and b < c' "
                                     "instead of 'a < b < c'", t)
                left = self.b.apply(_CMP_OPCODE[op], [left, self.expr(_CMP)], t)
            elif op in ("**", "^"):
                left = self.b.apply("pow", [left, self.expr(_UNARY)], t)
            else:
                left = self._chain(left, t)
            after_cmp = op in _CMP_OPCODE
        return left

    def _chain(self, left: Expr, first: Token) -> Expr:
        """`a op b op c ...` with one opcode as a single node; '-' becomes '+ neg'."""
        opcode, bp, args, t = _CHAIN_OPCODE[first.value], _INFIX[first.value], [left], first
        while True:
            rhs = self.expr(bp)
            args.append(self.b.apply("neg", [rhs], t) if t.value == "-" else rhs)
            nxt = self.peek_infix()
            if nxt is None or _CHAIN_OPCODE.get(nxt.value) != opcode:
                return self.b.apply(opcode, args, first)
            t = self.advance()

    def prefix(self, min_bp: int) -> Expr:
        self.skip_newlines()
        t = self.advance()
        if t.kind == "num":
            return self.b.const(t.value)
        if t.kind == "attr":
            return self.b.leaf(["read", self.resolve_read(t.value[0], t.value[1], self.mark(t))])
        if t.kind == "name":
            return self.name(t)
        if t.kind == "local":
            if t.value in self.locals:
                return self.locals[t.value][0]
            raise self.error(f"local '${t.value}' is not defined (locals must be defined before "
                             f"use){_suggest(t.value, self.locals)}", t)
        if self.is_op("(", t):
            inner = self.expr(0)
            self.expect(")", "to close '('")
            return inner
        if self.is_op("-", t):
            return self.b.apply("neg", [self.expr(_UNARY)], t)
        if self.is_op("+", t):
            return self.expr(_UNARY)
        if self.is_op("!", t):
            return self.b.apply("not", [self.expr(_UNARY)], t)
        if self.is_op("not", t):
            if min_bp > _NOT_OPERAND:
                raise self.error("'not' must be parenthesised here, e.g. 'a * (not b)' (or use '!')", t)
            return self.b.apply("not", [self.expr(_NOT_OPERAND)], t)
        raise self.error(f"expected an expression, found {t.describe()}", t)

    def name(self, t: Token) -> Expr:
        name = t.value
        if self.is_op("("):
            return self.call(t)
        if name in self.locals:
            return self.locals[name][0]
        if name in _VARIABLES:
            return self.b.leaf([name])
        if name in FUNCTIONS:
            raise self.error(f"'{name}' is a function; call it as {name}(...)", t)
        hint = _suggest(name, [*self.locals, *_VARIABLES])
        raise self.error(f"unknown name '{name}'{hint} (attributes are written node.attr)", t)

    def call(self, t: Token) -> Expr:
        name = t.value
        if name not in FUNCTIONS:
            what = "is not a function" if name in self.locals or name in _VARIABLES else None
            raise self.error(f"'{name}' {what}" if what else
                             f"unknown function '{name}'{_suggest(name, FUNCTIONS)}", t)
        self.advance()
        args: list[Expr] = []
        if not self.is_op(")"):
            while True:
                args.append(self.expr(0))
                if not self.is_op(","):
                    break
                self.advance()
        self.expect(")", f"or ',' in the call to {name}()")
        lo, hi = FUNCTIONS[name]
        if len(args) < lo or (hi is not None and len(args) > hi):
            raise self.error(f"function '{name}' takes {_arity_text(lo, hi)}, got {len(args)}", t)
        return self.b.apply(name, args, t)
