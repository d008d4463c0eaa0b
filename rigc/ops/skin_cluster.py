"""The skin-cluster op: linear, dual-quaternion or weight-blended skinning (spec and
semantics: rigc.nodes.skin_cluster)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels import skin_dq


@dataclass
class SkinClusterOp(Op):
    """inputs: points, envelope, one world matrix per influence, then the per-frame bind
    matrices of the influences listed in `dynamic_bind` (published by human-to-beast)."""

    OPCODE = "skinCluster"
    bind_inverse: np.ndarray = None  # (J,4,4)
    dynamic_bind: np.ndarray = None  # (D,) influences whose bind comes from an input slot
    index: np.ndarray = None  # (V,K)
    weight: np.ndarray = None  # (V,K)
    method: str = "linear"
    blend: np.ndarray = None  # (V,) weightBlended: 0 linear .. 1 dual quaternion
    # the points input is written by an op (deformers upstream): per-frame points even in a
    # call of one frame, whose (1, V, 3) value would otherwise read as fixed points and be
    # skinned by the other formulation (w·[p, 1] premultiplied), in other bits than the same
    # frame in a longer call: a bake's bytes would depend on its chunks
    moving_points: bool = False

    def problems(self) -> list[str]:
        joints = len(self.bind_inverse)
        index, weight = np.asarray(self.index), np.asarray(self.weight)
        if np.shape(self.bind_inverse) != (joints, 4, 4) or len(self.inputs) < 2 + joints:
            return [f"{joints} bind matrices for {len(self.inputs) - 2} influence inputs"]
        if index.ndim != 2 or index.shape != weight.shape or index.dtype.kind not in "iu":
            return [f"index {index.shape} and weight {weight.shape} do not match"]
        if index.size and (index.min() < 0 or index.max() >= joints):
            return [f"an influence index is outside 0..{joints - 1}"]
        if self.dynamic_bind is not None and (
                len(self.dynamic_bind) != len(self.inputs) - 2 - joints
                or (len(self.dynamic_bind) and not 0 <= min(self.dynamic_bind) <= max(
                    self.dynamic_bind) < joints)):
            return ["its per-frame bind matrices do not match its influences"]
        return []

    def kernel_work(self) -> dict[str, int]:
        """Dual quaternions, or linear skinning (a weight-blended skin's DQ part runs the
        reference on both paths), float64 below skin_csr32.FLOAT32_VERTICES."""
        from rigc.kernels.skin_csr32 import FLOAT32_VERTICES

        vertices = len(self.index)
        if self.method == "dualQuaternion":
            return {"dual_quaternion": vertices}
        return {"linear" if vertices >= FLOAT32_VERTICES else "linear_float64": vertices}

    def export_mode(self) -> str:
        """Only linear skinning is what glTF and UsdSkel evaluate."""
        return "linearSkin" if self.method == "linear" else "baked"

    # -- what an exporter writes as the mesh's (linear) skin binding ----------
    def influence_slots(self) -> tuple[str, ...]:
        """The (F, 4, 4) world-matrix slot of each influence, in `bind_inverse` order."""
        return self.inputs[2:2 + len(self.bind_inverse)]

    def bind_slots(self) -> tuple[str, ...]:
        """The per-frame bind-matrix slots of the `dynamic_bind` influences."""
        return self.inputs[2 + len(self.bind_inverse):]

    def bind_inverse_at(self, env) -> tuple[np.ndarray, bool]:
        """(J, 4, 4) inverse binds at the first frame of `env` (slot -> (F, ...) value), and
        whether any of them changes at a later frame."""
        if self.dynamic_bind is None:
            return np.array(self.bind_inverse, dtype=np.float64), False
        per_frame = self._bind_inverse(env)
        return per_frame[0], bool(np.any(per_frame != per_frame[:1]))

    def run(self, env, ctx) -> None:
        points, envelope = env[self.inputs[0]], env[self.inputs[1]]
        joints = len(self.bind_inverse)
        worlds = np.stack(np.broadcast_arrays(*[env[s] for s in self.inputs[2:2 + joints]]), axis=1)
        mats = worlds @ self._bind_inverse(env)  # (F,J,4,4)
        # the runtime skinner is the method's (build_runtime): DQ, or linear for the others
        out = self.state().skin(mats, points, fast=ctx.fast, per_frame=self.moving_points)
        if self.method == "weightBlended":
            out = self._blend_dq(out, points, mats)
        if np.all(envelope == 1.0):
            env[self.outputs[0]] = out
        else:
            env[self.outputs[0]] = points + envelope[:, None, None] * (out - points)

    def influence_slots(self) -> tuple[str, ...]:
        """The world-matrix slot of each influence, in influence order (J,)."""
        return tuple(self.inputs[2:2 + len(self.bind_inverse)])

    def dense_weights(self) -> np.ndarray:
        """(V, J) float64: the weights skinning uses (top-K, rows summing to 1), dense."""
        dense = np.zeros((len(self.index), len(self.bind_inverse)))
        np.put_along_axis(dense, self.index, self.weight, axis=1)
        return dense

    def _bind_inverse(self, env) -> np.ndarray:
        """(J,4,4) static inverse binds, or (F,J,4,4) with the dynamic ones from their slots."""
        if self.dynamic_bind is None:
            return self.bind_inverse
        slots = self.inputs[2 + len(self.bind_inverse):]
        binds = np.stack(np.broadcast_arrays(*[env[s] for s in slots]), axis=1)
        out = np.array(np.broadcast_to(self.bind_inverse, (len(binds),) + self.bind_inverse.shape))
        out[:, self.dynamic_bind] = np.linalg.inv(binds)
        return out

    def _blend_dq(self, linear: np.ndarray, points: np.ndarray, mats: np.ndarray) -> np.ndarray:
        """Mix in DQ results, computed only for vertices with a non-zero blend."""
        some = np.flatnonzero(self.blend > 0.0)
        if len(some) == 0:
            return linear
        dq = skin_dq.skin_dual_quaternion(mats, points[:, some], self.index[some],
                                          self.weight[some])
        out = np.array(linear)
        out[:, some] = skin_dq.skin_weight_blended(linear[:, some], dq, self.blend[some])
        return out

    def build_runtime(self):
        """The skinner of the op's method: it keeps the weight tables (and, per bind
        points, the operators) that every call reuses."""
        if self.method == "dualQuaternion":
            from rigc.kernels import skin_dq_fast

            return skin_dq_fast.DualQuaternionSkinner(self.index, self.weight, None,
                                                      len(self.bind_inverse))
        from rigc.kernels import skin_fast

        return skin_fast.LinearSkinner(self.index, self.weight, None, len(self.bind_inverse),
                                       dtype=None)

