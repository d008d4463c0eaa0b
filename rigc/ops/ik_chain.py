"""What every IK op shares: the FK chain read from its inputs, the solved chain written
back as channels, blended with FK (semantics: rigc.nodes.ik_chain)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rigc.errors import EvalError, Mark
from rigc.evaluate.ops import Op
from rigc.kernels.channels import world_rotation_to_rotate_matrix, world_translation_to_channels
from rigc.kernels.rotation import (euler_to_matrix, matrix_to_euler, orthonormalize,
                                   quat_from_matrix, quat_slerp, quat_to_matrix)
from rigc.kernels.xform import local_matrix


class Reader:
    """An op's inputs, read in order."""

    def __init__(self, env, slots):
        self.env, self.slots, self.i = env, slots, 0

    def one(self) -> np.ndarray:
        self.i += 1
        return self.env[self.slots[self.i - 1]]

    def vec(self) -> np.ndarray:
        return np.stack(np.broadcast_arrays(*(self.one() for _ in range(3))), axis=-1)


@dataclass
class Chain:
    """The FK chain of one evaluation; F may be 1."""

    parent: np.ndarray | None  # (F,4,4) world of the start joint's parent
    parent_rot: np.ndarray | None  # (F,3,3) its rotation
    P: np.ndarray  # (F,N,3) joint world positions
    Rw: np.ndarray  # (F,N,3,3) joint world rotations
    translate: list  # per joint (F,3) base translate
    rotate: list  # per joint (F,3) base rotate, degrees
    joint_orient: list
    rotate_axis: list


@dataclass
class ChainOp(Op):
    """Base of the IK ops. inputs: [start's parent world], per joint translate,
    rotate (base values), scale, rotateAxis, jointOrient, [start's parent's
    scale], then the kind's own. outputs: rotate channels of joints[:-1], then
    translate channels of joints[1:] (joints[0:] with move_start)."""

    joints: list = field(default_factory=list)
    has_parent: bool = False
    rotate_orders: list = field(default_factory=list)
    ssc: list = field(default_factory=list)
    move_start: bool = False

    def chain_inputs(self) -> int:
        """How many of the inputs read_chain reads (the FK chain's, before the kind's own)."""
        return int(self.has_parent) + 15 * len(self.joints) + 3 * int(bool(self.ssc[0]))

    def read_chain(self, src: Reader) -> Chain:
        parent = src.one() if self.has_parent else None
        vecs = [[src.vec() for _ in range(5)] for _ in self.joints]
        ips0 = src.vec() if self.ssc[0] else None
        worlds, rots = [], []
        world = parent
        rot = orthonormalize(parent[..., :3, :3]) if parent is not None else None
        parent_rot = rot
        for i, (t, r, s, ra, jo) in enumerate(vecs):
            ips = (ips0 if i == 0 else vecs[i - 1][2]) if self.ssc[i] else None
            local = local_matrix(t, r, s, self.rotate_orders[i], jo, ra, ips)
            world = local if world is None else world @ local
            if ips is None and np.all(s == 1.0):
                pure = local[..., :3, :3]  # JO R RA exactly
            else:
                pure = euler_to_matrix(np.radians(jo), "xyz") @ euler_to_matrix(
                    np.radians(r), self.rotate_orders[i]) @ euler_to_matrix(np.radians(ra), "xyz")
            rot = pure if rot is None else rot @ pure
            worlds.append(world)
            rots.append(rot)
        P = np.stack(np.broadcast_arrays(*[w[..., :3, 3] for w in worlds]), axis=1)
        Rw = np.stack(np.broadcast_arrays(*rots), axis=1)
        return Chain(parent, parent_rot, P, Rw, [v[0] for v in vecs], [v[1] for v in vecs],
                     [v[4] for v in vecs], [v[3] for v in vecs])

    def fail(self, exc: ValueError) -> EvalError:
        """A solver error (a bone animated to zero length) named by joints."""
        text = str(exc)
        if text.startswith("zero-length bone "):
            i = int(text.split()[2])
            text = f"zero-length bone {self.joints[i]} -> {self.joints[i + 1]}"
        return EvalError(f"{self.label}: {text}", Mark(*self.origin))

    def write(self, env, chain: Chain, Rw_new: np.ndarray, P_new: np.ndarray,
              blend: np.ndarray, stretched: np.ndarray, rotations: list | None = None) -> None:
        """Channels from the solved chain, blended with FK by `blend` (F,) in [0, 1];
        `stretched` (F,) bool: frames whose bone lengths may differ from FK's.
        `rotations`: the blended rotate channels (F,3) of joints[:-1] when the caller has
        computed them already (a compiled kernel, rigc.ops.ik), else computed here."""
        w = np.clip(blend, 0.0, 1.0)
        out = iter(self.outputs)

        def put(values: np.ndarray) -> None:
            for row in np.ascontiguousarray(np.moveaxis(values, -1, 0)):
                env[next(out)] = row

        N = len(self.joints)
        for i in range(N - 1):
            if rotations is not None:
                put(rotations[i])
                continue
            parent = chain.parent_rot if i == 0 else Rw_new[:, i - 1]
            local = Rw_new[:, i] if parent is None else np.swapaxes(parent, -1, -2) @ Rw_new[:, i]
            R = world_rotation_to_rotate_matrix(local, None, chain.joint_orient[i],
                                                chain.rotate_axis[i])
            put(blend_rotate(R, chain.rotate[i], w, self.rotate_orders[i]))
        if self.move_start:
            base = chain.translate[0]
            moved = world_translation_to_channels(P_new[:, 0], chain.parent)
            put(base + w[..., None] * (moved - base))
        if not np.any(stretched):  # bone lengths are FK's: translate as is
            for i in range(1, N):
                put(chain.translate[i])
            return
        fk_len = np.linalg.norm(np.diff(chain.P, axis=1), axis=-1)
        ik_len = np.linalg.norm(np.diff(P_new, axis=1), axis=-1)
        # bones are never zero-length here (the solver checked)
        scale = np.where(stretched[..., None], ik_len / fk_len, 1.0)
        for i in range(1, N):
            put(chain.translate[i] * (1.0 + w * (scale[:, i - 1] - 1.0))[..., None])


def blend_rotate(R_ik: np.ndarray, base_deg: np.ndarray, w: np.ndarray, order: str) -> np.ndarray:
    """Rotate channels (F,3) degrees: FK `base_deg` slerped towards the rotate
    matrix R_ik by w, decomposed on the branch nearest the FK channels.
    w == 0 gives base_deg exactly; w == 1 the IK channels."""
    hint = np.radians(base_deg)
    ik = np.degrees(matrix_to_euler(R_ik, order, hint=hint))
    if np.all(w >= 1.0):
        return ik
    if np.all(w <= 0.0):
        return np.broadcast_to(base_deg, ik.shape)
    q_fk = quat_from_matrix(euler_to_matrix(hint, order))
    q = quat_slerp(q_fk, quat_from_matrix(R_ik), w)
    mixed = np.degrees(matrix_to_euler(quat_to_matrix(q), order, hint=hint))
    wc = w[..., None]
    return np.where(wc <= 0.0, base_deg, np.where(wc >= 1.0, ik, mixed))


@dataclass
class ChainBatchOp(Op):
    """Base of the fused IK ops (rigc.compile.fuse: one op per topological level of a
    kind): the members' saved fields (plain values and arrays, so the program saves as
    JSON and npz); runtime state: the member ops themselves. A subclass sets MEMBER (the
    member ChainOp class) and OPCODE, and runs its members together."""

    MEMBER: ClassVar[type] = None
    members: list = None

    @classmethod
    def of(cls, ops: list[ChainOp], what: str) -> "ChainBatchOp":
        """`ops` (independent, one level) as one batched op labelled '<n> <what> (...)'."""
        inputs = tuple(dict.fromkeys(s for op in ops for s in op.inputs))
        return cls(label=f"{len(ops)} {what} ({ops[0].label}, ...)", inputs=inputs,
                   outputs=tuple(s for op in ops for s in op.outputs), origin=ops[0].origin,
                   members=[{f.name: getattr(op, f.name) for f in dataclasses.fields(op)}
                            for op in ops])

    def build_runtime(self) -> list[ChainOp]:
        ops = []
        for fields in self.members:
            fields = dict(fields)
            for name in ("inputs", "outputs", "origin"):
                fields[name] = tuple(fields[name])
            ops.append(self.MEMBER(**fields))
        return ops

    def problems(self) -> list[str]:
        try:
            ops = self.build_runtime()
        except TypeError as exc:
            return [f"a member's fields do not make a {self.MEMBER.OPCODE} op: {exc}"]
        if tuple(s for op in ops for s in op.outputs) != tuple(self.outputs):
            return ["its outputs are not its members' outputs"]
        if not {s for op in ops for s in op.inputs} <= set(self.inputs):
            return ["a member reads an input the batch does not have"]
        return self.member_problems(ops)

    def member_problems(self, ops: list[ChainOp]) -> list[str]:
        """What else a subclass checks of its members (none by default)."""
        return []

    def member_ops(self) -> list[ChainOp]:
        """The fused ops, for code asking about single handles (rigc.evaluate.ops.unfused)."""
        return self.state()

    def guides(self) -> list:
        """The members' guides, in order (what the viewer draws for each handle)."""
        return [g for op in self.state() for g in op.guides()]
