"""rigc.kernels.blendshape.ShapeSums (the numpy path's blend shapes as one sparse product)
against apply_shapes (the shape-by-shape reference) bit for bit, and against a dense sum
written out by hand."""

import numpy as np
import pytest

from rigc.kernels.blendshape import ShapeSums, apply_shapes, merged_shapes
from shape_tables import random_shapes


def shapes_with_a_repeat(rng, vertices: int, count: int):
    """`count` shapes over overlapping vertex sets (up to half the vertices each), the last
    naming one vertex twice (summed)."""
    index, delta, ptr = random_shapes(rng, vertices, count, most=vertices // 2)
    index = np.concatenate([index, index[ptr[-2]:ptr[-2] + 1]])
    delta = np.concatenate([delta, [[0.5, -0.25, 1.0]]])
    return index, delta, np.concatenate([ptr[:-1], [ptr[-1] + 1]])


@pytest.mark.parametrize("point_frames, frames", [(1, 1), (1, 37), (9, 9)])
def test_the_sums_are_the_references_bit_for_bit(point_frames, frames):
    rng = np.random.default_rng(frames + point_frames)
    index, delta, ptr = shapes_with_a_repeat(rng, 700, 14)
    shapes = merged_shapes(index, delta, ptr)
    points = rng.uniform(-100, 100, (point_frames, 700, 3))
    coeffs = rng.uniform(-1.5, 1.5, (frames, 14))
    coeffs[:, 3] = 0.0  # off in the whole batch (the reference skips it)
    coeffs[::2, 5] = 0.0  # off on some frames only
    got = ShapeSums(shapes).apply(points, coeffs)
    assert got.dtype == np.float64 and got.shape == (frames, 700, 3)
    np.testing.assert_array_equal(got, apply_shapes(points, coeffs, shapes))


@pytest.mark.parametrize("implementation", ["ShapeSums", "apply_shapes"])
def test_the_sums_are_a_dense_sum_written_out(implementation):
    """Both the numpy path and its reference, repeated vertices of a shape summed."""
    rng = np.random.default_rng(5)
    index, delta, ptr = shapes_with_a_repeat(rng, 60, 4)
    dense = np.zeros((4, 60, 3))
    for s in range(4):
        for k in range(ptr[s], ptr[s + 1]):
            dense[s, index[k]] += delta[k]
    points = rng.normal(size=(1, 60, 3))
    coeffs = rng.uniform(-1, 1, (6, 4))
    shapes = merged_shapes(index, delta, ptr)
    got = (ShapeSums(shapes).apply(points, coeffs) if implementation == "ShapeSums"
           else apply_shapes(points, coeffs, shapes))
    np.testing.assert_allclose(got, points + np.einsum("fs,svc->fvc", coeffs, dense),
                               rtol=0, atol=1e-12)


def test_a_frame_has_the_same_bits_in_any_batch():
    """A pose (one frame) is the same frame of a bake's chunk, and chunks do not matter."""
    rng = np.random.default_rng(11)
    index, delta, ptr = shapes_with_a_repeat(rng, 300, 6)
    sums = ShapeSums(merged_shapes(index, delta, ptr))
    points = rng.normal(size=(1, 300, 3))
    coeffs = rng.uniform(-1, 1, (10, 6))
    whole = sums.apply(points, coeffs)
    np.testing.assert_array_equal(np.concatenate([sums.apply(points, coeffs[a:b])
                                                  for a, b in ((0, 1), (1, 7), (7, 10))]), whole)


def test_no_shapes_and_untouched_vertices_keep_their_points():
    points = np.arange(30.0).reshape(1, 10, 3)
    np.testing.assert_array_equal(ShapeSums([]).apply(points, np.zeros((3, 0))),
                                  np.broadcast_to(points, (3, 10, 3)))
    shapes = [(np.array([2]), np.array([[1.0, 2.0, 3.0]]))]
    out = ShapeSums(shapes).apply(points, np.array([[2.0]]))
    expected = points.copy()
    expected[0, 2] += [2.0, 4.0, 6.0]
    np.testing.assert_array_equal(out, expected)
