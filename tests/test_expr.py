"""Expression language: values computed by hand (or with `math`), error messages and
marks, limits and hostile input. Property tests live in test_expr_props.py."""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

from rigc.errors import EvalError, Mark, SpecError
from rigc.expr import (MAX_DEPTH, MAX_STATEMENTS, MAX_TEXT_CHARS, MAX_TOKENS, Statement,
                       compile_block, evaluate_statement, statement_from_record,
                       statement_to_record)

FRAME = np.array([1.0, 24.0])
TIME = FRAME / 24.0


def source_map(line: int, col: int) -> Mark:
    """The block starts on YAML line 101, indented by 2 columns."""
    return Mark("rig.yaml", line + 100, col + 2)


def slot(node: str, attr: str, mark: Mark) -> str:
    return f"{node}.{attr}"


def compile_(text: str) -> list[Statement]:
    return compile_block(text, source_map, slot, slot)


def value(expr: str, env: dict | None = None) -> np.ndarray:
    (st,) = compile_(f"o.x = {expr}")
    return evaluate_statement(st, env or {}, FRAME, TIME)


def scalar(expr: str) -> float:
    v = value(expr)
    assert v[0] == v[1]
    return float(v[0])


def error_of(text: str, resolve=slot) -> SpecError:
    with pytest.raises(SpecError) as info:
        compile_block(text, source_map, resolve, resolve)
    return info.value


# -- the course's wrist-twist block ----------------------------------------------------

COURSE = """// wrist twist
let k = 2 * .9;
twist_1.rotateX = wrist_half.rotateX * 2 * .9;
twist_2.rotateX = wrist_half.rotateX * 2 * 0.5 ;
ikHandle2.twist = (HRR_armJARt_2.rotateX * -2) *.75 ;
HRR_clavJARt_5.rotateY = HRR_clavJARt_7.rotateY * -2 ;
"""


def test_course_lines_parse_and_evaluate():
    sts = compile_(COURSE)
    assert [s.target for s in sts] == ["twist_1.rotateX", "twist_2.rotateX", "ikHandle2.twist",
                                       "HRR_clavJARt_5.rotateY"]
    assert [s.reads for s in sts] == [("wrist_half.rotateX",), ("wrist_half.rotateX",),
                                      ("HRR_armJARt_2.rotateX",), ("HRR_clavJARt_7.rotateY",)]
    assert [s.mark for s in sts] == [Mark("rig.yaml", 100 + n, 3) for n in (3, 4, 5, 6)]
    assert sts[2].text == "ikHandle2.twist = (HRR_armJARt_2.rotateX * -2) *.75"
    env = {"wrist_half.rotateX": np.array([10.0, -170.0]),
           "HRR_armJARt_2.rotateX": np.array([30.0]),  # a constant, broadcast
           "HRR_clavJARt_7.rotateY": np.array([5.0, -5.0])}
    out = [evaluate_statement(s, env, FRAME, TIME) for s in sts]
    np.testing.assert_allclose(out[0], [18.0, -306.0], rtol=1e-15)
    np.testing.assert_allclose(out[1], [10.0, -170.0], rtol=1e-15)
    np.testing.assert_allclose(out[2], [-45.0, -45.0], rtol=1e-15)
    np.testing.assert_allclose(out[3], [-10.0, 10.0], rtol=1e-15)


# -- numbers, operators, precedence ----------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    (".75", 0.75), ("2.", 2.0), ("1e-3", 0.001), ("2.5E+2", 250.0), ("0.5", 0.5), ("10", 10.0),
    ("1.e1", 10.0), ("3E2", 300.0),
])
def test_number_literals(text, expected):
    assert scalar(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("1 + 2", 3), ("5 - 7", -2), ("3 * 4", 12), ("7 / 2", 3.5),
    ("7 % 3", 1), ("-7 % 3", -1), ("7 % -3", 1), ("5.5 % 2", 1.5),  # fmod: sign of the dividend
    ("2 ** 10", 1024), ("2 ^ 10", 1024), ("-2**2", -4), ("-2^2", -4), ("(-2)**2", 4),
    ("2**3**2", 512), ("2^3^2", 512), ("2**-1", 0.5), ("2 ^ -2 ^ 2", 1 / 16), ("-3 ** 2", -9),
    ("1 + 2 * 3", 7), ("(1 + 2) * 3", 9), ("10 - 4 - 3", 3), ("100 / 10 / 5", 2),
    ("2 * 3 % 4", 2), ("7 % 4 * 3", 9), ("1 - -1", 2), ("- -3", 3), ("+3", 3), ("-(2 + 3)", -5),
    ("2 * -3", -6), ("2 * 3 ** 2", 18), ("1 - 2 + 3", 2), ("8 / 2 * 4", 16),
])
def test_arithmetic(text, expected):
    assert scalar(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("1 < 2", 1), ("2 < 1", 0), ("2 <= 2", 1), ("3 <= 2", 0), ("3 > 2", 1), ("2 > 2", 0),
    ("2 >= 3", 0), ("3 >= 3", 1), ("2 == 2", 1), ("2 == 3", 0), ("2 != 2", 0), ("2 != 3", 1),
    ("1 + 1 == 2", 1), ("(1 < 2) == 1", 1), ("-1 < 0", 1),
    ("1 and 0", 0), ("1 && 2", 1), ("0 or 0", 0), ("0 || 3", 1), ("-0.5 and 1", 1),
    ("not 0", 1), ("not 5", 0), ("!0", 1), ("!2", 0), ("not not 3", 1), ("!!3", 1),
    ("not 1 < 2", 0),   # Python's not: not (1 < 2)
    ("!1 < 2", 1),      # C's !: (!1) < 2
    ("1 or 0 and 0", 1), ("(1 or 0) and 0", 0), ("not 0 and 0", 0), ("0 and 1 or 1", 1),
    ("1 < 2 and 3 < 4", 1), ("1 < 2 && 4 < 3", 0),
])
def test_comparisons_and_logic(text, expected):
    assert scalar(text) == expected


@pytest.mark.parametrize("text, expected", [
    ("1 ? 2 : 3", 2), ("0 ? 2 : 3", 3), ("0.1 ? 2 : 3", 2),
    ("0 ? 1 : 0 ? 2 : 3", 3), ("0 ? 1 : 1 ? 2 : 3", 2),   # right-associative
    ("1 ? 5 : 0 ? 2 : 3", 5), ("1 ? 0 ? 4 : 5 : 6", 5),
    ("0 ? 1 : 2 + 10", 12), ("1 < 2 ? 10 : 20", 10), ("0 or 1 ? 7 : 8", 7),  # lowest precedence
    ("(1 ? 2 : 3) * 10", 20),
])
def test_ternary(text, expected):
    assert scalar(text) == expected


PI = math.pi


@pytest.mark.parametrize("text, expected", [
    ("sin(0)", 0), ("sin(1.5707963267948966)", 1), ("cos(0)", 1), ("tan(0)", 0),
    ("tan(0.7853981633974483)", 1), ("asin(1)", PI / 2), ("acos(1)", 0), ("acos(0)", PI / 2),
    ("atan(1)", PI / 4), ("atan2(1, 0)", PI / 2), ("atan2(0, -1)", PI), ("atan2(-1, -1)", -3 * PI / 4),
    ("sind(30)", 0.5), ("cosd(60)", 0.5), ("tand(45)", 1), ("sind(90)", 1), ("cosd(180)", -1),
    ("asind(0.5)", 30), ("acosd(0.5)", 60), ("acosd(-1)", 180), ("atand(1)", 45),
    ("atan2d(1, 1)", 45), ("atan2d(-1, 0)", -90), ("atan2d(0, -1)", 180),
    ("deg(3.141592653589793)", 180), ("rad(180)", PI), ("deg(rad(37))", 37),
    ("abs(-2.5)", 2.5), ("abs(3)", 3), ("sign(-3)", -1), ("sign(0)", 0), ("sign(2)", 1),
    ("min(3, 1, 2)", 1), ("max(3, 1, 2)", 3), ("min(2, -1)", -1), ("max(-2, -1)", -1),
    ("clamp(5, 0, 1)", 1), ("clamp(-5, 0, 1)", 0), ("clamp(.5, 0, 1)", 0.5), ("clamp(1, 3, 2)", 2),
    ("lerp(10, 20, .25)", 12.5), ("lerp(0.1, 0.001, 1) == 0.001", 1),  # exact at t = 1
    ("lerp(10, 20, 0)", 10), ("lerp(10, 20, 1)", 20), ("lerp(1, 3, 2)", 5),
    ("smoothstep(0, 1, .5)", 0.5), ("smoothstep(0, 2, .5)", 0.15625), ("smoothstep(0, 1, -1)", 0),
    ("smoothstep(0, 1, 2)", 1), ("smoothstep(0, 4, 3)", 0.84375),
    ("smoothstep(1, 1, 0.5)", 0), ("smoothstep(1, 1, 1)", 1), ("smoothstep(1, 1, 2)", 1),
    ("linstep(0, 4, 1)", 0.25), ("linstep(4, 0, 1)", 0.75), ("linstep(0, 4, 9)", 1),
    ("linstep(0, 4, -9)", 0), ("linstep(2, 2, 1.9)", 0), ("linstep(2, 2, 2)", 1),
    ("sqrt(16)", 4), ("sqrt(2)", math.sqrt(2)), ("exp(0)", 1), ("exp(1)", math.e), ("log(1)", 0),
    ("log(exp(2))", 2), ("pow(2, 5)", 32), ("pow(4, .5)", 2), ("pow(-2, 3)", -8),
    ("floor(-1.5)", -2), ("ceil(-1.5)", -1), ("floor(2.7)", 2), ("ceil(2.1)", 3),
    ("round(2.5)", 3), ("round(-2.5)", -3), ("round(0.5)", 1), ("round(1.4)", 1), ("round(-1.6)", -2),
    ("round(0.49999999999999994)", 0), ("fmod(-7, 3)", -1), ("fmod(7.5, 2)", 1.5), ("fmod(7, -3)", 1),
])
def test_functions(text, expected):
    assert scalar(text) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_frame_time_and_attribute_reads():
    env = {"a.b": np.array([3.0, 5.0]), "c.d": np.array([2.0])}
    np.testing.assert_array_equal(value("frame"), [1.0, 24.0])
    np.testing.assert_array_equal(value("time * 48"), [2.0, 48.0])
    np.testing.assert_array_equal(value("a.b * c.d + frame", env), [7.0, 34.0])
    np.testing.assert_array_equal(value("c.d", env), [2.0, 2.0])  # (1,) broadcast to (F,)


def test_result_is_fresh_and_float64():
    env = {"a.b": np.array([3.0, 5.0])}
    out = value("a.b", env)
    out[0] = 99.0
    assert env["a.b"][0] == 3.0
    assert out.dtype == np.float64 and value("7").shape == (2,)


def test_evaluate_bare_code():
    np.testing.assert_array_equal(
        evaluate_statement(["add", 1.0, ["frame"]], {}, FRAME, TIME), [2.0, 25.0])
    np.testing.assert_array_equal(evaluate_statement(3.0, {}, FRAME, TIME), [3.0, 3.0])


# -- statements, locals, layout ------------------------------------------------------------

def test_locals_are_inlined_in_both_spellings():
    text = """let k = a.b * 2
float $m = k + 1;
o.x = $k + m + $m
o.y = frame
"""
    sts = compile_(text)
    assert [s.target for s in sts] == ["o.x", "o.y"]
    assert sts[0].reads == ("a.b",)
    np.testing.assert_array_equal(evaluate_statement(sts[0], {"a.b": np.array([1.0, 2.0])},
                                                     FRAME, TIME), [2 + 3 + 3, 4 + 5 + 5])


def test_unused_local_still_resolves_its_references():
    def strict(node, attr, mark):
        if node == "nope":
            raise SpecError(f"unknown node '{node}'", mark)
        return f"{node}.{attr}"
    err = error_of("let k = nope.tx\no.x = 1", strict)
    assert err.message == "unknown node 'nope'" and err.mark == Mark("rig.yaml", 101, 11)


def test_resolvers_get_the_mark_of_each_reference():
    seen = []

    def record(node, attr, mark):
        seen.append((node, attr, mark))
        return f"{node}.{attr}"
    compile_block("\n  o.x = a.b +\n     c.d", source_map, record, record)
    assert seen == [("o", "x", Mark("rig.yaml", 102, 5)), ("a", "b", Mark("rig.yaml", 102, 11)),
                    ("c", "d", Mark("rig.yaml", 103, 8))]


def test_layout_comments_semicolons_and_continuations():
    text = """# comment
o.a = 1; o.b = 2 // trailing comment
o.c = 1 +
      2
o.d = 10
    - 3 ;
o.e = min(1,
          2)
o.f = 1 ? 2
        : 3
;;
"""
    sts = compile_(text)
    assert [(s.target, s.code) for s in sts] == [
        ("o.a", 1.0), ("o.b", 2.0), ("o.c", 3.0), ("o.d", 7.0), ("o.e", 1.0), ("o.f", 2.0)]
    assert sts[3].text == "o.d = 10\n    - 3"
    assert compile_("") == [] and compile_("// nothing\n# here\n\n") == []


def test_constant_folding_keeps_left_to_right_order():
    (a, b, c, d, e) = compile_("o.a = 2 * .9\no.b = a.b * (2 * 3)\no.c = 2 + 3 + a.b\n"
                               "o.d = a.b + 2 + 3\no.e = 0 ? 1/0 : 5")
    assert a.code == 2 * 0.9
    assert b.code == ["mul", ["read", "a.b"], 6.0]
    assert c.code == ["add", 5.0, ["read", "a.b"]]
    assert d.code == ["add", ["read", "a.b"], 2.0, 3.0]   # (a + 2) + 3, not a + 5
    assert e.code == 5.0                                   # only the chosen branch matters


def test_non_finite_constants_are_left_for_run_time():
    (st,) = compile_("o.x = 1/0 * 0")
    json.dumps(statement_to_record(st), allow_nan=False)
    with pytest.raises(EvalError):
        evaluate_statement(st, {}, FRAME, TIME)
    assert scalar("1/0 > 1") == 1.0  # an intermediate inf that does not reach the result


def test_long_sum_stays_shallow():
    n = 3000
    (st,) = compile_("o.x = " + " + ".join(["a.b"] * n))
    json.dumps(statement_to_record(st))
    out = evaluate_statement(st, {"a.b": np.array([0.5])}, FRAME, TIME)
    np.testing.assert_array_equal(out, [n * 0.5] * 2)


def test_record_round_trip():
    sts = compile_(COURSE + "o.x = clamp(frame, 0, 10) > 5 ? -time : sind(a.b)")
    for st in sts:
        again = statement_from_record(json.loads(json.dumps(statement_to_record(st))))
        assert again == st
    assert statement_to_record(sts[0])["mark"] == ["rig.yaml", 103, 3]


@pytest.mark.parametrize("bad", [
    {}, {"target": "o.x", "reads": [], "code": ["bogus", 1.0], "mark": ["f", 1, 1], "text": ""},
    {"target": "o.x", "reads": [], "code": ["sin"], "mark": ["f", 1, 1], "text": ""},
    {"target": "o.x", "reads": [], "code": ["read", "a.b"], "mark": ["f", 1, 1], "text": ""},
    {"target": "o.x", "reads": [], "code": "1", "mark": ["f", 1, 1], "text": ""},
])
def test_malformed_records_are_spec_errors(bad):
    with pytest.raises(SpecError):
        statement_from_record(bad)


# -- errors and marks ---------------------------------------------------------------

@pytest.mark.parametrize("text, message, line, col", [
    ("o.x = sine(1)", "unknown function 'sine' (did you mean 'sin'?)", 1, 7),
    ("\n\no.x = 1 +\n  foo(2)", "unknown function 'foo'", 4, 3),
    ("o.x = min(1)", "function 'min' takes at least 2 arguments, got 1", 1, 7),
    ("o.x = atan2(1)", "function 'atan2' takes 2 arguments, got 1", 1, 7),
    ("o.x = sin(1, 2)", "function 'sin' takes 1 argument, got 2", 1, 7),
    ("o.x = clamp(1, 2)", "function 'clamp' takes 3 arguments, got 2", 1, 7),
    ("o.x = a.b.c", "attribute chains like 'a.b.c' are not supported (write node.attr)", 1, 10),
    ("a.b.c = 1", "attribute chains like 'a.b.c' are not supported (write node.attr)", 1, 4),
    ("o.x = 'x'", "string literals are not supported", 1, 7),
    ('o.x = "str"', "string literals are not supported", 1, 7),
    ("o.x = a[0]", "indexing is not supported", 1, 8),
    ("o.x = a.b[0]", "indexing is not supported", 1, 10),
    ("o.x = 1 < 2 < 3", "comparisons cannot be chained", 1, 13),
    ("o.x = 2 * not 1", "'not' must be parenthesised here", 1, 11),
    ("o.x = (1 + 2", "expected ')' to close '(', found end of text", 1, 13),
    ("o.x = 1 +", "expected an expression, found end of text", 1, 10),
    ("o.x = 1 2", "expected ';' or a new line after the expression, found a number", 1, 9),
    ("o.x = 1 ? 2", "expected ':' in 'condition ? a : b', found end of text", 1, 12),
    ("let k = 1\nlet k = 2", "local 'k' is already defined (line 101)", 2, 5),
    ("float $k = 1\nlet k = 2", "local 'k' is already defined (line 101)", 2, 5),
    ("o.x = k\nlet k = 1", "unknown name 'k'", 1, 7),
    ("o.x = $q", "local '$q' is not defined (locals must be defined before use)", 1, 7),
    ("o.x = fram", "unknown name 'fram' (did you mean 'frame'?)", 1, 7),
    ("o.x = sin", "'sin' is a function; call it as sin(...)", 1, 7),
    ("frame = 1", "cannot assign to 'frame'", 1, 1),
    ("let frame = 1", "'frame' is a read-only built-in variable", 1, 5),
    ("let max = 1", "'max' is a function name and cannot be a local", 1, 5),
    ("let k = 1\nk = 2", "local 'k' is already defined (line 101); locals cannot be reassigned", 2, 1),
    ("o.x += 1", "compound assignment '+=' is not supported; write 'o.x = o.x + ...'", 1, 5),
    ("o.x == 1", "expected '=' after 'o.x', found '=='", 1, 5),
    ("o.x = 1e999", "number '1e999' is too large", 1, 7),
    ("o.x = 2x", "malformed number '2x'", 1, 7),
    ("o.x = 1.5.3", "malformed number '1.5.3'", 1, 7),
    ("o.x = a.5", "expected an attribute name after 'a.'", 1, 9),
    ("o.x = @", "unexpected character '@'", 1, 7),
    ("o.x = 1 & 2", "unexpected '&' (did you mean '&&'?)", 1, 9),
    ("o.x = frame(1)", "'frame' is not a function", 1, 7),
    ("o.x = 1 = 2", "(did you mean '=='?)", 1, 9),
    ("sin(1)", "expected a statement", 1, 1),
    ("o.x = 1\n\no.x = 2", "'o.x' is assigned twice in this block (line 101 and line 103)", 3, 1),
])
def test_error_messages_and_marks(text, message, line, col):
    err = error_of(text)
    assert message in err.message
    assert err.mark == Mark("rig.yaml", line + 100, col + 2)


def test_eval_error_names_target_value_and_first_frame():
    (st,) = compile_("\n o.x = sqrt(a.b)")
    frames = np.array([10.0, 11.0, 12.5])
    env = {"a.b": np.array([4.0, -1.0, -9.0])}
    with pytest.raises(EvalError) as info:
        evaluate_statement(st, env, frames, frames / 24)
    assert info.value.message == "expression for o.x produced a non-finite value (nan) at frame 11"
    assert info.value.mark == Mark("rig.yaml", 102, 4)
    for expr, shown, frame in [("1 / a.b", "inf", "12.5"), ("log(a.b)", "-inf", "12.5")]:
        (st,) = compile_(f"o.x = {expr}")
        with pytest.raises(EvalError, match=re.escape(f"({shown}) at frame {frame}")):
            evaluate_statement(st, {"a.b": np.array([1.0, 2.0, 0.0])}, frames, frames)


def test_ternary_only_checks_the_chosen_value():
    env = {"a.b": np.array([4.0, -1.0])}
    np.testing.assert_array_equal(value("a.b > 0 ? sqrt(a.b) : 0", env), [2.0, 0.0])


# -- limits and hostile input ------------------------------------------------------

HOSTILE = [
    "__import__('os').system('id')",
    "o.x = __import__('os').system('id')",
    "().__class__",
    "o.x = ().__class__",
    "o.x = ().__class__.__bases__[0]",
    "a.b.c",
    "o.x = a.b.c",
    '"str"',
    "'x'",
    "o.x = lambda: 1",
    "o.x = [1, 2]",
    "o.x = {}",
    "o.x = exec('1')",
    "o.x = eval",
    "o.x = a if b else c",
    "import os",
    "o.x = 1; __builtins__",
    "a" * 1_000_000,
    "o.x = 1;\n" * 125_000,
    "o.x = " + "(" * 10_000 + "1" + ")" * 10_000,
    "o.x = " + "-" * 10_000 + "1",
    "o.x = " + "sin(" * 10_000 + "1" + ")" * 10_000,
    "o.x = " + "2 ** " * 10_000 + "1",
    "o.x = " + "1 ? " * 10_000 + "1" + " : 1" * 10_000,
]


@pytest.mark.parametrize("text", HOSTILE, ids=lambda t: t[:30])
def test_hostile_input_is_rejected_quickly(text):
    def strict(node, attr, mark):
        if node not in ("o", "a"):
            raise SpecError(f"unknown node '{node}'", mark)
        return f"{node}.{attr}"
    # CPU time of this thread, not wall time: a guard against super-linear parsing that a
    # loaded machine (other processes on the cores) does not trip
    start = time.thread_time()
    with pytest.raises(SpecError):
        compile_block(text, source_map, strict, strict)
    assert time.thread_time() - start < 1.0


def test_python_attribute_names_are_only_names():
    # `a.__class__` is an ordinary node.attr reference handed to the resolver, nothing more
    (st,) = compile_("o.x = a.__class__")
    assert st.reads == ("a.__class__",)


def test_no_eval_exec_compile_or_ast_in_the_package():
    package = Path(__file__).resolve().parents[1] / "rigc" / "expr"
    pattern = re.compile(r"(?<![\w.])(eval|exec|compile)\s*\(|\bimport ast\b|\bfrom ast\b|__import__")
    for path in package.glob("*.py"):
        assert not pattern.search(path.read_text()), path


def test_non_text_is_a_spec_error():
    for bad in (None, 5, b"o.x = 1", ["o.x = 1"]):
        with pytest.raises(SpecError, match="expressions must be text"):
            compile_block(bad, source_map, slot, slot)


def test_text_length_limit():
    ok = "o.x = 1" + " " * (MAX_TEXT_CHARS - 7)
    assert len(compile_(ok)) == 1
    err = error_of(ok + " ")
    assert "too long" in err.message


def test_nesting_limit():
    assert scalar("(" * (MAX_DEPTH - 2) + "1" + ")" * (MAX_DEPTH - 2)) == 1
    assert "nested too deeply" in error_of("o.x = " + "(" * MAX_DEPTH + "1" + ")" * MAX_DEPTH).message


def test_nesting_limit_applies_after_inlining_locals():
    text = "let k0 = a.b\n" + "".join(f"let k{i + 1} = k{i} * a.b + 1\n" for i in range(MAX_DEPTH))
    assert "nested too deeply" in error_of(text).message


def test_locals_cannot_blow_up_exponentially():
    text = "let k0 = a.b * a.b\n" + "".join(f"let k{i + 1} = k{i} * k{i}\n" for i in range(40))
    start = time.perf_counter()
    assert "too large" in error_of(text + "o.x = k40").message
    assert time.perf_counter() - start < 1.0


def test_statement_and_token_limits():
    many = "".join(f"n{i}.x = 1\n" for i in range(MAX_STATEMENTS + 1))
    err = error_of(many)
    assert "too many statements" in err.message and err.mark.line == MAX_STATEMENTS + 101
    long_ = "o.x = " + "+".join(["1"] * (MAX_TOKENS // 2 + 1))
    assert "more than 10000 tokens" in error_of(long_).message
