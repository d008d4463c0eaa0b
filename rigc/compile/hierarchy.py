"""Transform hierarchy: parents resolved, cycles named, rest pose, world ops.

Every node declared with `is_transform` (joints, locators, controls, IK
handles) gets standard channels and one TransformOp (rigc.ops.transforms)
that computes its world matrix from its channels and its parent's world
matrix. Parents come before children in the op list; the scheduler keeps
that order where it can.
"""

from __future__ import annotations

import numpy as np

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.errors import SpecError
from rigc.kernels.xform import compose, local_matrix
from rigc.ops.transforms import TransformOp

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
