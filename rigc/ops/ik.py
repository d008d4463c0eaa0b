"""Rotate-plane / single-chain IK and pole-vector ops (spec and semantics: rigc.nodes.ik)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Guide, GuidePoint, Op
from rigc.kernels import skin_fast
from rigc.kernels.ik import check_bone_lengths, solve_rotate_plane
from rigc.ops.ik_chain import Chain, ChainBatchOp, ChainOp, Reader, blend_rotate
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

    # solve-frames from which a call without a decision (EvalContext.fast None) takes the
    # compiled kernel: ≈ 0.4 s of the numpy path (1.5 µs per solve), numba's start-up
    MIN_WORK = 1 << 18

    def kernel_work(self) -> dict[str, int]:
        """A two-bone chain's solve (rigc.kernels.ik_jit compiles it); {} for others."""
        return {"ik_solves": 1} if len(self.joints) == 3 else {}

    def compiles(self, members: int, frames: int, fast: bool | None) -> bool:
        """Whether `members` solves of this op's shape over `frames` frames run compiled
        (rigc.kernels.ik_jit, two-bone chains only): `fast` decides, None by the work."""
        return len(self.joints) == 3 and skin_fast.use_fast(members, frames, fast,
                                                            self.MIN_WORK)

    def handle_slots(self) -> tuple[str, tuple[str, ...]]:
        """(the handle's world-matrix slot, the pole's world X/Y/Z slots or () without a
        pole): for pictures of the rig (rigc.io.render). After read_chain's inputs: the
        parent world, five vectors per joint, the start parent's scale under ssc."""
        start = self.chain_inputs()
        pole = tuple(self.inputs[start + 1:start + 4]) if self.has_pole else ()
        return self.inputs[start], pole

    def _read(self, env):
        """(chain, target (F,3), pole (F,3) or None, twist rad, ikBlend, stretch bool, soft)."""
        src = Reader(env, self.inputs)
        chain = self.read_chain(src)
        return (chain, *self.read_handle(src))

    def read_handle(self, src: Reader):
        """(target, pole, twist, blend, stretch, soft): the inputs after the chain's."""
        target = src.one()[..., :3, 3]
        pole = src.vec() if self.has_pole else None
        twist = np.radians(src.one())
        blend = src.one()
        stretch = src.one() >= 0.5
        soft = np.maximum(src.one(), 0.0)
        return target, pole, twist, blend, stretch, soft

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
        frames = max([len(env[s]) for s in self.inputs], default=1)
        self.run_path(env, self.compiles(1, frames, ctx.fast))

    def run_path(self, env, compiled: bool) -> None:
        """Solve and write, on the compiled kernels or the numpy reference."""
        self.write(env, *self.solved(env, compiled), compiled=compiled)

    def solved(self, env, compiled: bool = False):
        """(chain, Rw_new (F,N,3,3), P_new (F,N,3), ikBlend (F,), stretch (F,) bool): the
        IK pose of this op's inputs in `env`, before `write` blends it with FK."""
        chain, *handle = self._read(env)
        try:
            return (chain, *self.solve(chain, *handle, compiled=compiled))
        except ValueError as exc:
            raise self.fail(exc) from None

    def solve(self, chain, target, pole, twist, blend, stretch, soft, compiled: bool = False):
        """(Rw_new, P_new, ikBlend, stretch) of a read chain and handle, solved with and
        without stretch where frames differ (compiled: per frame, two-bone chains); a
        zero-length bone raises the solver's ValueError (solved names the handle)."""
        if compiled:
            from rigc.kernels.ik_jit import rotate_plane

            check_bone_lengths(chain.P)
            return (*rotate_plane(chain.P, chain.Rw, target, pole, twist, stretch, soft),
                    blend, stretch)

        def solve(flag: bool):
            return solve_rotate_plane(chain.P, chain.Rw, target, pole, twist, stretch=flag,
                                      soft=soft)

        if not stretch.any():
            Rw_new, P_new = solve(False)
        elif stretch.all():
            Rw_new, P_new = solve(True)
        else:
            (r0, p0), (r1, p1) = solve(False), solve(True)
            Rw_new = np.where(stretch[:, None, None, None], r1, r0)
            P_new = np.where(stretch[:, None, None], p1, p0)
        return Rw_new, P_new, blend, stretch

    def write(self, env, chain: Chain, Rw_new, P_new, blend, stretched,
              compiled: bool = False) -> None:
        """ChainOp.write, its rotate channels from rigc.kernels.ik_jit when compiled."""
        rotations = self._compiled_rotations(chain, Rw_new, blend) if compiled else None
        super().write(env, chain, Rw_new, P_new, blend, stretched, rotations)

    def _compiled_rotations(self, chain: Chain, Rw_new: np.ndarray, blend) -> list:
        """The rotate channels (F,3) of joints[:-1], as ChainOp.write computes them: the
        compiled kernel's where ikBlend is 1 in every frame, else its rotate matrices
        blended with FK by blend_rotate (numpy)."""
        from rigc.kernels.ik_jit import joint_rotation

        w = np.clip(blend, 0.0, 1.0)
        out = []
        for i, order in enumerate(self.rotate_orders[:-1]):
            R, channels = joint_rotation(Rw_new, i, chain.parent_rot, chain.joint_orient[i],
                                         chain.rotate_axis[i], chain.rotate[i],
                                         tuple("xyz".index(c) for c in order))
            out.append(channels if np.all(w >= 1.0) else
                       blend_rotate(R, chain.rotate[i], w, order))
        return out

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

    def shape_key(self) -> tuple:
        """Members with the same key read, solve and write alike: one batched call."""
        return (len(self.joints), tuple(self.rotate_orders), self.has_parent,
                tuple(bool(s) for s in self.ssc), self.move_start, self.has_pole)

    @staticmethod
    def fuse(ops: list["RotatePlaneOp"]) -> "RotatePlaneBatchOp":
        """Independent rotate-plane IKs (one topological level) as one batched op."""
        return RotatePlaneBatchOp.of(ops, "IK solves")


@dataclass
class RotatePlaneBatchOp(ChainBatchOp):
    """Independent rotate-plane / single-chain IKs of one topological level, fused by
    rigc.compile.fuse: members with the same shape (RotatePlaneOp.shape_key) are read,
    solved and written in calls over members x frames, so on a bake's short chunks 100
    legs cost a few hundred array operations instead of a few hundred per leg. Members go
    together in blocks of at most BLOCK_ROWS member-frames (more only thrashes the cache:
    100 legs x 10,000 frames in one block is 3x slower than one by one), so from
    BLOCK_ROWS / 2 frames on each member runs alone, as unfused. Each member's values are
    exactly the unfused op's (every step is elementwise over frames).

    members: each member RotatePlaneOp's saved fields (plain values, so the program saves
    as JSON); runtime state: the member ops themselves.
    """

    OPCODE = "ikRotatePlaneBatch"
    MEMBER = RotatePlaneOp

    BLOCK_ROWS = 4096  # member-frames per batched call: the temporaries stay in cache

    def member_problems(self, ops: list[RotatePlaneOp]) -> list[str]:
        if any(len(op.inputs) != op.chain_inputs() + 5 + 3 * op.has_pole for op in ops):
            return ["a member's inputs do not match its chain"]
        return []

    def kernel_work(self) -> dict[str, int]:
        """The members' two-bone solves (rigc.kernels.ik_jit compiles them)."""
        return {"ik_solves": sum(op.kernel_work().get("ik_solves", 0) for op in self.state())}

    def run(self, env, ctx) -> None:
        groups: dict[tuple, list[RotatePlaneOp]] = {}
        for op in self.state():
            groups.setdefault(op.shape_key(), []).append(op)
        frames = max([len(env[s]) for s in self.inputs], default=1)
        per = max(1, self.BLOCK_ROWS // frames)
        for group in groups.values():
            compiled = group[0].compiles(len(group), frames, ctx.fast)  # once per group
            for a in range(0, len(group), per):
                block = group[a:a + per]
                if len(block) == 1:
                    block[0].run_path(env, compiled)
                    continue
                try:
                    _run_together(block, env, compiled)
                except ValueError:  # a zero-length bone: the member that has it says which
                    for op in block:
                        op.run_path(env, compiled)


def _run_together(group: list[RotatePlaneOp], env, compiled: bool) -> None:
    """Read, solve and write same-shape members at once: every input stacked member-major
    over F frames (M F rows); an FK chain constant over frames in every member is read
    once per member and repeated. Outputs: rows M F, each member's F rows a view."""
    first = group[0]
    count, n_chain = len(group), first.chain_inputs()
    columns = [[env[s] for s in col] for col in zip(*(op.inputs for op in group))]
    frames = max(len(v) for col in columns for v in col)
    const = all(len(v) == 1 for col in columns[:n_chain] for v in col)

    def stack(col, rows):
        return np.concatenate([np.broadcast_to(v, (rows,) + v.shape[1:]) for v in col])

    proto = dataclasses.replace(first, inputs=tuple(f"#{k}" for k in range(len(columns))),
                                outputs=tuple(f"@{k}" for k in range(len(first.outputs))))
    stacked = {name: stack(col, 1 if k < n_chain and const else frames)
               for k, (name, col) in enumerate(zip(proto.inputs, columns))}
    src = Reader(stacked, proto.inputs)
    chain = proto.read_chain(src)
    if const and frames > 1:
        chain = _repeat_chain(chain, frames)
    out: dict[str, np.ndarray] = {}
    proto.write(out, chain, *proto.solve(chain, *proto.read_handle(src), compiled=compiled),
                compiled=compiled)
    for k, name in enumerate(proto.outputs):
        rows = np.broadcast_to(out[name], (count * frames,) + out[name].shape[1:])
        for m, op in enumerate(group):
            env[op.outputs[k]] = rows[m * frames:(m + 1) * frames]


def _repeat_chain(chain: Chain, frames: int) -> Chain:
    """A chain read once per member (M rows) as M x frames rows, member-major."""

    def rep(x):
        return None if x is None else np.repeat(x, frames, axis=0)

    return Chain(rep(chain.parent), rep(chain.parent_rot), rep(chain.P), rep(chain.Rw),
                 *([rep(x) for x in part] for part in (chain.translate, chain.rotate,
                                                       chain.joint_orient, chain.rotate_axis)))
