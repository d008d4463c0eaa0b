"""What every IK kind shares: the handle node, the joint chain, FK in, channels out.

An IK handle is a transform node (it can be parented; unparented, its
translate is its world position) with the attributes `twist` (degrees),
`ikBlend` (1 = IK, 0 = FK) and `stretch` (0/1), plus its kind's own. It is a
*blending* driver of its chain: it claims the rotate channels of every chain
joint but the end joint (which its parent carries) and the translate channels
of the joints after the start (stretch scales them; spline IK also moves the
start onto its curve). Its op rebuilds the FK chain from the joints' base
channels (the chain's TransformOps run after it and read its outputs), solves
in world space (rigc.kernels.ik), and writes channels back:

* rotate: the IK world rotations are turned into local rotations, then into
  rotate channels on the Euler branch nearest the FK channels (no flips);
  for 0 < ikBlend < 1 each joint's local rotation is the quaternion slerp of
  its FK and IK ones; ikBlend 0 writes the FK channels exactly;
* translate: FK translate times the bone's stretch factor (1 without
  stretch), blended linearly.

Chain joints are assumed unscaled (or uniformly scaled): rotations are
carried as pure rotations, positions use the full matrices.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import Field

from rigc.compile.builder import AttrDef, Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS, resolve_hierarchy, transform_attrs
from rigc.errors import EvalError, Mark, SpecError
from rigc.evaluate.ops import Op
from rigc.kernels.channels import world_rotation_to_rotate_matrix, world_translation_to_channels
from rigc.kernels.ik import check_bone_lengths
from rigc.kernels.rotation import (euler_to_matrix, matrix_to_euler, orthonormalize,
                                   quat_from_matrix, quat_slerp, quat_to_matrix)
from rigc.kernels.xform import local_matrix
from rigc.spec.base import Identifier, StrictModel, Vec3


class HandleSpec(StrictModel):
    """Fields every IK handle has; the kinds add their own."""

    name: Identifier
    startJoint: Identifier
    endJoint: Identifier
    parent: Identifier | None = None
    translate: Vec3 | None = None  # default: the end joint's rest position
    twist: float = 0.0  # degrees
    ikBlend: float = Field(1.0, ge=0, le=1)
    stretch: bool = False


# -- build ---------------------------------------------------------------------

def declare_handle(item: HandleSpec, b: Builder, extra: dict[str, AttrDef],
                   aliases: dict[str, str]) -> None:
    attrs, short = transform_attrs({"translate": item.translate or (0.0, 0.0, 0.0),
                                    "rotate": (0.0, 0.0, 0.0), "scale": (1.0, 1.0, 1.0),
                                    "rotateAxis": (0.0, 0.0, 0.0)})
    attrs["twist"] = AttrDef(default=item.twist)
    attrs["ikBlend"] = AttrDef(default=item.ikBlend, minimum=0.0, maximum=1.0)
    attrs["stretch"] = AttrDef(default=float(item.stretch), minimum=0.0, maximum=1.0, kind="bool")
    attrs.update(extra)
    short.update({"twi": "twist", "ikb": "ikBlend"}, **aliases)
    info = NodeInfo(name=item.name, kind="ikHandle", mark=b.mark(item, "name"), attrs=attrs,
                    aliases=short, parent=item.parent, is_transform=True)
    if item.parent is not None:
        info.extra_marks["parent"] = b.mark(item, "parent")
    b.add_node(info)


def resolve_chain(item: HandleSpec, b: Builder) -> list[str]:
    """startJoint ... endJoint, walking parents up from the end; bones checked."""
    b.node(item.startJoint, b.mark(item, "startJoint"), transform=True, what="joint")
    chain = [item.endJoint]
    info = b.node(item.endJoint, b.mark(item, "endJoint"), transform=True, what="joint")
    while info.name != item.startJoint:
        if info.parent is None:
            raise SpecError(f"endJoint '{item.endJoint}' is not below startJoint "
                            f"'{item.startJoint}' in the hierarchy", b.mark(item, "endJoint"))
        info = b.nodes[info.parent]
        chain.append(info.name)
    chain.reverse()
    if len(chain) < 2:
        raise SpecError("an IK chain needs an endJoint below its startJoint",
                        b.mark(item, "endJoint"))
    for name in chain:
        if b.nodes[name].kind != "joint":
            raise SpecError(f"'{name}' is a {b.nodes[name].kind}; an IK chain is made of joints",
                            b.mark(item, "endJoint"))
    rest = np.array([b.rest_world[n][:3, 3] for n in chain])
    try:
        check_bone_lengths(rest)
    except ValueError:
        lengths = np.linalg.norm(np.diff(rest, axis=0), axis=1)
        i = int(np.argmin(lengths))
        raise SpecError(f"zero-length bone {chain[i]} -> {chain[i + 1]} in the chain of IK "
                        f"handle '{item.name}': IK needs distinct joint positions",
                        b.mark(item, "endJoint")) from None
    return chain


def place_handle(item: HandleSpec, b: Builder, chain: list[str]) -> None:
    """Without `translate`, put the handle at the end joint's rest position."""
    if item.translate is not None:
        return
    parent = b.rest_world[item.parent] if item.parent is not None else None
    t = world_translation_to_channels(b.rest_world[chain[-1]][:3, 3], parent)
    node = b.nodes[item.name]
    for c, v in zip(CHANNELS["translate"], t):
        node.attrs[c].default = float(v)
    resolve_hierarchy(b)  # the handle's (and its children's) rest world moved


def claim_chain(b: Builder, chain: list[str], label: str, mark: Mark, move_start: bool) -> None:
    for name in chain[:-1]:
        for c in CHANNELS["rotate"]:
            b.drive(f"{name}.{c}", label, mark, blends=True)
    for name in chain[0 if move_start else 1:]:
        for c in CHANNELS["translate"]:
            b.drive(f"{name}.{c}", label, mark, blends=True)


def chain_fields(b: Builder, chain: list[str], move_start: bool) -> dict:
    """Inputs, outputs and op fields describing the chain (see ChainOp)."""
    first = b.nodes[chain[0]]
    inputs = [b.world(first.parent)] if first.parent is not None else []
    for name in chain:
        for vec in ("translate", "rotate", "scale", "rotateAxis", "jointOrient"):
            inputs += [b.base(f"{name}.{c}") for c in CHANNELS[vec]]
    ssc = [b.nodes[n].segment_scale_compensate and b.nodes[n].parent is not None for n in chain]
    if ssc[0]:
        inputs += [f"{first.parent}.{c}" for c in CHANNELS["scale"]]
    outputs = [f"{n}.{c}" for n in chain[:-1] for c in CHANNELS["rotate"]]
    outputs += [f"{n}.{c}" for n in chain[0 if move_start else 1:] for c in CHANNELS["translate"]]
    return dict(inputs=inputs, outputs=outputs, joints=list(chain), has_parent=first.parent
                is not None, rotate_orders=[b.nodes[n].rotate_order for n in chain], ssc=ssc,
                move_start=move_start)


# -- evaluation ------------------------------------------------------------------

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
              blend: np.ndarray, stretched: np.ndarray) -> None:
        """Channels from the solved chain, blended with FK by `blend` (F,) in [0, 1];
        `stretched` (F,) bool: frames whose bone lengths may differ from FK's."""
        w = np.clip(blend, 0.0, 1.0)
        out = iter(self.outputs)

        def put(values: np.ndarray) -> None:
            for row in np.ascontiguousarray(np.moveaxis(values, -1, 0)):
                env[next(out)] = row

        N = len(self.joints)
        for i in range(N - 1):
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
