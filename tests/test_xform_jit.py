"""rigc.kernels.xform_jit (TransformBatchOp's compiled path) against the numpy reference
(rigc.kernels.xform through the same op with fast=False) and against scipy's Euler
matrices, on random members: all six rotate orders, joint orient, rotate axis, segment
scale compensation, parents, per-frame and constant inputs."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigc.evaluate.ops import EvalContext
from rigc.kernels.rotation import ROTATE_ORDERS
from rigc.ops.transforms import TransformBatchOp, TransformOp
from tools import require_module

numba = require_module("numba", "compile the transform kernels")


def _random_batch(rng, members: int, frames: int):
    """A fused batch of `members` random transforms and its inputs: each channel is per
    frame or constant at random, about half the members have a parent world matrix (itself
    per frame or constant), joint orient or segment scale compensation."""
    env, ops = {}, []
    for n in range(members):
        flags = rng.random(3) < 0.5
        count = 12 + 3 * int(flags[1]) + 3 * int(flags[2])
        names = [f"m{n}.c{k}" for k in range(count)]
        for k, name in enumerate(names):
            size = frames if rng.random() < 0.4 else 1
            if k < 3:  # translate
                env[name] = rng.uniform(-5, 5, size)
            elif k < 6 or 9 <= k < 15:  # rotate, rotate axis, joint orient: degrees
                env[name] = rng.uniform(-400, 400, size)
            else:  # scale, parent scale
                env[name] = rng.uniform(0.3, 2.0, size)
        if flags[0]:
            parent = f"m{n}.parent"
            size = frames if rng.random() < 0.5 else 1
            world = np.tile(np.eye(4), (size, 1, 1))
            world[:, :3, :3] = Rotation.random(size, random_state=rng.integers(1 << 30)
                                               ).as_matrix() * rng.uniform(0.5, 2, (size, 1, 3))
            world[:, :3, 3] = rng.uniform(-3, 3, (size, 3))
            env[parent] = world
            names = [parent] + names
        ops.append(TransformOp(label=f"m{n}", inputs=tuple(names), outputs=(f"m{n}.world",),
                               origin=("t.yaml", 1, 1), rotate_order=ROTATE_ORDERS[n % 6],
                               has_parent=bool(flags[0]), has_joint_orient=bool(flags[1]),
                               inverse_parent_scale=bool(flags[2])))
    return TransformOp.fuse(ops), env


def _run(op, env, frames: int, fast: bool) -> dict:
    out = dict(env)
    op.run(out, EvalContext(frames=np.arange(frames, dtype=float), fps=24.0, fast=fast))
    return {slot: np.broadcast_to(out[slot], (frames, 4, 4)) for slot in op.outputs}


@pytest.mark.parametrize("frames", [1, 7, 300])  # short (batched) and long (one by one)
def test_compiled_world_matrices_match_the_numpy_reference(frames):
    rng = np.random.default_rng(frames)
    op, env = _random_batch(rng, 60, frames)
    assert sorted(set(op.rotate_orders)) == sorted(ROTATE_ORDERS)
    reference, compiled = _run(op, env, frames, False), _run(op, env, frames, True)
    for slot in op.outputs:
        np.testing.assert_allclose(compiled[slot], reference[slot], rtol=0, atol=1e-12 * 40)


@pytest.mark.parametrize("order", ROTATE_ORDERS)
def test_compiled_rotation_is_scipys_extrinsic_euler_matrix(order):
    """A root with only rotate set: its world 3x3 is the order's Euler matrix (X applied
    first for xyz: scipy's extrinsic lower-case sequence), computed independently."""
    rng = np.random.default_rng(7)
    angles = rng.uniform(-180, 180, (50, 3))
    names = [f"c{k}" for k in range(12)]
    env = {name: np.zeros(1) for name in names}
    for k in range(3):
        env[names[3 + k]] = angles[:, k]
        env[names[6 + k]] = np.ones(1)
    ops = [TransformOp(label="r", inputs=tuple(names), outputs=("r.world",),
                       origin=("t.yaml", 1, 1), rotate_order=order)] * 2
    fused = TransformOp.fuse(ops)
    world = _run(fused, env, 50, True)["r.world"]
    by_channel = {axis: angles[:, "xyz".index(axis)] for axis in "xyz"}
    expected = Rotation.from_euler(order, np.stack([by_channel[a] for a in order], axis=-1),
                                   degrees=True).as_matrix()
    np.testing.assert_allclose(world[:, :3, :3], expected, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(world[:, 3], np.tile([0.0, 0, 0, 1], (50, 1)))


def test_compiled_bits_do_not_depend_on_the_chunk_or_the_block():
    """A bake's parts (issue 23): frames evaluated in chunks of any length, and in blocks
    of frames inside one call, give the same bits as one call over all frames."""
    rng = np.random.default_rng(11)
    frames = 600
    op, env = _random_batch(rng, 30, frames)
    whole = _run(op, env, frames, True)
    op.BLOCK_BYTES = 128 * 7  # blocks of a few frames
    blocked = _run(op, env, frames, True)
    for a, b in ((0, 55), (55, 110), (110, 600)):
        part = {slot: (v[a:b] if len(v) == frames else v) for slot, v in env.items()}
        chunk = _run(op, part, b - a, True)
        for slot in op.outputs:
            assert np.array_equal(chunk[slot], whole[slot][a:b])
            assert np.array_equal(blocked[slot][a:b], whole[slot][a:b])


def test_transform_batches_state_their_work_for_the_cost_model():
    op, _ = _random_batch(np.random.default_rng(0), 9, 4)
    assert op.kernel_work() == {"transforms": 9}
