"""Level fusion: batched transforms give exactly what one op per node gives."""

import numpy as np
import pytest

from rigc.compile.fuse import fuse
from rigc.evaluate.ops import EvalContext
from rigc.ops.transforms import TransformBatchOp, TransformOp

CH = ["tx", "ty", "tz", "rx", "ry", "rz", "sx", "sy", "sz", "rax", "ray", "raz"]


def _op(name, parent=None, jo=False, ssc=False, order="xyz"):
    inputs = ([f"{parent}.worldMatrix"] if parent else []) + [f"{name}.{c}" for c in CH]
    inputs += [f"{name}.jo{a}" for a in "xyz"] if jo else []
    inputs += [f"{parent}.s{a}" for a in "xyz"] if ssc else []
    return TransformOp(label=f"joint {name}", inputs=tuple(inputs),
                       outputs=(f"{name}.worldMatrix",), origin=("t.yaml", 1, 1),
                       rotate_order=order, has_parent=parent is not None, has_joint_orient=jo,
                       inverse_parent_scale=ssc)


def _env(rng, ops, frames):
    env = {}
    for op in ops:
        for slot in op.inputs:
            if slot.endswith("worldMatrix"):
                continue
            animated = rng.random() < 0.4
            base = 1.0 + rng.uniform(0.2, 1.0) if slot.split(".")[1].startswith("s") else 0.0
            env[slot] = base + rng.uniform(-40, 40, size=frames if animated else 1)
    return env


@pytest.mark.parametrize("frames", [7, 300])  # the batched path, then member by member
def test_a_level_of_transforms_fuses_and_matches_exactly(frames):
    rng = np.random.default_rng(3)
    orders = ["xyz", "zxy", "yzx", "xzy", "yxz", "zyx"]
    roots = [_op(f"r{i}", jo=i % 2 == 0, order=orders[i % 6]) for i in range(4)]
    kids = [_op(f"k{i}", parent=f"r{i % 4}", jo=i % 3 == 0, ssc=i % 2 == 1, order=orders[i % 6])
            for i in range(9)]
    ops = roots + kids
    ctx = EvalContext(frames=np.arange(float(frames)), fps=24.0)
    reference = _env(rng, ops, frames)
    for op in ops:
        op.run(reference, ctx)
    fused = fuse(ops)
    assert [type(op) for op in fused] == [TransformBatchOp, TransformBatchOp]
    assert len(fused[0].outputs) == 4 and len(fused[1].outputs) == 9
    env = {k: v for k, v in reference.items() if not k.endswith("worldMatrix")}
    for op in fused:
        op.run(env, ctx)
    for op in ops:
        slot = op.outputs[0]
        np.testing.assert_array_equal(np.broadcast_to(env[slot], (frames, 4, 4)),
                                      np.broadcast_to(reference[slot], (frames, 4, 4)))


def test_constant_transforms_stay_constant_and_singletons_are_left_alone():
    rng = np.random.default_rng(4)
    ops = [_op("a"), _op("b")]
    env = {s: rng.uniform(-1, 1, size=1) + 1.0 for op in ops for s in op.inputs}
    (batch,) = fuse(ops)
    batch.run(env, EvalContext(frames=np.arange(5.0), fps=24.0))
    assert env["a.worldMatrix"].shape == (1, 4, 4)
    lone = [_op("c")]
    assert fuse(lone) == lone
