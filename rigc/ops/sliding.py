"""Skin-sliding ops: the bone proxy surface and the sliding simulation (spec and
semantics: rigc.nodes.sliding)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Op
from rigc.evaluate.simulation import SimulationOp
from rigc.kernels import flesh
from rigc.ops.jiggle import blend


@dataclass
class BoneProxyOp(Op):
    """inputs: the bone's and its end's world matrices; output: proxy points (F, S, 3)."""

    OPCODE = "boneProxy"
    local: np.ndarray = None  # (S, 3) capsule points in the bone frame at rest
    rest_length: float = 1.0

    def run(self, env, ctx) -> None:
        joint, end = np.broadcast_arrays(env[self.inputs[0]], env[self.inputs[1]])
        origin, rot, length = flesh.bone_frames(joint, end)
        pts = flesh.stretch_along_bone(self.local, self.rest_length, length)
        env[self.outputs[0]] = origin[:, None] + np.einsum("fij,fsj->fsi", rot, pts)


@dataclass
class SlidingOp(SimulationOp):
    """inputs: goal points, envelope, surface points. Stored per frame: x - goal (R, 3)."""

    OPCODE = "skinSliding"
    region: np.ndarray = None  # (R,)
    weights: np.ndarray = None  # (R,)
    faces: np.ndarray = None  # (M, 3) surface triangles
    relax_time: float = 0.1
    vertex_count: int = 0

    def _kernel(self, dt: float) -> flesh.SlideKernel:
        h = dt / self.substeps
        alpha = 1.0 - np.exp(-h / self.relax_time) if self.relax_time > 0 else 1.0
        return flesh.SlideKernel(faces=np.asarray(self.faces, dtype=np.int64),
                                 substeps=self.substeps, alpha=float(alpha),
                                 region=np.asarray(self.region, dtype=np.int64))

    def _surface(self, inputs, count: int) -> np.ndarray:
        s = inputs[self.inputs[2]]
        return np.broadcast_to(s, (count,) + s.shape[1:])

    def stepped_inputs(self):
        return (self.inputs[0], self.inputs[2])

    def rest_state(self, inputs):
        return {"u": np.zeros((1, len(self.region), 3))}

    def initial(self, inputs):
        goal = inputs[self.inputs[0]]
        return self._kernel(1.0).initial(goal[0], self._surface(inputs, 1)[0])

    def step(self, state, inputs, dt, fast=None):
        goal = inputs[self.inputs[0]]
        offsets, new = self._kernel(dt).advance(state, goal, self._surface(inputs, len(goal)))
        return {"u": offsets}, new

    def apply(self, inputs, stored):
        return {self.outputs[0]: blend(inputs[self.inputs[0]], inputs[self.inputs[1]],
                                       self.region, self.weights, stored["u"],
                                       self.vertex_count)}
