"""Build the rig description (rigc.evaluate.rig) from the builder once a spec is lowered.

The skeleton is every transform node in depth-first pre-order, siblings in
the order the spec declares them; its rest channels are the attributes'
static values after every phase (an IK handle placed on its end joint has
its final rest). A mesh's deformer stack is the node each stage was pushed
for (Builder.push_deformer) and the op writing that stage's points.
"""

from __future__ import annotations

import numpy as np

from rigc import slots
from rigc.compile.builder import Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS
from rigc.evaluate.ops import Op
from rigc.evaluate.rig import Deformer, MeshRig, Rig, Skeleton


def preorder(nodes: list[NodeInfo]) -> list[NodeInfo]:
    """Depth-first pre-order over the parent links, siblings and roots in list order."""
    names = {n.name for n in nodes}
    children: dict[str | None, list[NodeInfo]] = {}
    for n in nodes:
        children.setdefault(n.parent if n.parent in names else None, []).append(n)
    out: list[NodeInfo] = []
    stack = list(reversed(children.get(None, [])))
    while stack:
        n = stack.pop()
        out.append(n)
        stack += reversed(children.get(n.name, []))
    return out


_REST = [c for vec in ("translate", "rotate", "scale", "jointOrient", "rotateAxis")
         for c in CHANNELS[vec]]
_REST_DEFAULT = np.array([0.0] * 6 + [1.0] * 3 + [0.0] * 6)  # a channel a node lacks


def skeleton(b: Builder) -> Skeleton:
    nodes = preorder([n for n in b.nodes.values() if n.is_transform])
    row = {n.name: i for i, n in enumerate(nodes)}
    attrs = [a for n in nodes for a in n.attrs.values()]
    rest = np.array([[n.attrs[c].default if c in n.attrs else np.nan for c in _REST]
                     for n in nodes], dtype=np.float64).reshape(-1, 15)
    rest = np.where(np.isnan(rest), _REST_DEFAULT, rest)
    return Skeleton(
        names=[n.name for n in nodes], kinds=[n.kind for n in nodes],
        parents=np.array([row[n.parent] if n.parent is not None else -1 for n in nodes],
                         dtype=np.int64),
        translate=rest[:, 0:3], rotate=rest[:, 3:6], scale=rest[:, 6:9],
        joint_orient=rest[:, 9:12], rotate_axis=rest[:, 12:15],
        rotate_orders=[n.rotate_order for n in nodes],
        segment_scale_compensate=np.array(
            [n.segment_scale_compensate and n.parent is not None for n in nodes], dtype=bool),
        computed=np.array([n.world_op for n in nodes], dtype=bool),
        world_slots=[b.world(n.name) for n in nodes],
        attr_owner=np.repeat(np.arange(len(nodes), dtype=np.int64),
                             [len(n.attrs) for n in nodes]),
        attr_names=[name for n in nodes for name in n.attrs], attr_kinds=[a.value_type for a in attrs],
        # float64 arrays take a missing limit (None) as NaN
        attr_values=np.array([[a.default for a in attrs], [a.minimum for a in attrs],
                              [a.maximum for a in attrs]], dtype=np.float64).T.reshape(-1, 3))


def describe(b: Builder, ops: list[Op]) -> Rig:
    """The rig description of the scheduled, fused `ops`."""
    stages = {slots.points(name, k) for name, rec in b.meshes.items()
              for k in range(rec.deformers + 1)}
    writer = {s: i for i, op in enumerate(ops) for s in op.outputs if s in stages}
    meshes = []
    for name, rec in b.meshes.items():
        stages = [slots.points(name, k) for k in range(rec.deformers + 1)]
        deformers = []
        for slot, node in zip(stages[1:], rec.stack):
            op = ops[writer[slot]]
            envelope = slots.attribute(node, "envelope") if "envelope" in b.nodes[node].attrs else None
            deformers.append(Deformer(kind=op.OPCODE, name=node, op=writer[slot],
                                      inputs=tuple(op.inputs), envelope=envelope,
                                      export=op.export_mode()))
        meshes.append(MeshRig(name=name, source=writer[stages[0]], deformers=deformers))
    return Rig(skeleton=skeleton(b), meshes=meshes)
