"""rigc's expression language: parsed by our own code (never eval), compiled to numpy.

A block is a sequence of statements, each ended by ';' or a line break (a statement
continues on the next line when that line starts with a binary operator or ':', or
inside parentheses). Comments run from '//' or '#' to the end of the line::

    // wrist twist
    let k = 2 * .9;                         # a local (also: float $k = 2 * .9;)
    twist_1.rotateX = wrist_half.rotateX * k;
    ikHandle2.twist = (HRR_armJARt_2.rotateX * -2) *.75 ;

Statements
    `node.attr = expr` writes an attribute (node and attr are [A-Za-z_][A-Za-z0-9_]*,
    exactly one dot). `let name = expr` / `float $name = expr` defines a local; the '$'
    is optional and ignored, so `$k` and `k` name the same local. Locals are inlined
    where used, so every compiled statement is self-contained; a local must be defined
    before use and cannot be redefined. Two statements writing one attribute is an error.

Values
    Numbers `2`, `.75`, `2.`, `1e-3`, `2.5E+2`; `node.attr`; locals; read-only `frame`
    and `time` (seconds). Everything is float64; booleans are 1.0/0.0 and any nonzero
    value (nan included) is true.

Operators, loosest first
    ====================  =================================  ==========================
    ``c ? a : b``         conditional, both branches run      right-assoc
    ``or`` ``||``         1.0 if either is nonzero            left
    ``and`` ``&&``        1.0 if both are nonzero             left
    ``not``               prefix, Python's level:             ``not a < b`` = not (a<b)
    ``< <= > >= == !=``   1.0/0.0, exact float compare        no chaining (a<b<c: error)
    ``+ -``                                                   left
    ``* / %``             % is fmod: sign of the dividend     left
    ``- + !``             prefix (``!`` is C's not)           ``!a < b`` = (!a) < b
    ``** ^``              power, both spellings               right-assoc
    ====================  =================================  ==========================

    As in Python, power binds tighter than a unary minus on its left and accepts one on
    its right: ``-2**2`` is -4, ``2**-1`` is 0.5, ``2**3**2`` is 512. `not` is only
    allowed where a Python `not` could appear (``a * not b`` is an error: write
    ``a * (not b)`` or ``a * !b``).

Functions (angles in radians; the `d` forms use degrees)
    sin cos tan asin acos atan atan2(y, x), sind cosd tand asind acosd atand atan2d(y, x),
    deg(x) rad(x), abs sign, min max (2 or more arguments), clamp(x, lo, hi) =
    min(max(x, lo), hi) (note: MEL's clamp takes (lo, hi, x)), lerp(a, b, t) =
    (1-t) a + t b, linstep(e0, e1, x) (the clamped ramp) and smoothstep(e0, e1, x) (its
    3t²-2t³), both a step at e0 when e0 == e1, sqrt exp log (natural) pow(x, y) floor
    ceil round (half away from zero) fmod(x, y).

Compilation
    Code is a plain JSON tree (see `statement`): constants are folded at compile time
    when the result is finite; `a + b - c` is one n-ary add (of a, b, -c) evaluated left
    to right, so folding never reorders arithmetic. Limits are in `limits`: exceeding one
    is a SpecError. Evaluation rules are in `evaluate`.

Errors
    Every compile error is a SpecError located by `source_map(line, col)` at the offending
    token; a non-finite result at run time is an EvalError naming the target and frame.
"""

from rigc.expr.compiler import compile_block
from rigc.expr.evaluate import evaluate_statement
from rigc.expr.limits import (MAX_BLOCK_NODES, MAX_DEPTH, MAX_NODES, MAX_STATEMENTS, MAX_TEXT_CHARS,
                              MAX_TOKENS)
from rigc.expr.statement import SourceMap, Statement, statement_from_record, statement_to_record

__all__ = [
    "compile_block", "evaluate_statement", "Statement", "SourceMap",
    "statement_to_record", "statement_from_record",
    "MAX_TEXT_CHARS", "MAX_DEPTH", "MAX_STATEMENTS", "MAX_TOKENS", "MAX_NODES", "MAX_BLOCK_NODES",
]
