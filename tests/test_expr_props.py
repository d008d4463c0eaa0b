"""Property tests for the expression language.

Random expression trees are rendered to text with this file's own precedence table and
evaluated by an independent scalar interpreter (math module, one frame at a time); the
compiled numpy result must agree. Random and mutated text may only raise SpecError.
"""

from __future__ import annotations

import math
import random
from decimal import ROUND_HALF_UP, Decimal

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigc.errors import EvalError, Mark, SpecError
from rigc.expr import compile_block, evaluate_statement

FRAME = np.array([1.0, 2.5, 12.0, 48.0])
TIME = FRAME / 24.0
ENV = {
    "a.x": np.array([0.5, -1.25, 3.0, 0.0]),
    "b.rotateY": np.array([10.0, -45.0, 90.0, 170.0]),
    "HRR_armJARt_2.rotateX": np.array([-2.0]),  # a constant, broadcast
}
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def source_map(line: int, col: int) -> Mark:
    return Mark("props.yaml", line, col)


def slot(node: str, attr: str, mark: Mark) -> str:
    return f"{node}.{attr}"


# -- the reference interpreter ------------------------------------------------------------

class NonFinite(Exception):
    """The reference met a value that is not finite (or a math domain error)."""


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise NonFinite
    return v


def _ramp(e0, e1, x):
    if e0 == e1:
        return 0.0 if x < e0 else 1.0
    return min(max((x - e0) / (e1 - e0), 0.0), 1.0)


def _smoothstep(e0, e1, x):
    t = _ramp(e0, e1, x)
    return t * t * (3 - 2 * t)


def _round(x):
    return float(Decimal(x).quantize(Decimal(1), rounding=ROUND_HALF_UP))


FUNCS = {  # name -> (arity used in generated trees, reference implementation)
    "sin": (1, math.sin), "cos": (1, math.cos), "tan": (1, math.tan), "atan": (1, math.atan),
    "asin": (1, math.asin), "acos": (1, math.acos), "atan2": (2, math.atan2),
    "sind": (1, lambda x: math.sin(math.radians(x))), "cosd": (1, lambda x: math.cos(math.radians(x))),
    "tand": (1, lambda x: math.tan(math.radians(x))), "asind": (1, lambda x: math.degrees(math.asin(x))),
    "acosd": (1, lambda x: math.degrees(math.acos(x))), "atand": (1, lambda x: math.degrees(math.atan(x))),
    "atan2d": (2, lambda y, x: math.degrees(math.atan2(y, x))),
    "deg": (1, math.degrees), "rad": (1, math.radians), "abs": (1, abs),
    "sign": (1, lambda x: float((x > 0) - (x < 0))), "min": (3, min), "max": (2, max),
    "clamp": (3, lambda x, lo, hi: min(max(x, lo), hi)), "lerp": (3, lambda a, b, t: (1 - t) * a + t * b),
    "linstep": (3, _ramp), "smoothstep": (3, _smoothstep),
    "sqrt": (1, math.sqrt), "exp": (1, math.exp), "log": (1, math.log), "pow": (2, math.pow),
    "floor": (1, lambda x: float(math.floor(x))), "ceil": (1, lambda x: float(math.ceil(x))),
    "round": (1, _round), "fmod": (2, math.fmod),
}
BINARY = {
    "+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
    "/": lambda a, b: a / b, "%": math.fmod, "**": math.pow, "^": math.pow,
    "<": lambda a, b: float(a < b), "<=": lambda a, b: float(a <= b), ">": lambda a, b: float(a > b),
    ">=": lambda a, b: float(a >= b), "==": lambda a, b: float(a == b), "!=": lambda a, b: float(a != b),
    "and": lambda a, b: float(a != 0 and b != 0), "&&": lambda a, b: float(a != 0 and b != 0),
    "or": lambda a, b: float(a != 0 or b != 0), "||": lambda a, b: float(a != 0 or b != 0),
}


def reference(node, i: int, local_trees: dict) -> float:
    """Value of a generated tree at frame index i; raises NonFinite."""
    kind = node[0]
    try:
        if kind == "num":
            return node[1]
        if kind == "attr":
            arr = ENV[node[1]]
            return float(arr[i if len(arr) > 1 else 0])
        if kind == "var":
            return float((FRAME if node[1] == "frame" else TIME)[i])
        if kind == "local":
            return reference(local_trees[node[1]], i, local_trees)
        if kind == "unary":
            v = reference(node[2], i, local_trees)
            return {"-": -v, "+": v, "!": float(v == 0), "not": float(v == 0)}[node[1]]
        if kind == "bin":
            a, b = reference(node[2], i, local_trees), reference(node[3], i, local_trees)
            return _finite(BINARY[node[1]](a, b))
        if kind == "cond":  # only the chosen branch can affect the value
            c = reference(node[1], i, local_trees)
            return reference(node[2] if c != 0 else node[3], i, local_trees)
        if kind == "call":
            args = [reference(a, i, local_trees) for a in node[2]]
            return _finite(FUNCS[node[1]][1](*args))
    except (ZeroDivisionError, OverflowError, ValueError):
        raise NonFinite from None
    raise AssertionError(kind)


# -- generating and rendering trees -----------------------------------------------------

# precedence levels, loosest first; (own level, left operand's minimum, right operand's minimum)
LEVEL = {"?": 1, "or": 2, "||": 2, "and": 3, "&&": 3, "not": 4, "<": 5, "<=": 5, ">": 5, ">=": 5,
         "==": 5, "!=": 5, "+": 6, "-": 6, "*": 7, "/": 7, "%": 7, "-u": 8, "+u": 8, "!": 8,
         "**": 9, "^": 9}
ATOM = 10


def operand_levels(op: str) -> tuple[int, int]:
    level = LEVEL[op]
    if op in ("**", "^"):
        return ATOM, LEVEL["-u"]        # right-assoc; a unary minus may follow without parens
    if level == 5:
        return 6, 6                    # comparisons do not chain
    return level, level + 1            # left-assoc


def number_text(v: float, style: int) -> str:
    text = repr(v)
    if style == 1 and text.startswith("0."):
        return text[1:]               # .75
    if style == 2 and text.endswith(".0"):
        return text[:-1]              # 2.
    if style == 3:
        return f"{v:.17E}"            # 7.50000000000000000E-01
    return text


leaves = st.one_of(
    st.tuples(st.just("num"), st.sampled_from([0.0, 0.5, 0.75, 1.0, 2.0, 2.5, 3.0, 10.0, 0.001, 250.0]),
              st.integers(0, 3)),
    st.tuples(st.just("num"), st.floats(0, 100, allow_nan=False, allow_infinity=False), st.integers(0, 3)),
    st.tuples(st.just("attr"), st.sampled_from(sorted(ENV))),
    st.tuples(st.just("var"), st.sampled_from(["frame", "time"])),
)
local_leaves = st.tuples(st.just("local"), st.sampled_from(["k", "m"]))


ARITHMETIC = ["+", "-", "*", "/", "%", "**", "^"]
BINARY_OPS = st.sampled_from(ARITHMETIC * 4 + sorted(set(BINARY) - set(ARITHMETIC)))


def extend(children):
    unary = st.tuples(st.just("unary"), st.sampled_from(["-", "+", "!", "not"]), children)
    binary = st.tuples(st.just("bin"), BINARY_OPS, children, children)
    cond = st.tuples(st.just("cond"), children, children, children)
    call = st.tuples(st.sampled_from(sorted(FUNCS)), st.lists(children, min_size=1, max_size=3)).map(
        lambda t: ("call", t[0], (t[1] * 3)[:FUNCS[t[0]][0]]))
    # weights: binary operators most, then the rest
    return st.sampled_from([unary, unary, binary, binary, binary, binary, binary, cond, call, call]).flatmap(
        lambda s: s)


TREES = st.recursive(leaves, extend, max_leaves=24)
OPERATOR_TREES = st.recursive(  # no functions, small numbers: precedence mistakes show up in values
    st.tuples(st.just("num"), st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0]), st.integers(0, 3)),
    lambda c: st.sampled_from([
        st.tuples(st.just("unary"), st.sampled_from(["-", "-", "+", "!", "not"]), c),
        st.tuples(st.just("bin"), BINARY_OPS, c, c), st.tuples(st.just("bin"), BINARY_OPS, c, c),
        st.tuples(st.just("cond"), c, c, c)]).flatmap(lambda s: s),
    max_leaves=16)
TREES_WITH_LOCALS = st.recursive(st.one_of(leaves, local_leaves), extend, max_leaves=12)
RANDOMS = st.integers(0, 2**32).map(random.Random)  # rendering choices: spaces, extra parens


def render(node, need: int, rnd: random.Random) -> str:
    """Text of `node` inside a context that needs precedence >= `need`; parens added as required
    (and sometimes when not)."""
    kind = node[0]
    if kind == "num":
        text, level = number_text(node[1], node[2]), ATOM
    elif kind == "attr":
        text, level = node[1], ATOM
    elif kind == "var":
        text, level = node[1], ATOM
    elif kind == "local":
        text, level = ("$" if rnd.random() < 0.5 else "") + node[1], ATOM
    elif kind == "unary":
        op = node[1]
        level = LEVEL["not"] if op == "not" else LEVEL["-u"]
        inner = render(node[2], level if op == "not" else LEVEL["-u"], rnd)
        text = f"not {inner}" if op == "not" else f"{op} {inner}" if inner[0] in "-+!" else op + inner
    elif kind == "bin":
        op, level = node[1], LEVEL[node[1]]
        lneed, rneed = operand_levels(op)
        space = rnd.choice(["", " ", "  "]) if op not in ("and", "or") else " "
        text = f"{render(node[2], lneed, rnd)}{space}{op}{space}{render(node[3], rneed, rnd)}"
    elif kind == "cond":
        level = LEVEL["?"]
        text = (f"{render(node[1], LEVEL['or'], rnd)} ? {render(node[2], 1, rnd)} : "
                f"{render(node[3], 1, rnd)}")
    else:
        level = ATOM
        text = f"{node[1]}({', '.join(render(a, 1, rnd) for a in node[2])})"
    # `not` may not follow a tighter operator; everything else obeys the table
    if level < need or rnd.random() < 0.1:
        return f"({text})"
    return text


def check_against_reference(text: str, tree, local_trees: dict) -> None:
    (stmt,) = compile_block(text, source_map, slot, slot)
    expected = []
    for i in range(len(FRAME)):
        try:
            expected.append(reference(tree, i, local_trees))
        except NonFinite:
            expected.append(None)
    try:
        got = evaluate_statement(stmt, ENV, FRAME, TIME)
    except EvalError:
        assert None in expected, (text, expected)
        return
    for g, e in zip(got, expected):
        if e is not None:
            assert math.isclose(g, e, rel_tol=1e-9, abs_tol=1e-12), (text, list(got), expected)


@SETTINGS
@given(st.data())
def test_random_trees_match_reference(data):
    tree, rnd = data.draw(TREES), data.draw(RANDOMS)
    text = "o.x = " + render(tree, 1, rnd)
    check_against_reference(text, tree, {})


@SETTINGS
@given(OPERATOR_TREES, RANDOMS)
def test_operator_trees_match_reference(tree, rnd):
    check_against_reference("o.x = " + render(tree, 1, rnd), tree, {})


@SETTINGS
@given(st.data())
def test_random_trees_with_locals_match_reference(data):
    k, m = data.draw(TREES), data.draw(TREES)
    m = ("bin", "+", m, ("local", "k"))  # m uses k: inlining is transitive
    tree, rnd = data.draw(TREES_WITH_LOCALS), data.draw(RANDOMS)
    text = (f"let k = {render(k, 1, rnd)}\nfloat $m = {render(m, 1, rnd)};\n"
            f"// the statement\no.x = {render(tree, 1, rnd)} ;\n")
    check_against_reference(text, tree, {"k": k, "m": m})


# -- random and mutated input only ever raises SpecError ----------------------------

SOUP = ["a.x", "o.y", "b.rotateY", "=", ";", "\n", "(", ")", "+", "-", "*", "/", "%", "**", "^", "?",
        ":", "<", "<=", "==", "!=", "and", "or", "not", "!", "&&", "||", "let", "float", "k", "$k", "m",
        "sin", "min", "clamp", "atan2d", "round", ",", "1", ".5", "2.", "1e3", "1e999", "0", "frame",
        "time", "#c\n", "//c\n", ".", "$", "'", '"', "[", "sine", "__import__", " ", "\t", "é", "\x00"]


def compile_and_run(text: str) -> None:
    try:
        statements = compile_block(text, source_map, slot, slot)
    except SpecError:
        return
    env = {s: np.linspace(-2.0, 2.0, len(FRAME)) for st_ in statements for s in st_.reads}
    for stmt in statements:
        try:
            out = evaluate_statement(stmt, env, FRAME, TIME)
        except EvalError:
            continue
        assert out.shape == FRAME.shape and np.isfinite(out).all()


@SETTINGS
@given(st.binary(max_size=300).map(lambda b: b.decode("latin-1")))
def test_random_bytes_only_raise_spec_error(text):
    compile_and_run(text)


@SETTINGS
@given(st.text(max_size=200))
def test_random_text_only_raises_spec_error(text):
    compile_and_run(text)


@SETTINGS
@given(st.lists(st.sampled_from(SOUP), max_size=60).map("".join))
def test_token_soup_only_raises_spec_error(text):
    compile_and_run(text)


VALID = """// wrist twist
let k = 2 * .9;
twist_1.rotateX = wrist_half.rotateX * 2 * .9;
twist_2.rotateX = wrist_half.rotateX * 2 * 0.5 ;
ikHandle2.twist = (HRR_armJARt_2.rotateX * -2) *.75 ;
HRR_clavJARt_5.rotateY = HRR_clavJARt_7.rotateY * -2 ;
float $w = clamp(frame / 24, 0, 1)
o.x = $w > .5 ? lerp(k, sind(a.x), $w) : -2**2 + atan2d(a.x, 1) % 7
"""


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(["delete", "insert", "replace", "duplicate"]),
                          st.integers(0, len(VALID)), st.integers(1, 8), st.sampled_from(SOUP)),
                min_size=1, max_size=4))
def test_mutated_programs_only_raise_spec_error(mutations):
    text = VALID
    for kind, at, n, token in mutations:
        at = min(at, len(text))
        if kind == "delete":
            text = text[:at] + text[at + n:]
        elif kind == "insert":
            text = text[:at] + token + text[at:]
        elif kind == "replace":
            text = text[:at] + token + text[at + n:]
        else:
            text = text[:at] + text[at:at + n] * 2 + text[at + n:]
    compile_and_run(text)
