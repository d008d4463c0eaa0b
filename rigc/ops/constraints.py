"""Constraint ops: orient, point, scale, parent, aim (spec and semantics:
rigc.nodes.constraints)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels import constraint as ck
from rigc.kernels.channels import world_rotation_to_rotate_matrix, world_translation_to_channels
from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler, orthonormalize


class _Inputs:
    """Reads an op's inputs in order."""

    def __init__(self, env, slots):
        self.env, self.slots, self.i = env, slots, 0

    def take(self, n: int = 1) -> list[np.ndarray]:
        out = [self.env[s] for s in self.slots[self.i:self.i + n]]
        self.i += n
        return out

    def vec(self) -> np.ndarray:
        return np.stack(np.broadcast_arrays(*self.take(3)), axis=-1)


@dataclass
class _ConstraintOp(Op):
    """inputs: N target worlds, N weights, blend, [parent world], then per type.

    outputs: the claimed channels, translate before rotate, x before z.
    """

    n_targets: int = 1
    has_parent: bool = False
    axes: list = field(default_factory=list)  # claimed channel indices
    offsets: np.ndarray = None  # per target, type-specific

    def _common(self, env):
        src = _Inputs(env, self.inputs)
        targets = np.stack(np.broadcast_arrays(*src.take(self.n_targets)), axis=-3)  # (F,N,4,4)
        weights = np.stack(np.broadcast_arrays(*src.take(self.n_targets)), axis=-1)  # (F,N)
        weights, has_weight = ck.normalized_weights(weights)
        blend = np.clip(src.take()[0], 0.0, 1.0)
        effective = np.where(has_weight, blend, 0.0)
        parent = src.take()[0] if self.has_parent else None
        return src, targets, weights, effective, parent

    def _write(self, env, values: np.ndarray, first: int = 0) -> int:
        for k, i in enumerate(self.axes):
            env[self.outputs[first + k]] = np.ascontiguousarray(values[..., i])
        return first + len(self.axes)


def _blend_linear(base: np.ndarray, target: np.ndarray, effective: np.ndarray) -> np.ndarray:
    return base + effective[..., None] * (target - base)


def channels_world_rotation(parent, rotate, jo, ra, rotate_order: str) -> np.ndarray:
    """The world rotation P · JO · R · RA whose channels (world_rotation_to_rotate_matrix) are
    exactly `rotate` (degrees), P the parent's orthonormalised world 3x3 (identity if None).

    The rotation ops map world rotations to channels through this frame, so an offset taken
    against it (maintainOffset) reproduces the rest channels even under a sheared parent.
    """
    r = euler_to_matrix(np.radians(rotate), rotate_order)
    if jo is not None:
        r = euler_to_matrix(np.radians(jo), "xyz") @ r
    r = r @ euler_to_matrix(np.radians(ra), "xyz")
    return r if parent is None else orthonormalize(parent[..., :3, :3]) @ r


@dataclass
class _RotationOp(_ConstraintOp):
    rotate_order: str = "xyz"
    has_joint_orient: bool = False

    def _rotation_channels(self, src: _Inputs):
        rotate = src.vec()
        jo = src.vec() if self.has_joint_orient else None
        ra = src.vec()
        return rotate, jo, ra

    def _to_channels(self, world_rot, effective, parent, base, jo, ra) -> np.ndarray:
        """Slerp base -> constrained by `effective`, decompose nearest the base values."""
        target = world_rotation_to_rotate_matrix(world_rot, parent, jo, ra)
        if not np.all(effective == 1.0):
            own = euler_to_matrix(np.radians(base), self.rotate_order)
            target = ck.slerp_rotations(own, target, effective)
        hint = np.radians(base)
        out = np.degrees(matrix_to_euler(target, self.rotate_order, hint=hint))
        return np.where(effective[..., None] == 0.0, base, out)


@dataclass
class OrientConstraintOp(_RotationOp):
    """offsets (N,3,3): per target, the rotation applied in the target's frame."""

    OPCODE = "orientConstraint"
    interp: str = "average"

    def run(self, env, ctx) -> None:
        src, targets, weights, effective, parent = self._common(env)
        base, jo, ra = self._rotation_channels(src)
        rot = orthonormalize(targets[..., :3, :3]) @ self.offsets
        world = ck.blend_rotations(rot, weights, self.interp)
        self._write(env, self._to_channels(world, effective, parent, base, jo, ra))


@dataclass
class PointConstraintOp(_ConstraintOp):
    """offsets (N,3): per target, added in the driven's parent space."""

    OPCODE = "pointConstraint"

    def run(self, env, ctx) -> None:
        src, targets, weights, effective, parent = self._common(env)
        base = src.vec()
        pos = ck.weighted_points(targets[..., :3, 3], weights)
        local = world_translation_to_channels(pos, parent) + weights @ self.offsets
        self._write(env, _blend_linear(base, local, effective))


@dataclass
class ScaleConstraintOp(_ConstraintOp):
    """offsets (N,3): per target, multiplies the target's scale.

    Channel scale = weighted target world scales (column norms) / the scale
    of the driven's parent frame (parent world column norms, divided by the
    parent's scale channels under segment scale compensation). Exact when the
    parent frame's scale is uniform or aligned with the node's axes.
    """

    OPCODE = "scaleConstraint"
    compensate: bool = False  # inputs end with the parent's scale channels

    def run(self, env, ctx) -> None:
        src, targets, weights, effective, parent = self._common(env)
        base = src.vec()
        scale = np.linalg.norm(targets[..., :3, :3], axis=-2) * self.offsets  # (F,N,3)
        wanted = np.einsum("...n,...ni->...i", weights, scale)
        if parent is not None:
            frame = np.linalg.norm(parent[..., :3, :3], axis=-2)
            if self.compensate:
                frame = frame / nonzero(src.vec())
            wanted = wanted / nonzero(frame)
        self._write(env, _blend_linear(base, wanted, effective))


def nonzero(x: np.ndarray) -> np.ndarray:
    """x with exact zeros replaced by 1 (a zero scale cannot be divided out)."""
    return np.where(x == 0.0, 1.0, x)


@dataclass
class ParentConstraintOp(_RotationOp):
    """offsets (N,4,4): per target, the driven's rest matrix in the target's frame."""

    OPCODE = "parentConstraint"
    interp: str = "average"

    def run(self, env, ctx) -> None:
        src, targets, weights, effective, parent = self._common(env)
        base_t = src.vec()
        base_r, jo, ra = self._rotation_channels(src)
        placed = targets @ self.offsets
        pos = ck.weighted_points(placed[..., :3, 3], weights)
        world = ck.blend_rotations(orthonormalize(placed[..., :3, :3]), weights, self.interp)
        translate = _blend_linear(base_t, world_translation_to_channels(pos, parent), effective)
        first = self._write(env, translate)
        self._write(env, self._to_channels(world, effective, parent, base_r, jo, ra), first)


@dataclass
class AimConstraintOp(_RotationOp):
    """offsets (3,3): rotation applied in the node's frame (maintainOffset), or identity.

    inputs after the common ones: translate (final), rotate, [jointOrient],
    rotateAxis, [worldUpObject world].
    """

    OPCODE = "aimConstraint"
    aim_vector: np.ndarray = None
    up_vector: np.ndarray = None
    world_up_type: str = "scene"
    world_up_vector: np.ndarray = None

    def run(self, env, ctx) -> None:
        src, targets, weights, effective, parent = self._common(env)
        translate = src.vec()
        base, jo, ra = self._rotation_channels(src)
        up_object = src.take()[0] if self.world_up_type in ("object", "objectRotation") else None
        origin = translate if parent is None else \
            np.einsum("...ij,...j->...i", parent[..., :3, :3], translate) + parent[..., :3, 3]
        aim_at = ck.weighted_points(targets[..., :3, 3], weights)
        if self.world_up_type == "object":
            up = up_object[..., :3, 3] - origin
        elif self.world_up_type == "objectRotation":
            up = up_object[..., :3, :3] @ self.world_up_vector
        else:
            up = np.broadcast_to(self.world_up_vector, origin.shape)
        own = channels_world_rotation(parent, base, jo, ra, self.rotate_order)
        rot, defined = ck.aim_rotation(aim_at - origin, up, self.aim_vector, self.up_vector,
                                       own @ self.up_vector)
        effective = np.where(defined, effective, 0.0)
        self._write(env, self._to_channels(rot @ self.offsets, effective, parent, base, jo, ra))
