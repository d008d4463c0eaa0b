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

    def run(self, env, ctx) -> None:
        env[self.outputs[0]] = self.rest[None]
