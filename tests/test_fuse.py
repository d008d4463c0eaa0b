"""Level fusion: batched transforms, and one op per node, give exactly the written-out
T·IS·JO·R·RA·S products."""

import numpy as np
import pytest

from rigc.compile.fuse import fuse
from rigc.evaluate.ops import EvalContext
from rigc.kernels.xform import local_matrix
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


def _written_out(env, op):
    """World = parent · T·IS·JO·R·RA·S straight from the kernels (not through any op)."""
    name = op.outputs[0].split(".")[0]
    vec = lambda *slots: np.stack(np.broadcast_arrays(*[env[s] for s in slots]), -1)  # noqa: E731
    t, r, s, ra = (vec(*[f"{name}.{c}" for c in CH[i:i + 3]]) for i in (0, 3, 6, 9))
    jo = vec(*[f"{name}.jo{a}" for a in "xyz"]) if op.has_joint_orient else None
    parent = op.inputs[0].split(".")[0] if op.has_parent else None
    ips = vec(*[f"{parent}.s{a}" for a in "xyz"]) if op.inverse_parent_scale else None
    local = local_matrix(t, r, s, op.rotate_order, jo, ra, ips)
    return local if parent is None else np.matmul(env[f"{parent}.worldMatrix"], local)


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
        reference[op.outputs[0]] = _written_out(reference, op)
    fused = fuse(ops)
    assert [type(op) for op in fused] == [TransformBatchOp, TransformBatchOp]
    assert len(fused[0].outputs) == 4 and len(fused[1].outputs) == 9
    env = {k: v for k, v in reference.items() if not k.endswith("worldMatrix")}
    for op in fused:
        op.run(env, ctx)
    single = {k: v for k, v in reference.items() if not k.endswith("worldMatrix")}
    for op in ops:  # one op per node, as a program without fusion runs them
        op.run(single, ctx)
    for op in ops:
        slot = op.outputs[0]
        for got in (env[slot], single[slot]):
            np.testing.assert_array_equal(np.broadcast_to(got, (frames, 4, 4)),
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
