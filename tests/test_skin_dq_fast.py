"""rigc.kernels.skin_dq_fast against closed forms, scipy's polar decomposition and the reference.

Tolerance: the float32 blend within TOL = 1.5e-4 for points in a ±100 cube
and translations within ±50: its terms reach 2|p| + |t| ≈ 430, where
float32's spacing is 3e-5, and the result carries a few roundings of them
(measured ≤ 8.3e-5 over 12 seeds of these rigs); precision=np.float64
within 1e-9 (measured ≤ 6e-13).
"""

import numpy as np
import pytest
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from rigc.kernels import skin_dq, skin_fast
from rigc.kernels.skin_dq_fast import DualQuaternionSkinner, dq_rows, pivot_first
from tools import require_module

numba = require_module("numba", "compile the fast dual-quaternion skinning kernel")

TOL = 1.5e-4
J = 10


def affine(linear, translation):
    m = np.zeros(np.shape(linear)[:-2] + (4, 4))
    m[..., :3, :3], m[..., :3, 3], m[..., 3, 3] = linear, translation, 1.0
    return m


def random_rig(v, k, f, seed=0, stretch=0.0, joints=J):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-100, 100, (v, 3))
    index = np.argsort(rng.random((v, joints)), axis=1)[:, :k]
    weight = rng.uniform(0.05, 1.0, (v, k))
    linear = Rotation.random(f * joints, random_state=seed).as_matrix().reshape(f, joints, 3, 3)
    linear = linear @ (np.eye(3) + stretch * rng.normal(size=(f, joints, 3, 3)))
    return index, weight, points, affine(linear, rng.uniform(-50, 50, (f, joints, 3)))


def test_conversion_rotation_is_scipys_polar_factor():
    rng = np.random.default_rng(1)
    rotations = Rotation.random(50, random_state=1).as_matrix()
    sheared = rotations @ (np.eye(3) + 0.3 * rng.normal(size=(50, 3, 3)))
    scaled = rotations * rng.uniform(0.01, 100.0, (50, 1, 1))
    for linear in (rotations, sheared[np.linalg.det(sheared) > 0], scaled):
        rows = dq_rows(affine(linear, np.zeros((len(linear), 3)))[None])[0]
        polar_factor = np.array([polar(m)[0] for m in linear])
        np.testing.assert_allclose(Rotation.from_quat(rows[:, :4]).as_matrix(), polar_factor,
                                   atol=1e-12)
        np.testing.assert_allclose(polar_factor @ rows[:, 8:].reshape(-1, 3, 3), linear,
                                   atol=1e-10)  # R · stretch = A


def test_mirrors_and_singular_matrices_get_a_rotation():
    """No rotation is the polar factor there: the nearest rotation (max trace Rᵀ·A), or any."""
    rows = dq_rows(affine(np.stack([np.diag([-2.0, 1.0, 3.0]), np.diag([1.0, 1.0, 0.0])]),
                          np.zeros((2, 3)))[None])[0]
    rotation = Rotation.from_quat(rows[:, :4]).as_matrix()
    np.testing.assert_allclose(rotation[0], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)  # trace 4
    np.testing.assert_allclose(np.linalg.det(rotation), 1.0)


def test_compiled_conversion_matches_the_reference_one():
    """Rotations, scale, shear (Newton in the kernel), a mirror and a singular matrix (fallback)."""
    rng = np.random.default_rng(3)
    linear = Rotation.random(40, random_state=3).as_matrix()
    linear[10:20] *= rng.uniform(0.1, 10.0, (10, 1, 1))
    linear[20:30] = linear[20:30] @ (np.eye(3) + 0.3 * rng.normal(size=(10, 3, 3)))
    linear[30], linear[31] = np.diag([-1.0, 2.0, 1.0]), np.diag([1.0, 1.0, 0.0])
    mats = affine(linear, rng.uniform(-50, 50, (40, 3))).reshape(4, 10, 4, 4)
    real, dual, stretch = skin_dq.dual_quaternion_from_matrix(mats)
    rows = dq_rows(mats)
    same_sign = np.where(np.sum(rows[..., :4] * real, axis=-1) < 0, -1.0, 1.0)[..., None]
    np.testing.assert_allclose(rows[..., :4] * same_sign, real, atol=1e-12)  # w = 0: either sign
    np.testing.assert_allclose(rows[..., 4:8] * same_sign, dual, atol=1e-10)
    np.testing.assert_allclose(rows[..., 8:].reshape(stretch.shape), stretch, atol=1e-12)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_single_influence_reproduces_the_matrix_with_scale_and_shear(dtype):
    index, weight, points, mats = random_rig(300, 1, 12, seed=2, stretch=0.2)
    mats[..., :3, :3] *= np.sign(np.linalg.det(mats[..., :3, :3]))[..., None, None]  # no mirrors
    out = DualQuaternionSkinner(index, weight, points, J, dtype=dtype, fast=True).skin(mats)
    assert out.dtype == dtype
    hom = np.concatenate([points, np.ones((300, 1))], axis=1)
    expected = np.einsum("fvab,vb->fva", mats[:, index[:, 0], :3], hom)
    np.testing.assert_allclose(out, expected, atol=TOL)


@pytest.mark.parametrize("theta", [20.0, 60.0, 85.0, 90.0 - 1e-6, 90.0 + 1e-6, 95.0, 170.0])
def test_opposite_rolls_blend_to_identity_or_half_turn(theta):
    """Half R(+θ), half R(−θ) about X: the identity (no candy wrapper) while the relative roll
    2θ is under 180°; past it the signs align the other way and the blend is R(180°) about X.
    At 90° ∓ 1e-6° the real parts' dot product is ±1.7e-8, under float32's rounding of the
    quaternions: the sign is decided in float64, as the reference does."""
    points = np.array([[3.0, 1.5, 0.0], [-8.0, 0.0, 20.0]])
    rot = Rotation.from_rotvec([[np.radians(theta), 0, 0], [-np.radians(theta), 0, 0]]).as_matrix()
    mats = affine(rot, np.zeros((2, 3)))[None]
    out = DualQuaternionSkinner([[0, 1], [1, 0]], np.full((2, 2), 0.5), points, 2,
                                fast=True).skin(mats)
    expected = points if theta < 90 else points * [1.0, -1.0, -1.0]
    np.testing.assert_allclose(out[0], expected, atol=TOL)


@pytest.mark.parametrize("v, k, f, stretch, joints", [
    (2000, 4, 40, 0.0, J), (600, 8, 9, 0.1, J), (513, 1, 1, 0.0, J), (300, 3, 70, 0.2, J),
    (500, 5, 12, 0.0, J), (300, 9, 6, 0.0, J), (400, 6, 7, 0.2, J),  # slots past the fourth
    (200, 4, 270, 0.1, 200),  # 200 joints, 2 frame blocks, the last one short
])
def test_random_rigs_match_the_reference(v, k, f, stretch, joints):
    index, weight, points, mats = random_rig(v, k, f, seed=v + k, stretch=stretch, joints=joints)
    expected = skin_dq.skin_dual_quaternion(mats, points, index, weight)
    fast = DualQuaternionSkinner(index, weight, points, joints, fast=True)
    np.testing.assert_allclose(fast.skin(mats), expected, atol=TOL)
    exact = DualQuaternionSkinner(index, weight, points, joints, fast=True, precision=np.float64)
    np.testing.assert_allclose(exact.skin(mats), expected, atol=1e-9)


def test_zero_weights_keep_the_rest_point_and_float32_output():
    index, weight, points, mats = random_rig(400, 4, 10, seed=4)
    weight[:5] = 0.0
    weight[5] = [0.5, -0.5, 0.0, 0.0]  # sums to zero: kept too, as the reference
    out = DualQuaternionSkinner(index, weight, points, J, dtype=np.float32, fast=True).skin(mats)
    assert out.dtype == np.float32 and out.flags.c_contiguous
    np.testing.assert_allclose(out[:, :6], np.broadcast_to(points[:6], (10, 6, 3)), atol=TOL)
    np.testing.assert_allclose(out, skin_dq.skin_dual_quaternion(mats, points, index, weight),
                               atol=TOL)


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_float32_output_matches_the_reference_and_fills_a_buffer(precision):
    index, weight, points, mats = random_rig(900, 4, 16, seed=5, stretch=0.1)
    skinner = DualQuaternionSkinner(index, weight, points, J, dtype=np.float32, fast=True,
                                    precision=precision)
    buf = np.full((16, 900, 3), np.nan, np.float32)
    out = skinner.skin(mats, out=buf)
    assert out is buf
    # float32 output rounds coordinates ≤ 250 by ≤ 7.7e-6 more
    tol = TOL if precision == np.float32 else 2e-5
    np.testing.assert_allclose(out, skin_dq.skin_dual_quaternion(mats, points, index, weight),
                               atol=tol)
    with pytest.raises(ValueError, match="out must be"):
        skinner.skin(mats, out=np.empty((16, 900, 3)))


def quarter_turns():
    """Identity, half turns about X, Y, Z and the 120° turn about (1, 1, 1): their
    quaternions are (0,0,0,1), (1,0,0,0), (0,1,0,0), (0,0,1,0), ½(1,1,1,1), exactly."""
    cycle = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    linear = np.stack([np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]),
                       np.diag([-1.0, -1, 1]), cycle])
    return affine(linear, [[0.0, 0, 0], [5, 0, 0], [0, 5, 0], [0, 0, 5], [1, 2, 3]])[None]


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_cancelling_weights_keep_the_rest_point_and_never_give_nan(precision):
    """Weights ½, ½, ½, ½, -1 (sum 1) on quarter_turns blend the real parts to exactly 0:
    the vertex keeps its rest point, as in the reference. A nearly cancelling blend is
    normalised (finite; float64 as the reference, float32 is its rounding noise there)."""
    mats = quarter_turns()
    index = np.tile(np.arange(5), (3, 1))
    weight = np.array([[0.5, 0.5, 0.5, 0.5, -1.0], [0.5, 0.5, 0.5, 0.5, -0.999],
                       [1.0, 0.0, 0.0, 0.0, 0.0]])
    points = np.array([[3.0, -2.0, 1.0], [1.0, 4.0, -2.0], [7.0, 8.0, 9.0]])
    expected = skin_dq.skin_dual_quaternion(mats, points, index, weight)
    np.testing.assert_array_equal(expected[0, 0], points[0])  # the reference keeps it too
    out = DualQuaternionSkinner(index, weight, points, 5, fast=True,
                                precision=precision).skin(mats)
    np.testing.assert_array_equal(out[0, 0], points[0])
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out[0, 2], points[2], atol=TOL)  # the identity alone
    if precision == np.float64:
        np.testing.assert_allclose(out, expected, atol=1e-9)


def test_negative_weights_match_the_reference():
    """Negative weights extrapolate (coordinates to ≈ 1100 here) and cancel in the blend, so
    float32 is held to 1e-6 of the largest coordinate (measured 5e-7 of it)."""
    index, weight, points, mats = random_rig(500, 4, 10, seed=9, stretch=0.1)
    weight[:, 1:] *= np.random.default_rng(9).choice([-0.3, 1.0], size=(500, 3))
    expected = skin_dq.skin_dual_quaternion(mats, points, index, weight)
    for precision, tol in ((np.float32, 1e-6 * np.abs(expected).max()), (np.float64, 1e-9)):
        out = DualQuaternionSkinner(index, weight, points, J, fast=True,
                                    precision=precision).skin(mats)
        np.testing.assert_allclose(out, expected, atol=tol)


def test_pivot_first_slots_and_pairs():
    """By hand: the highest weight's slot first, the rest in order, padding on the pivot."""
    index = np.array([[3, 1, 2, 0, 4], [2, 0, 1, 3, 4]])
    weight = np.array([[0.1, 0.5, 0.1, 0.2, 0.1], [0.6, 0.1, 0.1, 0.1, 0.1]])
    slots, w, pair, pairs = pivot_first(index, weight, 5)
    np.testing.assert_array_equal(slots, [[1, 3, 2, 0, 4, 1, 1, 1], [2, 0, 1, 3, 4, 2, 2, 2]])
    np.testing.assert_array_equal(w, [[0.5, 0.1, 0.1, 0.2, 0.1, 0, 0, 0],
                                      [0.6, 0.1, 0.1, 0.1, 0.1, 0, 0, 0]])
    np.testing.assert_array_equal(pairs[pair][..., 0], [[1] * 8, [2] * 8])  # (pivot, joint)
    np.testing.assert_array_equal(pairs[pair][..., 1], slots)
    assert len(pairs) == len(np.unique(pairs, axis=0)) == 10


def test_reference_path_for_small_calls_and_out_buffer():
    index, weight, points, mats = random_rig(100, 4, 2, seed=6)
    buf = np.empty((2, 100, 3))
    out = DualQuaternionSkinner(index, weight, points, J).skin(mats, out=buf)
    assert out is buf
    np.testing.assert_allclose(out, skin_dq.skin_dual_quaternion(mats, points, index, weight),
                               atol=1e-12)


def test_points_per_call_cached_or_per_frame():
    index, weight, points, mats = random_rig(700, 4, 12, seed=8)
    skinner = DualQuaternionSkinner(index, weight, None, J, fast=True)
    np.testing.assert_allclose(skinner.skin(mats, points[None]),
                               skin_dq.skin_dual_quaternion(mats, points, index, weight), atol=TOL)
    other = points[::-1].copy()
    np.testing.assert_allclose(skinner.skin(mats, other),
                               skin_dq.skin_dual_quaternion(mats, other, index, weight), atol=TOL)
    moving = points + np.random.default_rng(8).normal(0.0, 3.0, (12, 700, 3))
    per_frame = skinner.skin(mats, moving)  # per-frame points: the reference's path
    for f in (0, 5, 11):  # against the fast path, one frame's points at a time
        one = DualQuaternionSkinner(index, weight, moving[f], J, fast=True).skin(mats[f:f + 1])
        np.testing.assert_allclose(per_frame[f], one[0], atol=TOL)
