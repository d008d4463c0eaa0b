"""The mesh source op: a mesh's rest points (spec: rigc.nodes.meshes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Op


@dataclass
class MeshSourceOp(Op):
    """The mesh's rest (bind-space) points: a constant with frame axis 1."""

    OPCODE = "meshSource"
    rest: np.ndarray = None

    def problems(self) -> list[str]:
        rest = np.asarray(self.rest)
        if rest.ndim != 2 or rest.shape[1] != 3 or not np.isfinite(rest).all():
            return [f"rest points of shape {rest.shape} (or not finite)"]
        return []

    def run(self, env, ctx) -> None:
        env[self.outputs[0]] = self.rest[None]
