"""Transform hierarchy: parents resolved, cycles named, rest pose, world ops.

Every node declared with `is_transform` (joints, locators, controls, IK
handles) gets standard channels and one TransformOp that computes its world
matrix from its channels and its parent's world matrix. Parents come before
children in the op list; the scheduler keeps that order where it can.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.evaluate.ops import EvalContext, Op
from rigc.kernels.xform import compose, local_matrix

CHANNELS = {
    "translate": ("translateX", "translateY", "translateZ"),
    "rotate": ("rotateX", "rotateY", "rotateZ"),
    "scale": ("scaleX", "scaleY", "scaleZ"),
    "rotateAxis": ("rotateAxisX", "rotateAxisY", "rotateAxisZ"),
    "jointOrient": ("jointOrientX", "jointOrientY", "jointOrientZ"),
}
SHORT = {"translate": "t", "rotate": "r", "scale": "s", "rotateAxis": "ra", "jointOrient": "jo"}


def transform_attrs(values: dict[str, tuple[float, float, float]]):
    """Standard channel attributes (and their short aliases) for a transform node.

    `values` maps a vector name (translate, rotate, scale, rotateAxis,
    jointOrient) to its static value; jointOrient only for joints.
    """
    attrs: dict[str, AttrDef] = {}
    aliases: dict[str, str] = {}
    for vec, value in values.items():
        for axis, long, v in zip("xyz", CHANNELS[vec], value):
            attrs[long] = AttrDef(default=float(v))
            aliases[SHORT[vec] + axis] = long
    return attrs, aliases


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


def transform_nodes(b: Builder) -> list[NodeInfo]:
    return [n for n in b.nodes.values() if n.is_transform]


def resolve_hierarchy(b: Builder) -> list[str]:
    """Check parents, reject cycles (naming the path), return parent-first order."""
    nodes = {n.name: n for n in transform_nodes(b) if not n.world_op}
    for n in nodes.values():
        if n.parent is not None:
            parent = b.node(n.parent, n.extra_marks["parent"], transform=True, what="parent")
            if parent.world_op:
                raise SpecError(f"'{n.parent}' ({parent.kind}) cannot have children",
                                n.extra_marks["parent"])
    order: list[str] = []
    state: dict[str, int] = {}  # 1 visiting, 2 done
    for start in nodes:
        path = []
        name = start
        while name is not None and state.get(name) != 2:
            if state.get(name) == 1:
                cycle = path[path.index(name):] + [name]
                raise SpecError("parent cycle: " + " -> ".join(cycle),
                                nodes[name].extra_marks["parent"])
            state[name] = 1
            path.append(name)
            name = nodes[name].parent
        for visited in reversed(path):
            state[visited] = 2
            order.append(visited)
    _rest_world(b, order)
    return order


def _static_vec(node: NodeInfo, vec: str) -> np.ndarray:
    return np.array([node.attrs[c].default for c in CHANNELS[vec]], dtype=np.float64)


def _rest_world(b: Builder, order: list[str]) -> None:
    """Rest-pose world matrices from static values (bind pose, procedural meshes)."""
    for name in order:
        n = b.nodes[name]
        info = n
        jo = _static_vec(n, "jointOrient") if "jointOrientX" in n.attrs else None
        ips = None
        if info.segment_scale_compensate and n.parent is not None:
            ips = _static_vec(b.nodes[n.parent], "scale")
        local = local_matrix(_static_vec(n, "translate"), _static_vec(n, "rotate"),
                             _static_vec(n, "scale"), info.rotate_order, jo,
                             _static_vec(n, "rotateAxis"), ips)
        parent = b.rest_world[n.parent] if n.parent is not None else None
        b.rest_world[name] = compose(parent, local)


def emit_transform_ops(b: Builder, order: list[str]) -> None:
    for name in order:
        n = b.nodes[name]
        info = n
        inputs = []
        if n.parent is not None:
            inputs.append(b.world(n.parent))
        vecs = ["translate", "rotate", "scale", "rotateAxis"]
        has_jo = "jointOrientX" in n.attrs
        if has_jo:
            vecs.append("jointOrient")
        for vec in vecs:
            inputs += [f"{name}.{c}" for c in CHANNELS[vec]]
        ssc = info.segment_scale_compensate and n.parent is not None
        if ssc:
            inputs += [f"{n.parent}.{c}" for c in CHANNELS["scale"]]
        b.emit(TransformOp(label=f"{n.kind} {name}", inputs=tuple(inputs),
                           outputs=(b.world(name),), origin=b.origin(n.mark),
                           rotate_order=info.rotate_order, has_parent=n.parent is not None,
                           has_joint_orient=has_jo, inverse_parent_scale=ssc))
