"""Evaluate compiled expression code over a batch of frames, vectorised with numpy.

Rules:
- Arithmetic is IEEE float64 under `np.errstate(all="ignore")`: 1/0 is inf, sqrt(-1)
  is nan, no warnings or exceptions mid-expression.
- Every operand is evaluated, including both branches of `c ? a : b` (np.where); only the
  chosen value reaches the result.
- After a statement is computed, a non-finite value anywhere in it raises EvalError naming
  the target, the value and the first offending frame. An intermediate inf that does not
  reach the result (e.g. `1/0 > 1`, which is 1.0) is fine.
- Inputs of shape (1,) (constants) broadcast against (F,); the result is always a fresh
  (F,) float64 array.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from rigc.errors import EvalError
from rigc.expr.functions import OPS
from rigc.expr.statement import Statement


def evaluate_statement(stmt_or_code: Statement | object, env: Mapping[str, np.ndarray],
                       frame: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Values of a statement (or bare code) at each frame: (F,) float64, always finite.

    `env[slot]` has shape (F,) or (1,); `frame` and `time` (seconds) have shape (F,).
    """
    if isinstance(stmt_or_code, Statement):
        code, target, mark = stmt_or_code.code, stmt_or_code.target, stmt_or_code.mark
    else:
        code, target, mark = stmt_or_code, "<expression>", None
    frame = np.asarray(frame, dtype=np.float64)
    time = np.asarray(time, dtype=np.float64)
    with np.errstate(all="ignore"):
        value = _run(code, env, frame, time)
    out = np.array(np.broadcast_to(value, frame.shape), dtype=np.float64)
    bad = ~np.isfinite(out)
    if bad.any():
        i = int(np.argmax(bad))
        raise EvalError(f"expression for {target} produced a non-finite value ({out[i]}) "
                        f"at frame {_frame_text(frame[i])}", mark)
    return out


def _run(code: object, env: Mapping[str, np.ndarray], frame: np.ndarray, time: np.ndarray):
    if type(code) is list:
        op = code[0]
        if op == "read":
            return np.asarray(env[code[1]], dtype=np.float64)
        if op == "frame":
            return frame
        if op == "time":
            return time
        return OPS[op].impl(*[_run(arg, env, frame, time) for arg in code[1:]])
    return np.float64(code)


def _frame_text(f: float) -> str:
    return str(int(f)) if float(f).is_integer() else repr(float(f))
