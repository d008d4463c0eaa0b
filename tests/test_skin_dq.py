"""rigc.kernels.skin_dq against closed forms and a hand-written linear blend."""

import numpy as np
from scipy.spatial.transform import Rotation

from rigc.kernels.skin_dq import (
    dual_quaternion_from_matrix,
    skin_dual_quaternion,
    skin_from_dual_quaternions,
    skin_weight_blended,
)

RNG = np.random.default_rng(11)


def affine(linear, translate):
    m = np.zeros(np.shape(linear)[:-2] + (4, 4))
    m[..., :3, :3] = linear
    m[..., :3, 3] = translate
    m[..., 3, 3] = 1.0
    return m


def roll_about_bone(theta, pivot):
    """Rotation by theta about the X axis through `pivot`: T(p) Rx(theta) T(-p)."""
    r = Rotation.from_rotvec(np.array([theta, 0.0, 0.0])).as_matrix()
    return affine(r, pivot - r @ pivot)


def linear_blend(matrices, points, index, weight):
    """Reference LBS, written out: sum_k w_k M_k p."""
    homog = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], -1)
    per_joint = np.einsum("fjab,vb->fjva", matrices, homog)[..., :3]
    f = np.arange(matrices.shape[0])[:, None, None]
    v = np.arange(points.shape[0])[None, :, None]
    return np.sum(per_joint[f, index[None], v] * weight[None, :, :, None], axis=2)


def test_candy_wrapper_volume_kept():
    theta = np.radians(np.array([20.0, 60.0, 100.0]))  # one frame per angle
    pivot = np.array([1.0, 2.0, -3.0])
    matrices = np.stack([np.stack([roll_about_bone(t, pivot), roll_about_bone(-t, pivot)]) for t in theta])
    radius = 1.5
    points = pivot + np.array([[4.0, 0.0, radius], [-2.0, radius * 0.6, radius * 0.8]])
    index = np.array([[0, 1], [1, 0]])
    weight = np.full((2, 2), 0.5)

    def distance_from_axis(p):
        return np.linalg.norm((p - pivot)[..., 1:], axis=-1)

    dq = skin_dual_quaternion(matrices, points, index, weight)
    lbs = linear_blend(matrices, points, index, weight)
    np.testing.assert_allclose(distance_from_axis(dq), np.full((3, 2), radius), atol=1e-12)
    np.testing.assert_allclose(distance_from_axis(lbs), np.broadcast_to(radius * np.abs(np.cos(theta))[:, None], (3, 2)), atol=1e-12)
    # ±θ cancel while the joints are less than 180° apart; beyond, the short way is a half turn.
    np.testing.assert_allclose(dq[:2], np.broadcast_to(points, (2, 2, 3)), atol=1e-12)
    np.testing.assert_allclose(dq[2], pivot + (points - pivot) * [1.0, -1.0, -1.0], atol=1e-12)


def test_single_influence_is_the_matrix():
    rot = Rotation.random(12, random_state=5).as_matrix().reshape(3, 4, 3, 3)
    matrices = affine(rot, RNG.normal(size=(3, 4, 3)))
    points = RNG.normal(size=(6, 3))
    index = np.array([[2, 0], [0, 1], [3, 3], [1, 2], [0, 3], [2, 1]])
    weight = np.array([[1.0, 0.0]] * 6)
    expected = np.einsum("fvab,vb->fva", matrices[:, index[:, 0], :3, :3], points)
    expected += matrices[:, index[:, 0]][..., :3, 3]
    np.testing.assert_allclose(skin_dual_quaternion(matrices, points, index, weight), expected, atol=1e-12)


def test_single_influence_with_scale_and_shear_is_the_matrix():
    linear = RNG.normal(size=(2, 3, 3, 3)) + 2 * np.eye(3)
    linear[0, 0] = np.diag([-1.0, 2.0, 0.5])  # a mirror: polar R (det +1) and symmetric S still rebuild it
    matrices = affine(linear, RNG.normal(size=(2, 3, 3)))
    points = RNG.normal(size=(3, 3))
    index = np.array([[0], [1], [2]])
    expected = np.einsum("fvab,vb->fva", linear[:, [0, 1, 2]], points) + matrices[..., :3, 3]
    got = skin_dual_quaternion(matrices, points, index, np.ones((3, 1)))
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_half_translation_and_scale_blend():
    # Identity and (scale 3, translate t): halfway scales by 2 (linear) and translates t/2.
    t = np.array([4.0, -2.0, 6.0])
    matrices = np.stack([np.eye(4), affine(3.0 * np.eye(3), t)])[None]
    points = np.array([[1.0, 1.0, 0.0]])
    got = skin_dual_quaternion(matrices, points, np.array([[0, 1]]), np.array([[2.0, 2.0]]))
    np.testing.assert_allclose(got, [[2.0 * points[0] + t / 2]], atol=1e-12)


def test_antipodal_quaternions_give_identical_results():
    rot = Rotation.random(6, random_state=9)
    real, dual, stretch = dual_quaternion_from_matrix(affine(rot.as_matrix(), RNG.normal(size=(6, 3)))[None])
    points = RNG.normal(size=(5, 3))
    index = RNG.integers(0, 6, (5, 3))
    weight = RNG.uniform(0.1, 1.0, (5, 3))
    flip = np.array([1, -1, 1, -1, -1, 1.0])[None, :, None]
    base = skin_from_dual_quaternions(real, dual, stretch, points, index, weight)
    flipped = skin_from_dual_quaternions(real * flip, dual * flip, stretch, points, index, weight)
    np.testing.assert_allclose(flipped, base, atol=1e-13)


def test_half_turn_neighbours_blend_through_the_short_way():
    # 170° and 190° about Z: quaternions on opposite sides of w = 0; halfway is 180°.
    rz = [Rotation.from_euler("z", a, degrees=True).as_matrix() for a in (170.0, 190.0)]
    matrices = affine(np.stack(rz), np.zeros((2, 3)))[None]
    got = skin_dual_quaternion(matrices, np.array([[1.0, 0.0, 0.5]]), np.array([[0, 1]]), np.array([[0.5, 0.5]]))
    np.testing.assert_allclose(got, [[[-1.0, 0.0, 0.5]]], atol=1e-12)


def test_frame_broadcast_and_rest_points_per_frame():
    rot = Rotation.random(2, random_state=1).as_matrix()
    matrices = affine(rot, RNG.normal(size=(2, 3)))[None]  # F = 1
    points = RNG.normal(size=(4, 5, 3))  # F = 4
    index = np.array([[0, 1]] * 5)
    weight = np.array([[0.3, 0.7]] * 5)
    got = skin_dual_quaternion(matrices, points, index, weight)
    assert got.shape == (4, 5, 3) and got.dtype == np.float64
    for f in range(4):
        np.testing.assert_allclose(got[f], skin_dual_quaternion(matrices, points[f], index, weight)[0])


def test_zero_weight_vertex_keeps_rest_position():
    matrices = affine(np.eye(3)[None, None], [[[5.0, 0.0, 0.0]]])
    got = skin_dual_quaternion(matrices, np.array([[1.0, 2.0, 3.0]]), np.array([[0]]), np.array([[0.0]]))
    np.testing.assert_array_equal(got, [[[1.0, 2.0, 3.0]]])


def test_weight_blended_endpoints_and_middle():
    lbs = RNG.normal(size=(2, 4, 3))
    dq = RNG.normal(size=(2, 4, 3))
    np.testing.assert_array_equal(skin_weight_blended(lbs, dq, np.zeros(4)), lbs)
    np.testing.assert_array_equal(skin_weight_blended(lbs, dq, np.ones(4)), dq)
    mixed = skin_weight_blended(lbs, dq, np.array([0.0, 1.0, 0.25, 0.5]))
    np.testing.assert_array_equal(mixed[:, 0], lbs[:, 0])
    np.testing.assert_array_equal(mixed[:, 1], dq[:, 1])
    np.testing.assert_allclose(mixed[:, 2], 0.75 * lbs[:, 2] + 0.25 * dq[:, 2])
