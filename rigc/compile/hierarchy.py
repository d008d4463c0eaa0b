"""Transform hierarchy: parents resolved, cycles named, rest pose, world ops.

Every node declared with `is_transform` (joints, locators, controls, IK
handles) gets standard channels and one TransformOp (rigc.ops.transforms)
that computes its world matrix from its channels and its parent's world
matrix. Parents come before children in the op list; the scheduler keeps
that order where it can.
"""

from __future__ import annotations

import numpy as np

from rigc import slots
from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.kernels.xform import local_matrix
from rigc.ops.transforms import TransformOp
from rigc.spec.base import CHANNELS, SHORT

# the channels every transform has
_STATIC = CHANNELS["translate"] + CHANNELS["rotate"] + CHANNELS["scale"] + CHANNELS["rotateAxis"]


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


def refresh_rest_world(b: Builder, name: str) -> None:
    """Recompute the rest world matrices of `name` and everything below it, after its
    static channels changed (an IK handle placed on its end joint); the rest is unchanged."""
    children = b.state.get("hierarchy:children")
    if children is None:
        children = b.state["hierarchy:children"] = {}
        for n in transform_nodes(b):
            if not n.world_op and n.parent is not None:
                children.setdefault(n.parent, []).append(n.name)
    subtree = [name]
    for parent in subtree:  # breadth first: parents before children
        subtree += children.get(parent, ())
    _rest_world(b, subtree)


def update_rest_world(b: Builder, names: list[str]) -> None:
    """Recompute the rest world matrices of `names` (parents first) from their static
    channels; every other node keeps its own (joint placement changes one node at a time)."""
    _rest_world(b, names)


def _rest_world(b: Builder, order: list[str]) -> None:
    """Rest-pose world matrices from static values (bind pose, procedural meshes).

    `order` lists parents before children; a parent not in it already has its rest
    world. The math of local_matrix and compose per node, batched: one local_matrix
    call per group of nodes that take the same branches in it (rotate order, nonzero
    joint orient, nonzero rotate axis, segment scale compensation), so every matrix is
    bit for bit the one a call per node gives; then parents first, one matmul per depth.
    """
    if not order:
        return
    nodes = [b.nodes[name] for name in order]
    count = len(nodes)
    channels = np.array([[n.attrs[c].default for c in _STATIC] for n in nodes], dtype=np.float64)
    jo = np.zeros((count, 3))
    ips = np.ones((count, 3))
    has_ips = np.zeros(count, dtype=bool)
    index = {name: i for i, name in enumerate(order)}
    parent = np.full(count, -1)  # index in `order`; -1: a root or a parent outside `order`
    depth = np.zeros(count, dtype=np.int64)
    outside = []  # members whose parent is not in `order`
    for i, n in enumerate(nodes):
        if "jointOrientX" in n.attrs:
            jo[i] = [n.attrs[c].default for c in CHANNELS["jointOrient"]]
        if n.parent is None:
            continue
        if n.segment_scale_compensate:
            has_ips[i] = True
            ips[i] = [b.nodes[n.parent].attrs[c].default for c in CHANNELS["scale"]]
        j = index.get(n.parent)
        if j is None:
            outside.append(i)
        else:
            parent[i] = j
            depth[i] = depth[j] + 1
    t, r, s, ra = channels[:, 0:3], channels[:, 3:6], channels[:, 6:9], channels[:, 9:12]
    orders = list(dict.fromkeys(n.rotate_order for n in nodes))
    order_id = np.array([orders.index(n.rotate_order) for n in nodes])
    # np.any per node, as local_matrix decides (NaN counts as nonzero there too)
    group = order_id * 8 + jo.any(axis=1) * 4 + ra.any(axis=1) * 2 + has_ips
    local = np.empty((count, 4, 4))
    for key in np.unique(group):
        m = np.flatnonzero(group == key)
        local[m] = local_matrix(t[m], r[m], s[m], orders[key // 8], jo[m] if key & 4 else None,
                                ra[m], ips[m] if key & 1 else None)
    world = local.copy()
    if outside:
        world[outside] = np.matmul(np.array([b.rest_world[nodes[i].parent] for i in outside]),
                                   local[outside])
    by_depth = np.argsort(depth, kind="stable")
    ends = np.cumsum(np.bincount(depth))
    for start, end in zip(ends[:-1], ends[1:]):
        m = by_depth[start:end]
        world[m] = np.matmul(world[parent[m]], local[m])
    for name, matrix in zip(order, world):
        b.rest_world[name] = matrix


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
            inputs += [slots.attribute(name, c) for c in CHANNELS[vec]]
        ssc = info.segment_scale_compensate and n.parent is not None
        if ssc:
            inputs += [slots.attribute(n.parent, c) for c in CHANNELS["scale"]]
        b.emit(TransformOp(label=f"{n.kind} {name}", inputs=tuple(inputs),
                           outputs=(b.world(name),), origin=b.origin(n.mark),
                           rotate_order=info.rotate_order, has_parent=n.parent is not None,
                           has_joint_orient=has_jo, inverse_parent_scale=ssc))
