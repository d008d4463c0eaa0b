"""The blend-shape op, shared by blend shapes, correctives and human-to-beast
(spec and semantics: rigc.nodes.blend_shape)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rigc.evaluate.ops import Op
from rigc.kernels import skin_fast
from rigc.kernels import blendshape as bs


@dataclass
class BlendShapeOp(Op):
    """inputs: points, envelope, one weight per target; output: points + Σ coeff · delta.

    Shapes are stored CSR-like (`ptr` into `index`/`delta`); `knots` holds each
    shape's weight, `target_ptr` which shapes belong to which target.
    """

    OPCODE = "blendShape"
    index: np.ndarray = None  # (nnz,) int64 vertex numbers
    delta: np.ndarray = None  # (nnz, 3)
    ptr: np.ndarray = None  # (S+1,)
    knots: np.ndarray = None  # (S,)
    target_ptr: np.ndarray = None  # (T+1,)
    vertex_count: int = 0
    target_names: list = None  # (T,) the targets' names (exporters name morph targets so)

    def set_shapes(self, index, delta, ptr) -> None:
        """Replace the shapes' deltas (a corrective's finalize phase)."""
        self.index, self.delta, self.ptr = index, delta, ptr
        self.prepare()

    def build_runtime(self) -> "ShapeTables":
        return ShapeTables(self)

    def kernel_work(self) -> dict[str, int]:
        return {"shape_deltas": len(self.index)}

    def problems(self) -> list[str]:
        ptr, target_ptr = np.asarray(self.ptr), np.asarray(self.target_ptr)
        index = np.asarray(self.index)
        if (len(ptr) != len(self.knots) + 1 or ptr[0] != 0 or np.any(np.diff(ptr) < 0)
                or ptr[-1] != len(index) or np.shape(self.delta) != (len(index), 3)):
            return ["its shapes' ranges do not match their vertices and deltas"]
        if (len(target_ptr) != len(self.inputs) - 1 or target_ptr[0] != 0
                or np.any(np.diff(target_ptr) < 1) or target_ptr[-1] != len(self.knots)
                or len(self.target_names) != len(target_ptr) - 1):
            return ["its targets do not match its weight inputs and shapes"]
        if index.size and (index.min() < 0 or index.max() >= self.vertex_count):
            return [f"a shape names a vertex outside 0..{self.vertex_count - 1}"]
        return []

    def coefficients(self, env) -> np.ndarray:
        """(F, S) each shape's coefficient: the inbetween hat functions of its target's
        weight, times the envelope (inputs[1]); env maps slots to (F,) or (1,) values.
        A plain target (one shape at weight 1) has its weight as coefficient, exactly as the
        hat functions give it: those columns are filled at once, the rest target by target."""
        envelope = env[self.inputs[1]]
        weights = [env[s] for s in self.inputs[2:]]
        frames = max(len(envelope), *(len(w) for w in weights))
        coeffs = np.empty((frames, len(self.knots)))
        plain, rest = self.state().plain_targets
        if len(plain):
            coeffs[:, self.target_ptr[plain]] = np.stack(
                [np.broadcast_to(weights[t], (frames,)) for t in plain], axis=1)
        for t in rest:
            w = weights[t]
            a, b = self.target_ptr[t], self.target_ptr[t + 1]
            coeffs[:, a:b] = bs.inbetween_coefficients(np.broadcast_to(w, (frames,)),
                                                       self.knots[a:b])
        coeffs *= np.broadcast_to(envelope, (frames,))[:, None]
        return coeffs

    def morph_targets(self, values) -> tuple[list[str], np.ndarray, np.ndarray]:
        """The op as morph targets: (names (S,), bind-space deltas (S, V, 3), weights (F, S)),
        out = in + Σ weights · deltas exactly as run() computes it. An inbetween is named
        after its target and its weight ("smile_0.5")."""
        shapes = len(self.knots)
        deltas = np.zeros((shapes, self.vertex_count, 3))
        np.add.at(deltas, (np.repeat(np.arange(shapes), np.diff(self.ptr)), self.index),
                  self.delta)  # summed, as run() sums a shape's repeated vertices
        names = []
        for t, name in enumerate(self.target_names):
            a, b = self.target_ptr[t], self.target_ptr[t + 1]
            names += [name] if b - a == 1 else [f"{name}_{k:g}" for k in self.knots[a:b]]
        return names, deltas, self.coefficients(values)

    def run(self, env, ctx) -> None:
        points = env[self.inputs[0]]
        coeffs = self.coefficients(env)
        frames = len(coeffs)
        tables = self.state()
        if skin_fast.use_fast(self.vertex_count, max(frames, len(points)), ctx.fast):
            env[self.outputs[0]] = tables.blender.apply(points, coeffs)  # float32, one pass
            return
        env[self.outputs[0]] = tables.sums.apply(points, coeffs)


class ShapeTables:
    """A blend-shape op's runtime state: the numpy path's sparse sums and the compiled
    kernel's tables, each built by the first call that takes its path (a pose never builds
    the compiled one, a long bake never the numpy path's)."""

    def __init__(self, op: BlendShapeOp):
        self.op = op

    @cached_property
    def plain_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """(targets with one shape at weight 1, the others), as target numbers."""
        ptr, knots = np.asarray(self.op.target_ptr), np.asarray(self.op.knots)
        single = np.diff(ptr) == 1
        plain = single & (knots[np.minimum(ptr[:-1], len(knots) - 1)] == 1.0)
        return np.flatnonzero(plain), np.flatnonzero(~plain)

    @cached_property
    def sums(self) -> bs.ShapeSums:
        op = self.op
        return bs.ShapeSums(bs.merged_shapes(op.index, op.delta, op.ptr))

    @cached_property
    def blender(self):
        from rigc.kernels.blendshape_fast import ShapeBlender

        op = self.op
        return ShapeBlender(op.index, op.delta, op.ptr, op.vertex_count)
