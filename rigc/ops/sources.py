"""Base values of attributes: static values and animation curves, in one op
(built by rigc.compile.compiler)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import EvalContext, Op
from rigc.kernels import skin_fast
from rigc.kernels.curve import curve_from_arrays
from rigc.kernels.curve_bank import CurveBank


@dataclass
class AttributeSourcesOp(Op):
    """Writes every attribute's base value; `--set` overrides replace them here.

    Static values are written with a frame axis of length 1 (constants are
    broadcast, never repeated per frame). Curves are evaluated together, as one
    CurveBank (a few array operations for all of them).
    """

    OPCODE = "attributeSources"
    const_values: np.ndarray = None  # (C,) for outputs[:C]
    curves: list = field(default_factory=list)  # curve arrays for outputs[C:]

    # curve-frames from which a call without a decision (EvalContext.fast None) takes the
    # compiled curve kernel (rigc.kernels.curve_jit): ≈ 0.4 s of the numpy path
    MIN_WORK = 1 << 22

    def problems(self) -> list[str]:
        values = np.asarray(self.const_values)
        if values.ndim != 1 or len(values) + len(self.curves) != len(self.outputs):
            return [f"{values.shape} values and {len(self.curves)} curves for "
                    f"{len(self.outputs)} outputs"]
        return []

    def build_runtime(self) -> tuple[CurveBank, np.ndarray]:
        """(the curves as one CurveBank, the constants as a read-only (C, 1) column)."""
        consts = np.array(self.const_values, dtype=np.float64).reshape(-1, 1)
        consts.setflags(write=False)  # shared by every chunk: nobody may write
        return CurveBank([curve_from_arrays(c) for c in self.curves]), consts

    def run(self, env, ctx: EvalContext) -> None:
        count = len(self.const_values)
        over = ctx.overrides
        bank, consts = self.state()
        for slot, value in zip(self.outputs[:count], consts):
            env[slot] = np.array([over[slot]], dtype=np.float64) if slot in over else value
        compiled = skin_fast.use_fast(len(self.curves), len(ctx.frames), ctx.fast,
                                      self.MIN_WORK)
        values = bank.evaluate(ctx.frames, compiled) if self.curves else ()
        for slot, row in zip(self.outputs[count:], values):
            env[slot] = np.array([over[slot]], dtype=np.float64) if slot in over else row
