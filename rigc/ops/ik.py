"""Rotate-plane / single-chain IK and pole-vector ops (spec and semantics: rigc.nodes.ik)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Guide, GuidePoint, Op
from rigc.kernels.ik import solve_rotate_plane
from rigc.ops.ik_chain import ChainOp, Reader
from rigc.slots import world


@dataclass
class PoleVectorOp(Op):
    """The pole-vector constraint: poleVectorX/Y/Z = the node's world position."""

    OPCODE = "poleVectorConstraint"

    def run(self, env, ctx) -> None:
        world = env[self.inputs[0]]
        for k, slot in enumerate(self.outputs):
            env[slot] = np.ascontiguousarray(world[..., k, 3])


@dataclass
class RotatePlaneOp(ChainOp):
    """ChainOp inputs, then: handle world, [poleVectorX/Y/Z], twist, ikBlend,
    stretch, soft."""

    OPCODE = "ikRotatePlane"
    has_pole: bool = True

    def handle_slots(self) -> tuple[str, tuple[str, ...]]:
        """(the handle's world-matrix slot, the pole's world X/Y/Z slots or () without a
        pole): for pictures of the rig (rigc.io.render). After read_chain's inputs: the
        parent world, five vectors per joint, the start parent's scale under ssc."""
        start = int(self.has_parent) + 15 * len(self.joints) + (3 if self.ssc[0] else 0)
        pole = tuple(self.inputs[start + 1:start + 4]) if self.has_pole else ()
        return self.inputs[start], pole

    def _read(self, env):
        """(chain, target (F,3), pole (F,3) or None, twist rad, ikBlend, stretch bool, soft)."""
        src = Reader(env, self.inputs)
        chain = self.read_chain(src)
        target = src.one()[..., :3, 3]
        pole = src.vec() if self.has_pole else None
        twist = np.radians(src.one())
        blend = src.one()
        stretch = src.one() >= 0.5
        soft = np.maximum(src.one(), 0.0)
        return chain, target, pole, twist, blend, stretch, soft

    def reach_shortfall(self, env) -> np.ndarray:
        """(F,) how far the handle lies beyond the chain's full length (start -> handle
        minus the sum of the bones), 0 where it is within reach, stretching, or not
        followed at all (ikBlend 0). A one-bone chain aims at its handle (reaching it
        is not its job): always 0. F may be 1. Reads this op's inputs from `env`."""
        chain, target, _, _, blend, stretch, _ = self._read(env)
        if len(self.joints) < 3:
            return np.zeros(len(chain.P))
        reach = np.linalg.norm(np.diff(chain.P, axis=1), axis=-1).sum(axis=-1)
        distance = np.linalg.norm(target - chain.P[:, 0], axis=-1)
        short = np.maximum(distance - reach, 0.0)
        return np.where(stretch | (np.asarray(blend) <= 0.0), 0.0, short)

    def run(self, env, ctx) -> None:
        self.write(env, *self.solved(env))

    def solved(self, env):
        """(chain, Rw_new (F,N,3,3), P_new (F,N,3), ikBlend (F,), stretch (F,) bool): the
        IK pose of this op's inputs in `env`, before `write` blends it with FK."""
        chain, target, pole, twist, blend, stretch, soft = self._read(env)

        def solve(flag: bool):
            try:
                return solve_rotate_plane(chain.P, chain.Rw, target, pole, twist, stretch=flag,
                                          soft=soft)
            except ValueError as exc:
                raise self.fail(exc) from None

        if not stretch.any():
            Rw_new, P_new = solve(False)
        elif stretch.all():
            Rw_new, P_new = solve(True)
        else:
            (r0, p0), (r1, p1) = solve(False), solve(True)
            Rw_new = np.where(stretch[:, None, None, None], r1, r0)
            P_new = np.where(stretch[:, None, None], p1, p0)
        return chain, Rw_new, P_new, blend, stretch

    def plane_normal(self, env, P_new: np.ndarray) -> np.ndarray:
        """(F,3) the normal of the plane the solve put the chain in, (bend side) x
        (start -> end), from the pole and twist in `env` (has_pole; the pole not on the
        start -> end line): what fixes the roll of a chain solved straight."""
        _, _, pole, twist, _, _, _ = self._read(env)
        s = P_new[:, 0]
        d = P_new[:, -1] - s
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        p = pole - s
        p = p - np.sum(p * d, axis=-1, keepdims=True) * d
        p = p / np.linalg.norm(p, axis=-1, keepdims=True)
        c, sn = np.cos(twist)[..., None], np.sin(twist)[..., None]
        u = p * c + np.cross(d, p) * sn  # Rodrigues (p is perpendicular to d)
        return np.cross(u, d)

    def guides(self) -> list[Guide]:
        """The pole (a world position, its three input slots) and a line to the chain's
        middle joint, whose world matrix is the (F, 4, 4) slot `<joint>.worldMatrix`."""
        if not self.has_pole:
            return []
        pole = self.inputs[-7:-4]  # ..., handle world, poleVectorX/Y/Z, twist, ikBlend, ...
        middle = self.joints[len(self.joints) // 2]
        return [Guide("pole", "line", (GuidePoint(xyz=tuple(pole)),
                                       GuidePoint(world=world(middle))), label=self.label)]
