"""The lofted-muscle op (spec and semantics: rigc.nodes.muscle)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels import loft


@dataclass
class MuscleOp(Op):
    """inputs: N section world matrices, then their 3N scale channels;
    outputs: mesh points, worldMatrix, length, volume, bulge, stretch."""

    OPCODE = "muscle"
    VIEW_LAYER = "muscle"
    local: np.ndarray = None  # (N,S,3) section points in their section's frame
    mu: np.ndarray = None  # (U,N) sections -> rings
    half: np.ndarray = None  # (N,) sections -> the centre curve at u = 0.5
    faces: np.ndarray = None  # (M,3)
    rest_linear: np.ndarray = None  # (N,3,3) rest world 3x3 of each section
    rest_pivots: np.ndarray = None  # (N,3)
    rest_scale: np.ndarray = None  # (N,3) static scale channels
    up_axis: int = 1  # axis of the first section giving the influence's Y
    rest_length: float = 1.0
    preserve: bool = True

    def build_runtime(self) -> "MuscleTables":
        return MuscleTables(self)

    def run(self, env, ctx) -> None:
        n = len(self.local)
        worlds = np.stack(np.broadcast_arrays(*[env[s] for s in self.inputs[:n]]), axis=1)
        scale = np.stack(np.broadcast_arrays(*[env[s] for s in self.inputs[n:]]), axis=-1)
        out = evaluate_muscle(self, worlds, scale.reshape(len(scale), n, 3))
        for slot, value in zip(self.outputs, out):
            env[slot] = value


def evaluate_muscle(op: MuscleOp, worlds: np.ndarray, scale: np.ndarray) -> tuple:
    """worlds (F,N,4,4), scale (F|1,N,3) -> (points, world, length, volume, bulge, stretch)."""
    pivots = worlds[..., :3, 3]
    offsets = np.einsum("fnij,nsj->fnsi", worlds[..., :3, :3], op.local)
    c, r, centres = loft.split_vertices(op.mu, pivots, offsets)
    tables = op.state()
    a2, a3 = tables.volume_coefficients(c, r)
    if op.preserve:
        bulge = loft.preservation_factor(a2, a3, tables.target.volume(scale / op.rest_scale))
    else:
        bulge = np.ones(len(a2))
    points = c + bulge[:, None, None] * r
    volume = a2 * bulge ** 2 + a3 * bulge ** 3
    length = loft.polyline_length(centres)
    stretch = length / op.rest_length
    centre = np.einsum("n,fnc->fc", op.half, pivots)
    size = np.stack(np.broadcast_arrays(stretch, bulge, bulge), axis=-1)
    world = loft.influence_frame(centre, pivots[:, 0], pivots[:, -1],
                                 worlds[:, 0, :3, op.up_axis], size)
    return points, world, length, volume, bulge, stretch


class MuscleTables:
    """A muscle op's runtime state, from its saved fields (built from `faces`: prepare()
    again after changing them): how its volume is summed and what it aims at."""

    def __init__(self, op: MuscleOp):
        self.op = op
        rings, sides = len(op.mu), op.local.shape[1]
        tube = loft.loft_faces(rings, sides)
        # +1 / -1: the faces are loft_faces' (reversed when the rest volume came out
        # negative), whose structure tube_volume_coefficients sums; None: any other mesh
        self.orientation = (1.0 if np.array_equal(op.faces, tube)
                            else -1.0 if np.array_equal(op.faces, tube[:, ::-1]) else None)
        self.target = (loft.ScaledVolume(op.mu, op.rest_pivots, op.rest_linear, op.local,
                                         op.faces) if op.preserve else None)

    def volume_coefficients(self, c: np.ndarray, r: np.ndarray) -> tuple:
        """(a2, a3) (F,) of the lofted mesh c + k r (loft.volume_coefficients)."""
        if self.orientation is None:
            return loft.volume_coefficients(c, r, self.op.faces)
        a2, a3 = loft.tube_volume_coefficients(c, r, len(self.op.mu), self.op.local.shape[1])
        return self.orientation * a2, self.orientation * a3
