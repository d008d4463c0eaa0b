"""The set-driven-keys op (spec and semantics: rigc.nodes.driven_keys)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels.curve import curve_from_arrays, evaluate_curve


@dataclass
class DrivenKeysOp(Op):
    """inputs: one driver per curve; output: the sum of the curves at the drivers' values."""

    OPCODE = "drivenKeys"
    curves: list = field(default_factory=list)

    def build_runtime(self) -> list:
        return [curve_from_arrays(c) for c in self.curves]

    def run(self, env, ctx) -> None:
        total = None
        for slot, curve in zip(self.inputs, self.state()):
            value = evaluate_curve(curve, np.atleast_1d(env[slot]))
            total = value if total is None else total + value
        env[self.outputs[0]] = total
