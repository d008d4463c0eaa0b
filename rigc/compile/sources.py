"""Base values of attributes: static values and animation curves, in one op."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import EvalContext, Op
from rigc.kernels.curve import curve_from_arrays, evaluate_curve


@dataclass
class AttributeSourcesOp(Op):
    """Writes every attribute's base value; `--set` overrides replace them here.

    Static values are written with a frame axis of length 1 (constants are
    broadcast, never repeated per frame).
    """

    KIND = "attributeSources"
    const_values: np.ndarray = None  # (C,) for outputs[:C]
    curves: list = field(default_factory=list)  # curve arrays for outputs[C:]

    def run(self, env, ctx: EvalContext) -> None:
        count = len(self.const_values)
        over = ctx.overrides
        for slot, value in zip(self.outputs[:count], self.const_values):
            env[slot] = np.array([over.get(slot, value)], dtype=np.float64)
        if not hasattr(self, "_curves"):
            self._curves = [curve_from_arrays(c) for c in self.curves]
        for slot, curve in zip(self.outputs[count:], self._curves):
            if slot in over:
                env[slot] = np.array([over[slot]], dtype=np.float64)
            else:
                env[slot] = evaluate_curve(curve, ctx.frames)
