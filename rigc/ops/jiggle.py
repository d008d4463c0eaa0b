"""The jiggle simulation op and the blend of a simulated offset onto its goal, shared
with skin sliding (spec and semantics: rigc.nodes.jiggle)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.simulation import SimulationOp
from rigc.kernels import flesh


@dataclass
class JiggleOp(SimulationOp):
    """inputs: goal points, envelope. Stored per frame: u (R, 3), the jiggle offset
    before the weight and envelope."""

    OPCODE = "jiggle"
    region: np.ndarray = None  # (R,) vertex indices
    weights: np.ndarray = None  # (R,)
    u_limit: np.ndarray = None  # (R,) bound on |u| (inf: none)
    stiffness: float = 400.0
    damping: float = 10.0
    mass: float = 1.0
    gravity: np.ndarray = None  # (3,)
    vertex_count: int = 0
    patch: np.ndarray = None  # volume patch: vertices (P,), faces (Fp,3), region in patch (R,)
    patch_faces: np.ndarray = None
    patch_region: np.ndarray = None
    preserve_volume: bool = True
    rest_volume: float = 1.0  # the closed mesh's enclosed volume at rest

    def kernel_work(self) -> dict[str, int]:
        """Jiggled vertices × substeps (rigc.kernels.flesh_jit compiles the step)."""
        return {"jiggle": len(self.region) * self.substeps}

    def _kernel(self, dt: float) -> flesh.JiggleKernel:
        kernels = self.state().kernels
        if dt in kernels:
            return kernels[dt]
        volume = None
        if self.preserve_volume:
            volume = flesh.VolumePatch.from_local(self.patch, self.patch_faces,
                                                  self.patch_region)
        every = len(self.region) == self.vertex_count
        kernel = flesh.JiggleKernel(
            phi=flesh.oscillator_transition(self.stiffness, self.damping, self.mass,
                                            dt / self.substeps),
            substeps=self.substeps, weights=np.asarray(self.weights, dtype=np.float64),
            u_limit=np.asarray(self.u_limit, dtype=np.float64),
            gravity_offset=np.asarray(self.gravity, dtype=np.float64) * self.mass / self.stiffness,
            region=None if every else self.region, volume=volume,
            volume_scale=abs(self.rest_volume))
        kernels[dt] = kernel
        return kernel

    def stepped_inputs(self):
        return (self.inputs[0],)

    def rest_state(self, inputs):
        return {"u": np.zeros((1, len(self.region), 3))}

    def initial(self, inputs):
        return flesh.JiggleKernel.initial(len(self.region))

    def step(self, state, inputs, dt, fast=None):
        """The compiled kernel (rigc.kernels.flesh_jit) when the evaluation's path is the
        compiled one (fast True: numba is there), else the numpy reference."""
        goal = inputs[self.inputs[0]]
        offsets, new = self._kernel(dt).advance(state, goal, 1.0 / dt, compiled=fast is True)
        return {"u": offsets}, new

    def apply(self, inputs, stored):
        return {self.outputs[0]: blend(inputs[self.inputs[0]], inputs[self.inputs[1]],
                                       self.region, self.weights, stored["u"],
                                       self.vertex_count)}


def blend(goal: np.ndarray, envelope: np.ndarray, region: np.ndarray, weights: np.ndarray,
          offset: np.ndarray, vertex_count: int) -> np.ndarray:
    """goal + envelope * weight * offset on the region; (F, V, 3)."""
    count = max(len(goal), len(envelope), len(offset))
    out = np.array(np.broadcast_to(goal, (count,) + goal.shape[1:]), dtype=np.float64)
    env = np.broadcast_to(envelope, (count,))
    if np.all(env == 0.0):
        return out
    scaled = (env[:, None, None] * weights[None, :, None]) * offset
    if len(region) == vertex_count:
        out += scaled
    else:
        out[:, region] += scaled
    return out
