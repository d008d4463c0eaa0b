"""Joint placement and orientation at compile time: `position:` and `orient:` on joints.

`position: [x, y, z]` places a joint in world space (rest pose) instead of a
parent-relative `translate`; the translate is solved from the parent's rest
world matrix.

`orient: {aim: x, up: y, worldUp: [0, 1, 0]}` (or `upObject: NODE`) computes
the joint's jointOrient as Maya's Orient Joint does (`joint -e -orientJoint
xyz -secondaryAxisOrient yup -children`):
- the aim axis points from the joint to its first child joint (in spec
  order), or to `aimAt: NODE`;
- the up axis points along the part of the world up (`worldUp`, or the
  direction from the joint to `upObject`) perpendicular to the aim;
- the third axis completes a right-handed frame;
- a joint with no child joint (an end joint) takes its parent's orientation;
- a joint's `orient` applies to its descendant joints too, unless one gives
  its own (`orient: false` stops it there).
Degenerate up (the aim parallel to the up reference): the parent's up axis
is used when the parent was oriented, else the world axis most perpendicular
to the aim (+Z, then +X, then +Y on ties). World positions of every node at
or below a placed or oriented joint are kept: their translates are solved
again after their parent turned. The joint's rest rotate and rotateAxis are
honoured (the rest orientation is the computed one); a scaled parent
contributes only its rotation (the polar factor).

All math is float64 on the builder's rest world matrices (4, 4), parents
first (`order` from resolve_hierarchy).
"""

from __future__ import annotations

import numpy as np

from rigc.compile.builder import Builder
from rigc.compile.hierarchy import CHANNELS, update_rest_world
from rigc.errors import SpecError
from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler, orthonormalize

_AXES = {"x": 0, "y": 1, "z": 2}
_FALLBACK = (2, 0, 1)  # world axes tried for a degenerate up: +Z, +X, +Y


def place_and_orient(b: Builder, order: list[str]) -> None:
    """Apply every joint's `position` and `orient` (recorded by declare) to the rest pose."""
    placed = b.state.get("joint:position", {})
    oriented = b.state.get("joint:orient", {})
    if not placed and not oriented:
        return
    effective = _effective_orient(b, order, oriented)
    touched = _touched(b, order, set(placed) | set(effective))
    moved = set(touched)
    for name in touched:  # positions first: every world position is then fixed
        if name in placed:
            _set_translate(b, name, np.asarray(placed[name][0], dtype=np.float64))
        update_rest_world(b, [name])
    world = {name: b.rest_world[name][:3, 3].copy() for name in order}
    children = _first_child_joints(b)
    for name in touched:
        node = b.nodes[name]
        if node.parent in moved:
            _set_translate(b, name, world[name])
        if name in effective:
            spec, mark = effective[name]
            target = _target_rotation(b, name, spec, mark, world, children.get(name),
                                      effective)
            _set_joint_orient(b, name, target)
        update_rest_world(b, [name])


def _effective_orient(b: Builder, order, oriented) -> dict:
    """name -> (JointOrientSpec, mark) for each joint oriented by its own or an ancestor's orient."""
    out = {}
    for name in order:
        node = b.nodes[name]
        if node.kind != "joint":
            continue
        if name in oriented:
            spec, mark = oriented[name]
            if spec is not False:
                out[name] = (spec, mark)
        elif node.parent in out:
            out[name] = out[node.parent]
            if node.extra_marks.get("jointOrient") is not None:
                raise SpecError(f"joint '{name}' gives a jointOrient, but the orient of "
                                f"'{_root_of(b, name, oriented)}' computes it (write "
                                "'orient: false' on it to keep its own)",
                                node.extra_marks["jointOrient"])
    return out


def _root_of(b: Builder, name: str, oriented) -> str:
    while name not in oriented:
        name = b.nodes[name].parent
    return name


def _touched(b: Builder, order, roots: set[str]) -> list[str]:
    """Nodes (parents first) that are placed, oriented, or below one of those."""
    out: list[str] = []
    seen: set[str] = set()
    for name in order:
        if name in roots or b.nodes[name].parent in seen:
            seen.add(name)
            out.append(name)
    return out


def _first_child_joints(b: Builder) -> dict[str, str]:
    out: dict[str, str] = {}
    for node in b.nodes.values():
        if node.kind == "joint" and node.parent is not None:
            out.setdefault(node.parent, node.name)
    return out


def _parent_world(b: Builder, name: str) -> np.ndarray:
    parent = b.nodes[name].parent
    return np.eye(4) if parent is None else b.rest_world[parent]


def _set_translate(b: Builder, name: str, world_position: np.ndarray) -> None:
    """The translate that puts `name`'s origin at `world_position` under its parent."""
    local = np.linalg.solve(_parent_world(b, name), np.append(world_position, 1.0))[:3]
    for channel, value in zip(CHANNELS["translate"], local):
        b.nodes[name].attrs[channel].default = float(value)


def _set_joint_orient(b: Builder, name: str, target: np.ndarray) -> None:
    """jointOrient so the rest world rotation of `name` is `target` (3, 3).

    world linear = P · IS · JO · R · RA · S (P the parent's, IS its inverse scale under
    segment scale compensation): JO = Q^T · target · (R · RA)^T, Q = rotation of P · IS.
    """
    node = b.nodes[name]
    attrs = node.attrs
    lin = _parent_world(b, name)[:3, :3]
    if node.segment_scale_compensate and node.parent is not None:
        lin = lin / np.array([b.nodes[node.parent].attrs[c].default
                              for c in CHANNELS["scale"]])[None, :]
    rotate = [attrs[c].default for c in CHANNELS["rotate"]]
    axis = [attrs[c].default for c in CHANNELS["rotateAxis"]]
    own = euler_to_matrix(np.radians(rotate), node.rotate_order) @ \
        euler_to_matrix(np.radians(axis), "xyz")
    jo = orthonormalize(lin).T @ target @ own.T
    for channel, value in zip(CHANNELS["jointOrient"],
                              np.degrees(matrix_to_euler(jo, "xyz"))):
        attrs[channel].default = float(value)


def _target_rotation(b: Builder, name: str, spec, mark, world, child, effective) -> np.ndarray:
    """(3, 3) world rotation: columns are the joint's X, Y, Z axes in world space."""
    aim_at = spec.aimAt or child
    if aim_at is None:  # an end joint: its parent's orientation
        return orthonormalize(_parent_world(b, name)[:3, :3])
    if aim_at not in world:
        b.node(aim_at, mark, transform=True, what="aimAt node")  # unknown: a located error
        raise SpecError(f"aimAt '{aim_at}' has no rest position to aim at", mark)
    here = world[name]
    aim = world[aim_at] - here
    size = max(1.0, float(np.abs(here).max()))
    if np.linalg.norm(aim) <= 1e-9 * size:
        raise SpecError(f"joint '{name}' cannot aim at '{aim_at}': they are at the same place",
                        mark)
    aim = aim / np.linalg.norm(aim)
    if spec.upObject is not None:
        if spec.upObject not in world:
            b.node(spec.upObject, mark, transform=True, what="upObject")
            raise SpecError(f"upObject '{spec.upObject}' has no rest position", mark)
        reference = world[spec.upObject] - here
    else:
        reference = np.asarray(spec.worldUp, dtype=np.float64)
    up = _perpendicular(reference, aim)
    if up is None:
        up = _fallback_up(b, name, spec, aim, effective)
    ia, sa = _axis(spec.aim)
    iu, su = _axis(spec.up)
    cols = np.zeros((3, 3))
    cols[:, ia] = sa * aim
    cols[:, iu] = su * up
    third = 3 - ia - iu
    cols[:, third] = (1.0 if (iu - ia) % 3 == 1 else -1.0) * np.cross(cols[:, ia], cols[:, iu])
    return cols


def _perpendicular(reference: np.ndarray, aim: np.ndarray) -> np.ndarray | None:
    """The unit part of `reference` perpendicular to unit `aim`, or None if (nearly) none."""
    length = float(np.linalg.norm(reference))
    if length == 0.0:
        return None
    u = reference - (reference @ aim) * aim
    norm = float(np.linalg.norm(u))
    return None if norm <= 1e-9 * length else u / norm


def _fallback_up(b: Builder, name: str, spec, aim: np.ndarray, effective) -> np.ndarray:
    """Up for an aim parallel to the up reference: the parent's up axis, else a world axis."""
    parent = b.nodes[name].parent
    if parent in effective:
        iu, su = _axis(effective[parent][0].up)
        up = _perpendicular(su * b.rest_world[parent][:3, iu], aim)
        if up is not None:
            return up
    axis = min(_FALLBACK, key=lambda k: abs(aim[k]))  # ties keep Z, X, Y; |aim[k]| <= 0.58
    return _perpendicular(np.eye(3)[axis], aim)


def _axis(text: str) -> tuple[int, float]:
    """'x' -> (0, +1), '-z' -> (2, -1)."""
    return _AXES[text[-1]], (-1.0 if text.startswith("-") else 1.0)
