"""World matrices of transform nodes: what a compiled program runs for the hierarchy
that rigc.compile.hierarchy resolves (joints, locators, IK handles, sections)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import EvalContext, Op
from rigc.kernels.xform import compose, local_matrix


@dataclass
class TransformOp(Op):
    """World matrix of one node from its channels and its parent's world matrix."""

    KIND = "transform"
    rotate_order: str = "xyz"
    has_parent: bool = False
    has_joint_orient: bool = False
    inverse_parent_scale: bool = False  # the last 3 inputs are the parent's scale channels

    def run(self, env, ctx: EvalContext) -> None:
        vals = [env[s] for s in self.inputs]
        i = 0
        parent = None
        if self.has_parent:
            parent, i = vals[0], 1

        def vec():
            nonlocal i
            out = np.stack(np.broadcast_arrays(*vals[i:i + 3]), axis=-1)
            i += 3
            return out

        t, r, s, ra = vec(), vec(), vec(), vec()
        jo = vec() if self.has_joint_orient else None
        ips = vec() if self.inverse_parent_scale else None
        local = local_matrix(t, r, s, self.rotate_order, jo, ra, ips)
        env[self.outputs[0]] = compose(parent, local)

    @staticmethod
    def fuse(ops: list[TransformOp]) -> TransformBatchOp:
        """Independent transforms (one topological level) as one batched op."""
        slots: dict[str, int] = {}
        layout = np.full((len(ops), 19), -1, dtype=np.int64)
        for n, op in enumerate(ops):
            it = iter(op.inputs)
            columns = ([0] if op.has_parent else []) + list(range(1, 13)) \
                + (list(range(13, 16)) if op.has_joint_orient else []) \
                + (list(range(16, 19)) if op.inverse_parent_scale else [])
            for col in columns:
                layout[n, col] = slots.setdefault(next(it), len(slots))
        return TransformBatchOp(
            label=f"{len(ops)} transforms ({ops[0].label}, ...)", inputs=tuple(slots),
            outputs=tuple(op.outputs[0] for op in ops), origin=ops[0].origin,
            rotate_orders=[op.rotate_order for op in ops], layout=layout)


@dataclass
class TransformBatchOp(Op):
    """World matrices of N independent transforms at once (TransformOp's math, batched).

    layout[n] holds, per member, the input index of its parent world matrix
    (column 0), translate, rotate, scale, rotateAxis (1-12), jointOrient
    (13-15) and the parent's scale for segment scale compensation (16-18);
    -1 where absent (no parent, zero joint orient, no compensation).
    """

    KIND = "transformBatch"
    rotate_orders: list = None  # (N,) rotate order per member
    layout: np.ndarray = None  # (N, 19) int64

    def run(self, env, ctx: EvalContext) -> None:
        vals = [env[s] for s in self.inputs]
        parent_col = self.layout[:, 0]
        scalars = sorted({int(i) for i in self.layout[:, 1:].ravel() if i >= 0})
        frames = max([len(vals[i]) for i in range(len(vals))], default=1)
        table = np.zeros((len(vals) + 2, frames))  # every scalar input; then 0s, then 1s
        for i in scalars:
            table[i] = vals[i]
        table[-1] = 1.0
        idx = self.layout[:, 1:].copy()
        idx[:, 12:15][idx[:, 12:15] < 0] = len(vals)  # no joint orient: 0
        idx[:, 15:18][idx[:, 15:18] < 0] = len(vals) + 1  # no compensation: 1
        ch = table[idx].transpose(0, 2, 1)  # (N, F, 18)
        has_jo = bool((self.layout[:, 13] >= 0).any())
        has_ips = bool((self.layout[:, 16] >= 0).any())
        local = np.empty((len(self.layout), frames, 4, 4))
        orders = np.array(self.rotate_orders)
        for order in dict.fromkeys(self.rotate_orders):
            m = orders == order
            c = ch[m]
            local[m] = local_matrix(c[..., 0:3], c[..., 3:6], c[..., 6:9], order,
                                    c[..., 12:15] if has_jo else None, c[..., 9:12],
                                    c[..., 15:18] if has_ips else None)
        world = local
        with_parent = np.flatnonzero(parent_col >= 0)
        if len(with_parent):
            parents = np.empty((len(with_parent), frames, 4, 4))
            for k, n in enumerate(with_parent):
                parents[k] = vals[parent_col[n]]
            world = local.copy()
            world[with_parent] = np.matmul(parents, local[with_parent])
        for n, slot in enumerate(self.outputs):
            env[slot] = world[n]
