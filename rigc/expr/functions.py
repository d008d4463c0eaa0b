"""Operations of compiled expressions: one numpy implementation each.

The same table serves the constant folder (on float64 scalars) and the evaluator
(on (F,) arrays), so folded and run-time results agree bit for bit. Callers wrap
calls in `np.errstate(all="ignore")`; results follow IEEE (inf/nan, no exceptions).
Booleans are float64 1.0/0.0; any nonzero value (including nan) is true.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import reduce
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Op:
    """An operation: arity bounds (`max_args` None = variadic) and its numpy implementation."""

    min_args: int
    max_args: int | None
    impl: Callable[..., object]


def _chain(ufunc: np.ufunc) -> Callable[..., object]:
    """Left fold, so `["add", a, b, c]` means (a + b) + c exactly."""
    return lambda *args: reduce(ufunc, args)


def _bool(fn: Callable[..., object]) -> Callable[..., object]:
    return lambda *args: np.asarray(fn(*args), dtype=np.float64)


def _ramp(e0, e1, x):
    """(x - e0) / (e1 - e0) clamped to [0, 1]; a step at e0 (0 below, 1 at or above) when e0 == e1."""
    d = e1 - e0
    t = np.where(d == 0, np.where(x < e0, 0.0, 1.0), (x - e0) / d)
    return np.clip(t, 0.0, 1.0)


def _smoothstep(e0, e1, x):
    t = _ramp(e0, e1, x)
    return t * t * (3.0 - 2.0 * t)


def _round(x):
    """Half away from zero, like C's round() and MEL (numpy's own rounds half to even)."""
    a = np.abs(x)
    f = np.floor(a)
    return np.copysign(f + (a - f >= 0.5), x)


def _lerp(a, b, t):
    """(1 - t) a + t b: exactly a at t = 0 and exactly b at t = 1."""
    return (1.0 - t) * a + t * b


OPS: dict[str, Op] = {
    # operators
    "neg": Op(1, 1, np.negative),
    "not": Op(1, 1, _bool(lambda x: x == 0)),
    "add": Op(2, None, _chain(np.add)),
    "mul": Op(2, None, _chain(np.multiply)),
    "div": Op(2, None, _chain(np.divide)),
    "fmod": Op(2, None, _chain(np.fmod)),
    "pow": Op(2, 2, np.power),
    "lt": Op(2, 2, _bool(np.less)),
    "le": Op(2, 2, _bool(np.less_equal)),
    "gt": Op(2, 2, _bool(np.greater)),
    "ge": Op(2, 2, _bool(np.greater_equal)),
    "eq": Op(2, 2, _bool(np.equal)),
    "ne": Op(2, 2, _bool(np.not_equal)),
    "and": Op(2, None, _bool(lambda *a: reduce(np.logical_and, [x != 0 for x in a]))),
    "or": Op(2, None, _bool(lambda *a: reduce(np.logical_or, [x != 0 for x in a]))),
    "where": Op(3, 3, lambda c, a, b: np.where(c != 0, a, b)),
    # functions (radians unless the name ends in d)
    "sin": Op(1, 1, np.sin),
    "cos": Op(1, 1, np.cos),
    "tan": Op(1, 1, np.tan),
    "asin": Op(1, 1, np.arcsin),
    "acos": Op(1, 1, np.arccos),
    "atan": Op(1, 1, np.arctan),
    "atan2": Op(2, 2, np.arctan2),
    "sind": Op(1, 1, lambda x: np.sin(np.deg2rad(x))),
    "cosd": Op(1, 1, lambda x: np.cos(np.deg2rad(x))),
    "tand": Op(1, 1, lambda x: np.tan(np.deg2rad(x))),
    "asind": Op(1, 1, lambda x: np.rad2deg(np.arcsin(x))),
    "acosd": Op(1, 1, lambda x: np.rad2deg(np.arccos(x))),
    "atand": Op(1, 1, lambda x: np.rad2deg(np.arctan(x))),
    "atan2d": Op(2, 2, lambda y, x: np.rad2deg(np.arctan2(y, x))),
    "deg": Op(1, 1, np.rad2deg),
    "rad": Op(1, 1, np.deg2rad),
    "abs": Op(1, 1, np.abs),
    "sign": Op(1, 1, np.sign),
    "min": Op(2, None, _chain(np.minimum)),
    "max": Op(2, None, _chain(np.maximum)),
    "clamp": Op(3, 3, lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi)),
    "lerp": Op(3, 3, _lerp),
    "smoothstep": Op(3, 3, _smoothstep),
    "linstep": Op(3, 3, _ramp),
    "sqrt": Op(1, 1, np.sqrt),
    "exp": Op(1, 1, np.exp),
    "log": Op(1, 1, np.log),
    "floor": Op(1, 1, np.floor),
    "ceil": Op(1, 1, np.ceil),
    "round": Op(1, 1, _round),
}

_USER_ARITY = {"fmod": (2, 2)}
_OPERATOR_ONLY = {"neg", "not", "add", "mul", "div", "lt", "le", "gt", "ge", "eq", "ne", "and", "or", "where"}

FUNCTIONS: dict[str, tuple[int, int | None]] = {
    name: _USER_ARITY.get(name, (op.min_args, op.max_args))
    for name, op in OPS.items()
    if name not in _OPERATOR_ONLY
}
"""Functions callable by name in expressions -> (min_args, max_args); the opcode is the name."""
