"""Human to beast: one attribute blends the mesh and the skeleton's proportions.

    deformers:
      - type: humanToBeast
        name: beast                     # attribute beast.blend (0 human .. 1 beast)
        mesh: body
        beastMesh: beast_body.obj       # the mesh's vertices, in its order, as the beast
        joints:                         # the beast's proportions
          elbow: {translate: [36, 0, 0]}
          wrist: {translate: [30, 0, 0], jointOrient: [0, 0, -10]}
      - {type: skinCluster, mesh: body, ...}

With b = blend × envelope per frame:
* the bind-space mesh blends as a blend shape: rest + b (beast - human);
* each listed joint's translate becomes base + b (beast - rest) and its
  jointOrient the slerp from its base orientation to the beast's (a
  blending driver: these channels may still be animated, not constrained);
* the rest (bind) world matrices of the listed joints and everything under
  them are recomputed per frame from the blended rest values and published
  in b.state["bind_slots"]; every skin cluster bound to those nodes uses
  them instead of its static bind, so at the rest pose the skinning is the
  identity and the output is exactly the blended mesh: the skin is never
  transformed twice.
A muscle influence under a blended joint keeps its human bind (not supported).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS
from rigc.errors import SpecError
from rigc.nodes.blend_shape import check_bind_space, read_shape_file, sparse_rows
from rigc.nodes.registry import NodeKind
from rigc.ops.beast import BeastSkeletonOp
from rigc.ops.blend_shape import BlendShapeOp
from rigc.spec.base import Identifier, StrictModel, Vec3
from rigc import slots


class BeastJoint(StrictModel):
    translate: Vec3 | None = None
    jointOrient: Vec3 | None = None


class HumanToBeastSpec(StrictModel):
    type: Literal["humanToBeast"]
    name: Identifier
    mesh: Identifier
    beastMesh: str
    joints: dict[Identifier, BeastJoint] = Field(min_length=1)
    blend: float = 0.0
    envelope: float = 1.0


def declare(item: HumanToBeastSpec, b: Builder) -> None:
    b.add_node(NodeInfo(name=item.name, kind="humanToBeast", mark=b.mark(item, "type"),
                        attrs={"blend": AttrDef(default=item.blend),
                               "envelope": AttrDef(default=item.envelope)}))


def _static(b: Builder, node: str, vec: str) -> np.ndarray:
    return np.array([b.nodes[node].attrs[c].default for c in CHANNELS[vec]], dtype=np.float64)


def _affected(b: Builder, roots: list[str]) -> list[str]:
    """The listed joints and every transform under them, parents first."""
    order = [n for n in b.nodes.values() if n.is_transform and not n.world_op]
    inside = set(roots)
    changed = True
    while changed:
        changed = False
        for n in order:
            if n.name not in inside and n.parent in inside:
                inside.add(n.name)
                changed = True
    depth = {}

    def level(name: str) -> int:
        if name not in depth:
            parent = b.nodes[name].parent
            depth[name] = 0 if parent is None else level(parent) + 1
        return depth[name]

    names = list(b.nodes)
    return sorted(inside, key=lambda n: (level(n), names.index(n)))


def drive(item: HumanToBeastSpec, b: Builder) -> None:
    label = f"humanToBeast {item.name}"
    published = b.state.setdefault("bind_slots", {})
    for joint, given in item.joints.items():
        mark = b.mark(item, "joints", joint, key=True)
        info = b.node(joint, mark, transform=True, what="joint")
        if info.world_op:
            raise SpecError(f"'{joint}' ({info.kind}) has no rest channels to blend", mark)
        if given.translate is None and given.jointOrient is None:
            raise SpecError(f"beast joint '{joint}' needs 'translate' and/or 'jointOrient'", mark)
        if given.jointOrient is not None and "jointOrientX" not in info.attrs:
            raise SpecError(f"'{joint}' is a {info.kind}, it has no jointOrient", mark)
        for vec in ("translate", "jointOrient"):
            if getattr(given, vec) is not None:
                for c in CHANNELS[vec]:
                    b.drive(slots.attribute(joint, c), label, mark, blends=True)
    for node in _affected(b, list(item.joints)):
        if node in published:
            raise SpecError(f"'{node}' is re-proportioned twice (its bind matrix is already "
                            "blended by another humanToBeast)", b.mark(item, "joints"))
        published[node] = slots.attribute(node, "bindMatrix")


def lower(item: HumanToBeastSpec, b: Builder) -> None:
    mesh = b.mesh(item.mesh, b.mark(item, "mesh"))
    check_bind_space(b, item.mesh, f"humanToBeast '{item.name}'", b.mark(item, "type"))
    shape = read_shape_file(b, item.beastMesh, mesh, f"humanToBeast '{item.name}' beastMesh",
                            b.mark(item, "beastMesh"))
    index, delta = sparse_rows(shape - mesh.rest)
    src, dst = b.push_deformer(item.mesh, item.name)
    inputs = (slots.attribute(item.name, "blend"), slots.attribute(item.name, "envelope"))
    b.emit(BlendShapeOp(label=f"humanToBeast {item.name} (mesh)", inputs=(src, *inputs),
                        outputs=(dst,), origin=b.origin(b.mark(item, "type")),
                        index=index.astype(np.int64), delta=delta,
                        ptr=np.array([0, len(index)], dtype=np.int64), knots=np.ones(1),
                        target_ptr=np.array([0, 1], dtype=np.int64), vertex_count=len(mesh.rest),
                        target_names=[item.name]))
    _lower_skeleton(item, b, inputs)


def _lower_skeleton(item: HumanToBeastSpec, b: Builder, inputs: tuple[str, str]) -> None:
    nodes = _affected(b, list(item.joints))
    position = {n: i for i, n in enumerate(nodes)}
    parent, fixed, rest, beast, blend_t, blend_jo = [], [], [], [], [], []
    base_slots, channel_slots = [], []
    for name in nodes:
        info = b.nodes[name]
        p = info.parent
        parent.append(position.get(p, -1))
        fixed.append(b.rest_world[p] if p is not None and p not in position else np.eye(4))
        has_jo = "jointOrientX" in info.attrs
        jo = _static(b, name, "jointOrient") if has_jo else np.zeros(3)
        ips = _static(b, p, "scale") if info.segment_scale_compensate and p is not None \
            else np.ones(3)
        rest.append([_static(b, name, v) for v in ("translate", "rotate", "scale", "rotateAxis")]
                    + [jo, ips])
        given = item.joints.get(name, None)
        t = given.translate if given is not None and given.translate is not None else None
        o = given.jointOrient if given is not None and given.jointOrient is not None else None
        beast.append([rest[-1][0] if t is None else np.array(t, dtype=np.float64),
                      jo if o is None else np.array(o, dtype=np.float64)])
        blend_t.append(t is not None)
        blend_jo.append(o is not None)
        for vec, on in (("translate", t is not None), ("jointOrient", o is not None)):
            if on:
                channel_slots += [slots.attribute(name, c) for c in CHANNELS[vec]]
                base_slots += [b.base(slots.attribute(name, c)) for c in CHANNELS[vec]]
    b.emit(BeastSkeletonOp(label=f"humanToBeast {item.name} (skeleton)",
                           inputs=(*inputs, *base_slots),
                           outputs=(*channel_slots, *[slots.attribute(n, "bindMatrix") for n in nodes]),
                           origin=b.origin(b.mark(item, "type")),
                           parent=np.array(parent, dtype=np.int64), fixed_parent=np.array(fixed),
                           rest=np.array(rest, dtype=np.float64),
                           beast=np.array(beast, dtype=np.float64),
                           blend_t=np.array(blend_t), blend_jo=np.array(blend_jo),
                           orders=[b.nodes[n].rotate_order for n in nodes]))


KINDS = [NodeKind(section="deformers", model=HumanToBeastSpec, type="humanToBeast", declare=declare,
              drive=drive, lower=lower)]
