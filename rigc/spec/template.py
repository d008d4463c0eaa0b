"""`${...}` in component bodies: parameter substitution with a tiny, safe evaluator.

A scalar that is exactly `${expr}` becomes the expression's value, keeping
its type (a list parameter stays a list, an int stays an int); inside a
longer string the value is interpolated as text (`twist_${i}` -> `twist_2`;
floats as their shortest repr, booleans as true/false). `$${` writes a
literal `${`.

The evaluator is our own (never `eval`): numbers, parameter and loop
names, `+ - * / // % **`, unary minus, parentheses, indexing `list[i]`
(0-based) and the functions min max abs floor ceil round sqrt int float
len. Python's rules: int op int stays int except `/`; `//` and `%` floor.
Results must be finite and integers below 1e15, and nesting is at most
MAX_DEPTH levels deep (the parser recurses; 170 parentheses would otherwise
exhaust Python's stack); anything else is a located SpecError.
"""

from __future__ import annotations

import difflib
import math
import re
from typing import Any

from rigc.errors import Mark, SpecError
from rigc.spec.marked import Edit, rewrite

MAX_EXPR_CHARS = 1000
MAX_DEPTH = 64  # nesting of parentheses, indexing, calls, signs and powers (as rigc.expr's limit)
MAX_INT = 10 ** 15
PATTERN = re.compile(r"\$\$\{|\$\{([^{}]*)\}|\$\{")
_TOKEN = re.compile(r"\s*(?:(\d+\.\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)"
                    r"|(\d+)|([A-Za-z_][A-Za-z0-9_]*)|(\*\*|//|[-+*/%()\[\],]))")


def has_template(text: str) -> bool:
    return "${" in text


def substitute(text: str, scope: dict[str, Any], mark: Mark) -> tuple[Any, Edit | None, bool]:
    """(value, edit, exact): the substituted text, or the typed value of an exact `${expr}`."""
    m = PATTERN.fullmatch(text)
    if m and m.group(0) != "$${" and m.group(1) is not None:
        return evaluate(m.group(1), scope, mark), None, True

    def repl(match: re.Match) -> str:
        if match.group(0) == "$${":
            return "${"
        if match.group(1) is None:
            raise SpecError("'${' without a closing '}'", mark)
        return as_text(evaluate(match.group(1), scope, mark), match.group(0), mark)

    new, edit = rewrite(text, PATTERN, repl)
    return new, edit, False


def as_text(value: Any, source: str, mark: Mark) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return value if isinstance(value, str) else repr(value)
    raise SpecError(f"{source} is a {type(value).__name__}; only a whole value can be one "
                    "(write the scalar as exactly '" + source + "')", mark)


def evaluate(expr: str, scope: dict[str, Any], mark: Mark) -> Any:
    """The value of one `${...}` expression."""
    if len(expr) > MAX_EXPR_CHARS:
        raise SpecError(f"'${{...}}' expression longer than {MAX_EXPR_CHARS} characters", mark)
    return _TemplateParser(expr, scope, mark).run()


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _TemplateParser:
    """Recursive descent, evaluating as it parses (no short-circuit operators)."""

    def __init__(self, text: str, scope: dict[str, Any], mark: Mark):
        self.text, self.scope, self.mark = text, scope, mark
        self.tokens: list[tuple[str, str]] = []
        pos = 0
        while pos < len(text):
            if not text[pos:].strip():
                break
            m = _TOKEN.match(text, pos)
            if not m:
                self.fail(f"unexpected '{text[pos:].strip()[0]}'")
            kind = ("float", "int", "name", "op")[[g is not None for g in m.groups()].index(True)]
            self.tokens.append((kind, m.group(m.lastindex)))
            pos = m.end()
        self.i = self.depth = 0

    def fail(self, message: str):
        raise SpecError(f"in '${{{self.text.strip()}}}': {message}", self.mark)

    def peek(self) -> str | None:
        return self.tokens[self.i][1] if self.i < len(self.tokens) else None

    def take(self, op: str | None = None) -> tuple[str, str]:
        if self.i >= len(self.tokens):
            self.fail("unexpected end" + (f", expected '{op}'" if op else ""))
        tok = self.tokens[self.i]
        if op is not None and tok != ("op", op):
            self.fail(f"expected '{op}', got '{tok[1]}'")
        self.i += 1
        return tok

    def run(self) -> Any:
        if not self.tokens:
            self.fail("empty expression")
        value = self.sum()
        if self.i < len(self.tokens):
            self.fail(f"unexpected '{self.tokens[self.i][1]}'")
        return value

    def sum(self) -> Any:
        value = self.term()
        while self.peek() in ("+", "-"):
            value = self.arith(self.take()[1], value, self.term())
        return value

    def term(self) -> Any:
        value = self.unary()
        while self.peek() in ("*", "/", "//", "%"):
            value = self.arith(self.take()[1], value, self.unary())
        return value

    def unary(self) -> Any:
        """Every nesting (a bracket, a call, a sign, an exponent) recurses through here."""
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.fail(f"nested more than {MAX_DEPTH} levels deep")
        try:
            if self.peek() in ("-", "+"):
                op = self.take()[1]
                return self.arith(op, 0, self.unary())
            return self.power()
        finally:
            self.depth -= 1

    def power(self) -> Any:
        base = self.postfix()
        if self.peek() == "**":
            self.take()
            return self.arith("**", base, self.unary())
        return base

    def postfix(self) -> Any:
        value = self.atom()
        while self.peek() == "[":
            self.take()
            index = self.sum()
            self.take("]")
            if not isinstance(value, list):
                self.fail(f"cannot index a {type(value).__name__}")
            if not isinstance(index, int) or isinstance(index, bool):
                self.fail("a list index must be an int")
            if not 0 <= index < len(value):
                self.fail(f"index {index} is out of range for a list of {len(value)}")
            value = value[index]
        return value

    def atom(self) -> Any:
        kind, text = self.take()
        if kind == "int":
            return self.check(int(text))
        if kind == "float":
            return self.check(float(text))
        if kind == "name":
            if self.peek() == "(":
                return self.call(text)
            if text not in self.scope:
                close = difflib.get_close_matches(text, list(self.scope), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                known = ", ".join(sorted(self.scope)) or "none"
                self.fail(f"unknown parameter '{text}'{hint}; known: {known}")
            return self.scope[text]
        if text == "(":
            value = self.sum()
            self.take(")")
            return value
        self.fail(f"unexpected '{text}'")

    def call(self, name: str) -> Any:
        self.take("(")
        args = []
        if self.peek() != ")":
            args.append(self.sum())
            while self.peek() == ",":
                self.take()
                args.append(self.sum())
        self.take(")")
        fn = _FUNCTIONS.get(name)
        if fn is None:
            close = difflib.get_close_matches(name, list(_FUNCTIONS), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            self.fail(f"unknown function '{name}'{hint}")
        try:
            return self.check(fn(*args))
        except (TypeError, ValueError, OverflowError) as exc:
            self.fail(f"{name}(): {exc}")

    def arith(self, op: str, a: Any, b: Any) -> Any:
        if not (_is_num(a) and _is_num(b)):
            bad = b if _is_num(a) else a
            self.fail(f"'{op}' needs numbers, got a {type(bad).__name__}")
        try:
            if op == "+":
                r = a + b
            elif op == "-":
                r = a - b
            elif op == "*":
                r = a * b
            elif op == "/":
                r = a / b
            elif op == "//":
                r = a // b
            elif op == "%":
                r = a % b
            else:
                if isinstance(a, int) and isinstance(b, int) and (b < 0 or abs(a) > 1 and b > 64):
                    a = float(a)
                r = a ** b
        except ZeroDivisionError:
            self.fail("division by zero")
        except OverflowError:
            self.fail("number too large")
        if isinstance(r, complex):
            self.fail("a negative number to a fractional power")
        return self.check(r)

    def check(self, value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            self.fail("the result is not a finite number")
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= MAX_INT:
            self.fail("integer too large")
        return value


def _numbers(args) -> list:
    if len(args) == 1 and isinstance(args[0], list):
        args = args[0]
    if not args or not all(_is_num(a) for a in args):
        raise ValueError("needs numbers (or one list of numbers)")
    return list(args)


def _one(fn):
    def wrapped(*args):
        if len(args) != 1 or not _is_num(args[0]):
            raise ValueError("takes one number")
        return fn(args[0])
    return wrapped


def _round(x: float) -> int:
    return int(math.floor(abs(x) + 0.5)) * (1 if x >= 0 else -1)  # half away from zero


def _len(*args) -> int:
    if len(args) != 1 or not isinstance(args[0], (list, str)):
        raise ValueError("takes one list or string")
    return len(args[0])


_FUNCTIONS = {
    "min": lambda *a: min(_numbers(a)),
    "max": lambda *a: max(_numbers(a)),
    "abs": _one(abs),
    "floor": _one(math.floor),
    "ceil": _one(math.ceil),
    "round": _one(_round),
    "sqrt": _one(math.sqrt),
    "int": _one(int),
    "float": _one(float),
    "len": _len,
}
