"""Cone reader and RBF driver ops (spec and semantics: rigc.nodes.pose_readers).
scipy.interpolate is imported lazily, when an RBF is first fitted."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Op


@dataclass
class ConeReaderOp(Op):
    """inputs: the node's world matrix [, the space's]; outputs: angle (degrees), weight."""

    OPCODE = "coneReader"
    axis: int = 0
    target: np.ndarray = None  # (3,) unit, in the space's frame
    cone: float = 90.0  # degrees
    smooth: bool = True

    def run(self, env, ctx) -> None:
        world = env[self.inputs[0]]
        v = world[:, :3, self.axis]
        if len(self.inputs) > 1:
            # pinv: the inverse, and finite even for a zero-scaled space
            v = (np.linalg.pinv(env[self.inputs[1]][:, :3, :3]) @ v[..., None])[..., 0]
        angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(v, self.target), axis=-1),
                                      v @ self.target))
        x = np.clip(1.0 - angle / self.cone, 0.0, 1.0)
        env[self.outputs[0]] = angle
        env[self.outputs[1]] = x * x * (3.0 - 2.0 * x) if self.smooth else x


def interpolator(centres, values, kernel: str, epsilon: float, smoothing: float):
    """The RBF fit (lowering fits it once too, to reject poses it cannot interpolate)."""
    from scipy.interpolate import RBFInterpolator

    return RBFInterpolator(centres, values, kernel=kernel, epsilon=epsilon, smoothing=smoothing)


@dataclass
class RbfOp(Op):
    """inputs: the driver attributes; outputs: the driven ones."""

    OPCODE = "rbfDriver"
    centres: np.ndarray = None  # (P, D)
    values: np.ndarray = None  # (P, M)
    kernel: str = "thin_plate_spline"
    epsilon: float = 1.0
    smoothing: float = 0.0
    clip: list = None  # [low, high] or None

    def build_runtime(self):
        return interpolator(self.centres, self.values, self.kernel, self.epsilon, self.smoothing)

    def run(self, env, ctx) -> None:
        x = np.stack(np.broadcast_arrays(*[np.atleast_1d(env[s]) for s in self.inputs]), axis=-1)
        y = self.state()(x)
        if self.clip is not None:
            y = np.clip(y, *self.clip)
        for k, slot in enumerate(self.outputs):
            env[slot] = y[:, k]
