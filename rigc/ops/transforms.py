"""World matrices of transform nodes: what a compiled program runs for the hierarchy
that rigc.compile.hierarchy resolves (joints, locators, IK handles, sections)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import EvalContext, Op
from rigc.kernels import skin_fast
from rigc.kernels.xform import compose, local_matrix


@dataclass
class TransformOp(Op):
    """World matrix of one node from its channels and its parent's world matrix."""

    OPCODE = "transform"
    rotate_order: str = "xyz"
    has_parent: bool = False
    has_joint_orient: bool = False
    inverse_parent_scale: bool = False  # the last 3 inputs are the parent's scale channels

    def columns(self) -> list[int]:
        """Which of the 19 layout columns (TransformBatchOp.layout) the inputs fill, in order."""
        return ([0] if self.has_parent else []) + list(range(1, 13)) \
            + (list(range(13, 16)) if self.has_joint_orient else []) \
            + (list(range(16, 19)) if self.inverse_parent_scale else [])

    def problems(self) -> list[str]:
        if len(self.inputs) != len(self.columns()):
            return [f"{len(self.inputs)} inputs where its flags say {len(self.columns())}"]
        return []

    def run(self, env, ctx: EvalContext) -> None:
        row = np.full(19, -1, dtype=np.int64)
        row[self.columns()] = np.arange(len(self.inputs))
        env[self.outputs[0]] = member_world([env[s] for s in self.inputs], row,
                                            self.rotate_order)

    @staticmethod
    def fuse(ops: list[TransformOp]) -> TransformBatchOp:
        """Independent transforms (one topological level) as one batched op."""
        slots: dict[str, int] = {}
        layout = np.full((len(ops), 19), -1, dtype=np.int64)
        for n, op in enumerate(ops):
            for col, slot in zip(op.columns(), op.inputs):
                layout[n, col] = slots.setdefault(slot, len(slots))
        return TransformBatchOp(
            label=f"{len(ops)} transforms ({ops[0].label}, ...)", inputs=tuple(slots),
            outputs=tuple(op.outputs[0] for op in ops), origin=ops[0].origin,
            rotate_orders=[op.rotate_order for op in ops], layout=layout)


def member_world(vals: list, row: np.ndarray, order: str) -> np.ndarray:
    """One node's world matrix. row (19,): indices into vals as TransformBatchOp.layout,
    -1 where absent (no parent, no joint orient, no segment scale compensation)."""

    def vec(first: int) -> np.ndarray:
        return np.stack(np.broadcast_arrays(*[vals[i] for i in row[first:first + 3]]), axis=-1)

    jo = vec(13) if row[13] >= 0 else None
    ips = vec(16) if row[16] >= 0 else None
    local = local_matrix(vec(1), vec(4), vec(7), order, jo, vec(10), ips)
    return local if row[0] < 0 else compose(vals[row[0]], local)


def _order_of(rotate_orders: list, mask: np.ndarray) -> str:
    """The one rotate order of the members selected by `mask`."""
    return rotate_orders[int(np.flatnonzero(mask)[0])]


@dataclass
class TransformBatchOp(Op):
    """World matrices of N independent transforms at once (TransformOp's math, batched).

    layout[n] holds, per member, the input index of its parent world matrix
    (column 0), translate, rotate, scale, rotateAxis (1-12), jointOrient
    (13-15) and the parent's scale for segment scale compensation (16-18);
    -1 where absent (no parent, zero joint orient, no compensation).
    """

    OPCODE = "transformBatch"
    rotate_orders: list = None  # (N,) rotate order per member
    layout: np.ndarray = None  # (N, 19) int64

    BLOCK_BYTES = 4 << 20  # per block of frames: the temporaries stay in cache
    LONG = 256  # frames from which members are computed one by one (numpy path)
    # member-frames from which a call without a decision (EvalContext.fast None) takes the
    # compiled kernel: ≈ 0.5 s of the numpy path (0.45 µs per member-frame), what numba's
    # start-up costs
    MIN_WORK = 1 << 20

    def kernel_work(self) -> dict[str, int]:
        """Members (each a world matrix per frame): rigc.kernels.xform_jit compiles them."""
        return {"transforms": len(self.outputs)}

    def build_runtime(self) -> "_CompiledLayout":
        return _CompiledLayout.of(self.layout, self.rotate_orders)

    def problems(self) -> list[str]:
        layout = np.asarray(self.layout)
        if layout.shape != (len(self.outputs), 19) or layout.dtype.kind not in "iu":
            return [f"layout of shape {layout.shape} for {len(self.outputs)} members"]
        if len(self.rotate_orders) != len(self.outputs):
            return [f"{len(self.rotate_orders)} rotate orders for {len(self.outputs)} members"]
        if layout.size and (layout.min() < -1 or layout.max() >= len(self.inputs)):
            return ["its layout names an input it does not have"]
        if (layout[:, 1:13] < 0).any():
            return ["a member lacks a channel"]
        return []

    def run(self, env, ctx: EvalContext) -> None:
        vals = [env[s] for s in self.inputs]
        frames = max([len(v) for v in vals], default=1)
        if skin_fast.use_fast(len(self.outputs), frames, ctx.fast, self.MIN_WORK):
            for slot, world in zip(self.outputs, self.state().world(vals, frames,
                                                                    self.BLOCK_BYTES)):
                env[slot] = world
            return
        if frames >= self.LONG:
            self._each(vals, env)
            return
        world = np.empty((len(self.layout), frames, 4, 4))
        self._batched(vals, world)
        for n, slot in enumerate(self.outputs):
            env[slot] = world[n]

    def _each(self, vals, env) -> None:
        """Long batches: member by member, as TransformOp (the per-op overhead is nothing
        next to the arithmetic there, and each member skips its zero joint orient, rotate
        axis or compensation)."""
        for n, slot in enumerate(self.outputs):
            env[slot] = member_world(vals, self.layout[n], self.rotate_orders[n])

    def _batched(self, vals, world) -> None:
        """Short batches (a bake's sub-chunks): all members in a few array operations, in
        blocks of frames whose temporaries stay in cache."""
        frames, parent_col = world.shape[1], self.layout[:, 0]
        table = np.zeros((len(vals) + 2, frames))  # every scalar input; then 0s, then 1s
        for i in {int(i) for i in self.layout[:, 1:].ravel() if i >= 0}:
            table[i] = vals[i]
        table[-1] = 1.0
        idx = self.layout[:, 1:].copy()
        idx[:, 12:15][idx[:, 12:15] < 0] = len(vals)  # no joint orient: 0
        idx[:, 15:18][idx[:, 15:18] < 0] = len(vals) + 1  # no compensation: 1
        has_jo = bool((self.layout[:, 13] >= 0).any())
        has_ips = bool((self.layout[:, 16] >= 0).any())
        with_parent = np.flatnonzero(parent_col >= 0)
        orders = np.array(self.rotate_orders)
        groups = [orders == order for order in dict.fromkeys(self.rotate_orders)]
        step = max(1, self.BLOCK_BYTES // (len(self.layout) * 18 * 8 * 4))
        for a in range(0, frames, step):
            b = min(frames, a + step)
            ch = table[:, a:b][idx].transpose(0, 2, 1)  # (N, f, 18)
            local = world[:, a:b]
            for m in groups:
                c = ch[m]
                local[m] = local_matrix(c[..., 0:3], c[..., 3:6], c[..., 6:9], _order_of(
                    self.rotate_orders, m), c[..., 12:15] if has_jo else None, c[..., 9:12],
                    c[..., 15:18] if has_ips else None)
            if len(with_parent):
                parents = np.empty((len(with_parent), b - a, 4, 4))
                for k, n in enumerate(with_parent):
                    p = vals[parent_col[n]]
                    parents[k] = p[a:b] if len(p) == frames else p
                local[with_parent] = np.matmul(parents, local[with_parent])


@dataclass(frozen=True)
class _CompiledLayout:
    """TransformBatchOp's layout as rigc.kernels.xform_jit.world_matrices takes it, built
    once per op: scalar inputs `scalars` (indices into the op's inputs), `channels` (N, 18)
    indices into `scalars` (-1 absent), `axes` (N, 3) the rotate orders' axes, the parent
    world matrices `parents` (indices into the op's inputs) and each member's row among
    them, `parent_row` (N,) (-1 for a root)."""

    scalars: np.ndarray
    channels: np.ndarray
    axes: np.ndarray
    parents: np.ndarray
    parent_row: np.ndarray

    @staticmethod
    def of(layout: np.ndarray, rotate_orders: list) -> "_CompiledLayout":
        layout = np.asarray(layout, dtype=np.int64)
        used, parent = layout[:, 1:], layout[:, 0]
        scalars, parents = np.unique(used[used >= 0]), np.unique(parent[parent >= 0])
        axes = np.array([["xyz".index(c) for c in order] for order in rotate_orders],
                        dtype=np.int64).reshape(-1, 3)
        return _CompiledLayout(
            scalars, np.where(used >= 0, np.searchsorted(scalars, used), -1), axes, parents,
            np.where(parent >= 0, np.searchsorted(parents, parent), -1))

    def world(self, vals: list, frames: int, block_bytes: int) -> list[np.ndarray]:
        """Each member's world matrices (compiled): (frames, 4, 4), or (1, 4, 4) for a
        member whose inputs are all constant (as the numpy path's member by member).
        Scalar inputs are (frames,) or (1,); parents (frames, 4, 4) or (1, 4, 4), gathered
        in blocks of frames of about `block_bytes`."""
        columns = [np.asarray(vals[i], dtype=np.float64).reshape(-1) for i in self.scalars]
        lengths = np.array([len(c) for c in columns], dtype=np.int64)
        start = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        step = (lengths > 1).astype(np.int64)
        values = np.concatenate(columns) if columns else np.zeros(0)
        varies = ((self.channels >= 0) & (step[self.channels] > 0)).any(axis=1)
        parent_varies = np.array([len(vals[i]) > 1 for i in self.parents] + [False])
        varies |= parent_varies[self.parent_row]  # row -1: the False appended
        out: list = [None] * len(self.channels)
        for members, count in ((np.flatnonzero(varies), frames), (np.flatnonzero(~varies), 1)):
            if len(members):
                world = self._members(members, count, values, start, step, vals, block_bytes)
                for m, n in enumerate(members):
                    out[n] = world[m]
        return out

    def _members(self, members, frames, values, start, step, vals, block_bytes) -> list:
        """World matrices (frames, 4, 4) of the members `members` (M,), in order. Long
        batches (≥ TransformBatchOp.LONG frames): the roots in one call, each member with
        a parent in its own call reading the parent's matrices in place; short ones: all
        in one call per block of frames, the parents gathered (a few hundred per-call
        overheads would cost more than the copy). The same arithmetic either way."""
        from rigc.kernels.xform_jit import world_matrices

        rows = self.parent_row[members]
        channels, axes = self.channels[members], self.axes[members]
        if frames >= TransformBatchOp.LONG:
            out: list = [None] * len(members)
            roots = np.flatnonzero(rows < 0)
            world = np.empty((len(roots), frames, 4, 4))
            world_matrices(values, start, step, channels[roots], axes[roots], rows[roots],
                           np.zeros((0, 1, 4, 4)), 0, frames, world)
            for m, w in zip(roots, world):
                out[m] = w
            for m in np.flatnonzero(rows >= 0):
                parent = np.ascontiguousarray(vals[self.parents[rows[m]]], dtype=np.float64)
                out[m] = np.empty((frames, 4, 4))
                world_matrices(values, start, step, channels[m:m + 1], axes[m:m + 1],
                               np.zeros(1, dtype=np.int64), parent[None], 0, frames,
                               out[m][None])
            return out
        used = np.unique(rows[rows >= 0])
        rows = np.where(rows >= 0, np.searchsorted(used, rows), -1)
        world = np.empty((len(members), frames, 4, 4))
        per = max(1, block_bytes // (128 * max(1, len(used))))
        for a in range(0, frames, per):
            b = min(frames, a + per)
            block = np.empty((len(used), b - a, 4, 4))
            for k, i in enumerate(self.parents[used]):
                p = vals[i]
                block[k] = p[a:b] if len(p) > 1 else p
            world_matrices(values, start, step, channels, axes, rows, block, a, b, world)
        return list(world)
