"""The twist-distribution op (spec and semantics: rigc.nodes.twist)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels.rotation import euler_to_matrix, quat_from_matrix, swing_twist, unwrap_near


@dataclass
class TwistOp(Op):
    """inputs: the driver's rotate (3) and rotateAxis (3) channels; outputs: twist, joints."""

    OPCODE = "twistDistribution"
    rotate_order: str = "xyz"
    axis: int = 0
    reference: np.ndarray = None  # (3,3) R0
    rest_channel: float = 0.0  # degrees, subtracted from the channel for the branch hint
    multipliers: np.ndarray = None  # (J,)

    def problems(self) -> list[str]:
        if (len(self.inputs) != 6 or np.shape(self.reference) != (3, 3) or self.axis not in (0, 1, 2)
                or len(self.multipliers) != len(self.outputs) - 1):
            return ["its inputs, reference, axis or multipliers do not match its outputs"]
        return []

    def run(self, env, ctx) -> None:
        vals = [env[s] for s in self.inputs]
        rotate = np.stack(np.broadcast_arrays(*vals[:3]), axis=-1)
        rotate_axis = np.stack(np.broadcast_arrays(*vals[3:6]), axis=-1)
        ra = euler_to_matrix(np.radians(rotate_axis), "xyz")
        relative = (np.swapaxes(ra, -1, -2) @ self.reference.T
                    @ euler_to_matrix(np.radians(rotate), self.rotate_order) @ ra)
        _, angle = swing_twist(quat_from_matrix(relative), np.eye(3)[self.axis])
        hint = np.radians(rotate[..., self.axis] - self.rest_channel)
        twist = np.degrees(unwrap_near(angle, hint))
        env[self.outputs[0]] = twist
        for slot, k in zip(self.outputs[1:], self.multipliers):
            env[slot] = k * twist
