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
class Primitive:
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


OPS: dict[str, Primitive] = {
    # operators
    "neg": Primitive(1, 1, np.negative),
    "not": Primitive(1, 1, _bool(lambda x: x == 0)),
    "add": Primitive(2, None, _chain(np.add)),
    "mul": Primitive(2, None, _chain(np.multiply)),
    "div": Primitive(2, None, _chain(np.divide)),
    "fmod": Primitive(2, None, _chain(np.fmod)),
    "pow": Primitive(2, 2, np.power),
    "lt": Primitive(2, 2, _bool(np.less)),
    "le": Primitive(2, 2, _bool(np.less_equal)),
    "gt": Primitive(2, 2, _bool(np.greater)),
    "ge": Primitive(2, 2, _bool(np.greater_equal)),
    "eq": Primitive(2, 2, _bool(np.equal)),
    "ne": Primitive(2, 2, _bool(np.not_equal)),
    "and": Primitive(2, None, _bool(lambda *a: reduce(np.logical_and, [x != 0 for x in a]))),
    "or": Primitive(2, None, _bool(lambda *a: reduce(np.logical_or, [x != 0 for x in a]))),
    "where": Primitive(3, 3, lambda c, a, b: np.where(c != 0, a, b)),
    # functions (radians unless the name ends in d)
    "sin": Primitive(1, 1, np.sin),
    "cos": Primitive(1, 1, np.cos),
    "tan": Primitive(1, 1, np.tan),
    "asin": Primitive(1, 1, np.arcsin),
    "acos": Primitive(1, 1, np.arccos),
    "atan": Primitive(1, 1, np.arctan),
    "atan2": Primitive(2, 2, np.arctan2),
    "sind": Primitive(1, 1, lambda x: np.sin(np.deg2rad(x))),
    "cosd": Primitive(1, 1, lambda x: np.cos(np.deg2rad(x))),
    "tand": Primitive(1, 1, lambda x: np.tan(np.deg2rad(x))),
    "asind": Primitive(1, 1, lambda x: np.rad2deg(np.arcsin(x))),
    "acosd": Primitive(1, 1, lambda x: np.rad2deg(np.arccos(x))),
    "atand": Primitive(1, 1, lambda x: np.rad2deg(np.arctan(x))),
    "atan2d": Primitive(2, 2, lambda y, x: np.rad2deg(np.arctan2(y, x))),
    "deg": Primitive(1, 1, np.rad2deg),
    "rad": Primitive(1, 1, np.deg2rad),
    "abs": Primitive(1, 1, np.abs),
    "sign": Primitive(1, 1, np.sign),
    "min": Primitive(2, None, _chain(np.minimum)),
    "max": Primitive(2, None, _chain(np.maximum)),
    "clamp": Primitive(3, 3, lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi)),
    "lerp": Primitive(3, 3, _lerp),
    "smoothstep": Primitive(3, 3, _smoothstep),
    "linstep": Primitive(3, 3, _ramp),
    "sqrt": Primitive(1, 1, np.sqrt),
    "exp": Primitive(1, 1, np.exp),
    "log": Primitive(1, 1, np.log),
    "floor": Primitive(1, 1, np.floor),
    "ceil": Primitive(1, 1, np.ceil),
    "round": Primitive(1, 1, _round),
}

_USER_ARITY = {"fmod": (2, 2)}
_OPERATOR_ONLY = {"neg", "not", "add", "mul", "div", "lt", "le", "gt", "ge", "eq", "ne", "and", "or", "where"}

FUNCTIONS: dict[str, tuple[int, int | None]] = {
    name: _USER_ARITY.get(name, (op.min_args, op.max_args))
    for name, op in OPS.items()
    if name not in _OPERATOR_ONLY
}
"""Functions callable by name in expressions -> (min_args, max_args); the opcode is the name."""
