"""The human-to-beast skeleton op (spec and semantics: rigc.nodes.beast; its mesh part
is a BlendShapeOp)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels.rotation import (euler_to_matrix, matrix_to_euler, quat_from_matrix, quat_slerp,
                                   quat_to_matrix)
from rigc.kernels.xform import compose, local_matrix


@dataclass
class BeastSkeletonOp(Op):
    """inputs: blend, envelope, then the base slots of the blended channels;
    outputs: the blended channels, then one bind matrix per affected node.

    Per affected node (parents first): `parent` index into the affected list
    (-1: a fixed parent, whose rest world is `fixed_parent`), static rest
    channels, beast translate and jointOrient (equal to the rest ones when
    not blended), which channel groups are blended (`blend_t`, `blend_jo`).
    """

    OPCODE = "beastSkeleton"
    parent: np.ndarray = None  # (N,)
    fixed_parent: np.ndarray = None  # (N,4,4) identity where there is none
    rest: np.ndarray = None  # (N,6,3) translate, rotate, scale, rotateAxis, jointOrient, ips
    beast: np.ndarray = None  # (N,2,3) translate, jointOrient
    blend_t: np.ndarray = None  # (N,) bool
    blend_jo: np.ndarray = None  # (N,) bool
    orders: list = field(default_factory=list)  # rotate order per node
    # rest[:, 5] is the inverse parent scale (the parent's rest scale; ones without compensation)

    def run(self, env, ctx) -> None:
        amount = env[self.inputs[0]] * env[self.inputs[1]]  # (F,) or (1,)
        bases = [env[s] for s in self.inputs[2:]]
        channels, worlds = [], []
        for i, (rest, beast) in enumerate(zip(self.rest, self.beast)):
            step = amount[:, None] * (beast[0] - rest[0])
            jo = _slerp_orient(rest[4], beast[1], amount) if self.blend_jo[i] else rest[4]
            if self.blend_t[i]:
                channels.append(_vector(bases, len(channels)) + step)
            if self.blend_jo[i]:
                channels.append(_slerp_orient(_vector(bases, len(channels)), beast[1], amount))
            local = local_matrix(rest[0] + step, rest[1], rest[2], self.orders[i], jo, rest[3],
                                 rest[5])
            parent = worlds[self.parent[i]] if self.parent[i] >= 0 else self.fixed_parent[i]
            worlds.append(compose(parent, local))
        values = [v[:, k] for v in channels for k in range(3)] + worlds
        for slot, value in zip(self.outputs, values):
            env[slot] = value


def _vector(bases: list[np.ndarray], index: int) -> np.ndarray:
    """The index-th 3-vector of base channel values, (F, 3)."""
    return np.stack(np.broadcast_arrays(*bases[3 * index:3 * index + 3]), axis=-1)


def _slerp_orient(start_deg: np.ndarray, end_deg: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Joint orients (degrees, xyz) slerped from start to end by t (F,) -> (F, 3)."""
    qa = quat_from_matrix(euler_to_matrix(np.radians(start_deg), "xyz"))
    qb = quat_from_matrix(euler_to_matrix(np.radians(end_deg), "xyz"))
    q = quat_slerp(qa, qb, t)
    hint = np.radians(start_deg + t[:, None] * (end_deg - start_deg))
    return np.degrees(matrix_to_euler(quat_to_matrix(q), "xyz", hint=hint))
