"""Quaternion rotation curves as base values of rotate channels (rigc.kernels.quat_curve).

A node with `rotateInterpolation: quaternion` keeps its rotate channels, in degrees
in its rotateOrder, as every node does: transforms, constraints, IK, expressions and
`--joints` read them unchanged. This op writes them (or their `@base` slots when a
blending driver such as an orient constraint or IK takes the whole rotation) from
one quaternion curve per node: slerp (or step, or glTF's normalised Hermite) at each
frame, then the principal-branch Euler decomposition (middle angle in [-90°, 90°],
the others in [-180°, 180°]). rigc.kernels.rotation.matrix_to_euler rebuilds the
rotation to ~1e-15 even at gimbal lock, so the detour through Euler angles costs
no precision that matters (tests/test_quaternion_curves.py measures it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import EvalContext, Op
from rigc.kernels.quat_curve import SlerpBank, evaluate_quat_curve, quat_curve_from_arrays
from rigc.kernels.rotation import matrix_to_euler, quat_to_matrix


@dataclass
class QuaternionCurvesOp(Op):
    """N nodes' rotate channels from their quaternion curves.

    outputs: 3 per node, (rotateX, rotateY, rotateZ) slots in node order; curves:
    quat_curve_to_arrays records; rotate_orders: (N,) each node's rotateOrder.
    """

    OPCODE = "quaternionCurves"
    curves: list = field(default_factory=list)
    rotate_orders: list = field(default_factory=list)

    def problems(self) -> list[str]:
        if len(self.outputs) != 3 * len(self.curves) or \
                len(self.rotate_orders) != len(self.curves):
            return [f"{len(self.curves)} curves and {len(self.rotate_orders)} rotate orders "
                    f"for {len(self.outputs)} outputs (3 per curve)"]
        return []

    def build_runtime(self) -> tuple[list, np.ndarray, SlerpBank]:
        """(the curves, which of them slerp (N,) bool, those in one SlerpBank)."""
        curves = [quat_curve_from_arrays(c) for c in self.curves]
        slerps = np.array([c.interpolation == "linear" and c.times.size > 1 for c in curves],
                          dtype=bool)
        return curves, slerps, SlerpBank([c for c, s in zip(curves, slerps) if s])

    def run(self, env, ctx: EvalContext) -> None:
        curves, slerps, bank = self.state()
        frames = np.asarray(ctx.frames, dtype=np.float64).reshape(-1)
        quats = np.empty((len(curves), frames.size, 4))  # (N, F, 4)
        if slerps.any():
            quats[slerps] = bank.evaluate(frames)
        for n in np.flatnonzero(~slerps):
            quats[n] = evaluate_quat_curve(curves[n], frames)
        mats = quat_to_matrix(quats)  # (N, F, 3, 3)
        orders = np.array(self.rotate_orders)
        for order in dict.fromkeys(self.rotate_orders):
            members = np.flatnonzero(orders == order)
            degrees = np.degrees(matrix_to_euler(mats[members], order))  # (n, F, 3)
            for n, angles in zip(members, degrees):
                for axis in range(3):
                    env[self.outputs[3 * n + axis]] = np.ascontiguousarray(angles[:, axis])
