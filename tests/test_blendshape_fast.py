"""The compiled blend-shape kernel against the numpy reference (the reference against a
dense sum written out by hand: tests/test_blendshape_sums.py)."""

import numpy as np
import pytest

from rigc.kernels.blendshape import apply_shapes, merged_shapes
from shape_tables import random_shapes
from tools import require_module

require_module("numba", "compile the fast blendshape kernel")
from rigc.kernels.blendshape_fast import ShapeBlender  # noqa: E402


@pytest.mark.parametrize("point_frames", [1, 9])
def test_matches_the_sparse_product(point_frames):
    rng = np.random.default_rng(point_frames)
    index, delta, ptr = random_shapes(rng, 600, 12)
    points = rng.uniform(-100, 100, (point_frames, 600, 3))
    coeffs = rng.uniform(-1.5, 1.5, (9, 12))
    coeffs[:, 3] = 0.0  # an inactive shape
    expected = apply_shapes(points, coeffs, merged_shapes(index, delta, ptr))
    out = ShapeBlender(index, delta, ptr, 600).apply(points, coeffs)
    assert out.dtype == np.float32 and out.shape == (9, 600, 3)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-4)


def test_frame_blocks_and_vertex_blocks_give_each_frame_its_own_bits():
    """37 frames (two full 16-frame blocks and a short one) over 700 vertices (three
    vertex blocks): the reference's values, and every frame the same bits as alone."""
    rng = np.random.default_rng(5)
    index, delta, ptr = random_shapes(rng, 700, 9)
    points = rng.uniform(-100, 100, (37, 700, 3))
    coeffs = rng.uniform(-1.5, 1.5, (37, 9))
    blender = ShapeBlender(index, delta, ptr, 700)
    out = blender.apply(points, coeffs)
    expected = apply_shapes(points, coeffs, merged_shapes(index, delta, ptr))
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-4)
    for f in (0, 16, 33, 36):
        np.testing.assert_array_equal(blender.apply(points[f:f + 1], coeffs[f:f + 1])[0], out[f])


def test_untouched_vertices_are_copied_and_constant_coefficients_broadcast():
    index, delta, ptr = np.array([2]), np.array([[1.0, 2.0, 3.0]]), np.array([0, 1])
    points = np.arange(5 * 3, dtype=np.float64).reshape(1, 5, 3)
    out = ShapeBlender(index, delta, ptr, 5).apply(np.repeat(points, 4, axis=0),
                                                   np.array([[0.5]]))
    expected = np.repeat(points, 4, axis=0)
    expected[:, 2] += [0.5, 1.0, 1.5]
    np.testing.assert_array_equal(out, expected.astype(np.float32))


def test_a_rig_baked_with_compiled_kernels_matches_the_reference():
    from helpers import ROOT
    from rigc.api import load

    frames = np.arange(1.0, 49.0)
    spec = ROOT / "specs" / "elbow_corrective.yaml"
    reference = load(spec).evaluate(frames, fast=False).meshes["arm_skin"]
    program = load(spec)
    fast = program.evaluate(frames, fast=True).meshes["arm_skin"]
    tables = next(op for op in program.ops if op.OPCODE == "blendShape").state()
    assert "blender" in vars(tables) and "sums" not in vars(tables)  # only the compiled path ran
    assert fast.dtype == np.float32
    np.testing.assert_allclose(fast, reference, rtol=0, atol=1e-4)
