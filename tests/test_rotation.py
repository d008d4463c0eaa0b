"""rigc.kernels.rotation against scipy and closed forms."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigc.kernels.rotation import (
    ROTATE_ORDERS,
    decompose_matrix,
    euler_to_matrix,
    matrix_to_euler,
    orthonormalize,
    quat_average_markley,
    quat_conjugate,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_slerp,
    quat_to_matrix,
    quat_weighted_average,
    swing_twist,
    unwrap_near,
)

RNG = np.random.default_rng(7)
ANGLES = RNG.uniform(-np.pi, np.pi, (200, 3))
QUATS = Rotation.random(200, random_state=3).as_quat()


def scipy_matrix(angles, order):
    """scipy's extrinsic lowercase sequence applies its first letter first, like Maya's order."""
    columns = ["xyz".index(c) for c in order]
    return Rotation.from_euler(order, angles[..., columns]).as_matrix()


def same_rotation(q1, q2, atol=1e-12):
    """Quaternions equal up to sign."""
    dot = np.abs(np.sum(q1 * q2, axis=-1))
    np.testing.assert_allclose(dot, 1.0, atol=atol)


@pytest.mark.parametrize("order", ROTATE_ORDERS)
def test_euler_to_matrix_matches_scipy(order):
    np.testing.assert_allclose(euler_to_matrix(ANGLES, order), scipy_matrix(ANGLES, order), atol=1e-13)


def test_xyz_is_rz_ry_rx():
    rx, ry, rz = 0.3, -0.7, 1.1
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(rx), -s(rx)], [0, s(rx), c(rx)]])
    Ry = np.array([[c(ry), 0, s(ry)], [0, 1, 0], [-s(ry), 0, c(ry)]])
    Rz = np.array([[c(rz), -s(rz), 0], [s(rz), c(rz), 0], [0, 0, 1]])
    np.testing.assert_allclose(euler_to_matrix([rx, ry, rz], "xyz"), Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_allclose(euler_to_matrix([rx, ry, rz], "zyx"), Rx @ Ry @ Rz, atol=1e-15)


def test_unknown_order_rejected():
    with pytest.raises(ValueError):
        euler_to_matrix([0, 0, 0], "xxy")


@pytest.mark.parametrize("order", ROTATE_ORDERS)
def test_matrix_to_euler_round_trip(order):
    m = scipy_matrix(ANGLES, order)
    angles = matrix_to_euler(m, order)
    np.testing.assert_allclose(scipy_matrix(angles, order), m, atol=1e-13)
    middle = "xyz".index(order[1])
    assert np.all(np.abs(angles[:, middle]) <= np.pi / 2 + 1e-12)
    # Inputs whose middle angle is within (-90°, 90°) come back unchanged.
    inside = ANGLES.copy()
    inside[:, middle] *= 0.45
    np.testing.assert_allclose(matrix_to_euler(scipy_matrix(inside, order), order), inside, atol=1e-10)


@pytest.mark.parametrize("order", ROTATE_ORDERS)
@pytest.mark.parametrize("middle_deg", [90.0, -90.0])
def test_gimbal_lock_finite_and_rebuilds(order, middle_deg):
    angles = ANGLES[:50].copy()
    first, middle, last = ("xyz".index(c) for c in order)
    angles[:, middle] = np.radians(middle_deg)
    m = scipy_matrix(angles, order)
    got = matrix_to_euler(m, order)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(scipy_matrix(got, order), m, atol=1e-12)
    np.testing.assert_array_equal(got[:, last], 0.0)  # free rotation on the first-applied axis


def test_gimbal_lock_closed_form():
    # Rz(30) Ry(90) Rx(10) = Ry(90) Rx(-20): at ry=90 a z turn is a -x turn.
    got = matrix_to_euler(euler_to_matrix(np.radians([10.0, 90.0, 30.0]), "xyz"), "xyz")
    np.testing.assert_allclose(np.degrees(got), [-20.0, 90.0, 0.0], atol=1e-10)


def test_matrix_to_euler_never_nan_on_slightly_off_matrices():
    m = euler_to_matrix([0.2, np.pi / 2, 0.1]) * (1 + 1e-9)  # |entries| can exceed 1
    assert np.all(np.isfinite(matrix_to_euler(m)))


def test_hint_picks_branch_nearest_hint():
    m = euler_to_matrix(np.radians([190.0, 0.0, 0.0]))
    np.testing.assert_allclose(np.degrees(matrix_to_euler(m)), [-170.0, 0.0, 0.0], atol=1e-10)
    got = matrix_to_euler(m, hint=np.radians([190.0, 0.0, 0.0]))
    np.testing.assert_allclose(np.degrees(got), [190.0, 0.0, 0.0], atol=1e-10)


@pytest.mark.parametrize("order", ROTATE_ORDERS)
def test_hint_recovers_angles_near_hint(order):
    # Any angles, including middle beyond ±90° and 2π offsets, come back when hinted nearby.
    angles = RNG.uniform(-3 * np.pi, 3 * np.pi, (100, 3))
    hint = angles + RNG.uniform(-0.3, 0.3, angles.shape)
    got = matrix_to_euler(scipy_matrix(angles, order), order, hint=hint)
    np.testing.assert_allclose(got, angles, atol=1e-9)


def test_hint_at_gimbal_lock_splits_nearest_hint():
    m = euler_to_matrix(np.radians([10.0, 90.0, 30.0]))
    got = matrix_to_euler(m, hint=np.radians([12.0, 88.0, 31.0]))
    # Only rx - rz = -20° is fixed; nearest to (12, 31) on that line is (11.5, 31.5).
    np.testing.assert_allclose(np.degrees(got), [11.5, 90.0, 31.5], atol=1e-9)
    np.testing.assert_allclose(euler_to_matrix(got), m, atol=1e-12)


def test_quat_from_matrix_matches_scipy():
    m = Rotation.from_quat(QUATS).as_matrix()
    q = quat_from_matrix(m)
    same_rotation(q, QUATS)
    assert np.all(q[:, 3] >= 0.0)
    # Shepperd branches: near-180° rotations about each axis (trace ~ -1).
    for axis in np.eye(3):
        rot = Rotation.from_rotvec(axis * (np.pi - 1e-9))
        same_rotation(quat_from_matrix(rot.as_matrix()), rot.as_quat())


def test_quat_to_matrix_matches_scipy():
    np.testing.assert_allclose(quat_to_matrix(QUATS), Rotation.from_quat(QUATS).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(quat_to_matrix(3.0 * QUATS), Rotation.from_quat(QUATS).as_matrix(), atol=1e-14)


def test_quat_multiply_conjugate_rotate():
    a, b = QUATS[:100], QUATS[100:]
    same_rotation(quat_multiply(a, b), (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat())
    same_rotation(quat_conjugate(a), Rotation.from_quat(a).inv().as_quat())
    v = RNG.normal(size=(100, 3))
    np.testing.assert_allclose(quat_rotate(a, v), Rotation.from_quat(a).apply(v), atol=1e-13)


def test_quat_normalize_zero_is_identity():
    np.testing.assert_array_equal(quat_normalize(np.zeros((2, 4))), [[0, 0, 0, 1], [0, 0, 0, 1]])
    np.testing.assert_allclose(quat_normalize([0, 0, 2, 0]), [0, 0, 1, 0])


def test_quat_from_axis_angle():
    axis = RNG.normal(size=(50, 3))
    angle = RNG.uniform(-4, 4, 50)
    unit = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    expected = Rotation.from_rotvec(unit * angle[:, None]).as_quat()
    same_rotation(quat_from_axis_angle(axis, angle), expected)
    np.testing.assert_array_equal(quat_from_axis_angle([0, 0, 0], 1.0), [0, 0, 0, 1])


def test_slerp_midpoint_closed_form():
    # About one axis, the midpoint of angles α and β is the angle (α + β) / 2.
    axis = np.array([0.0, 0.6, 0.8])
    a, b = quat_from_axis_angle(axis, 0.4), quat_from_axis_angle(axis, 2.0)
    same_rotation(quat_slerp(a, b, 0.5), quat_from_axis_angle(axis, 1.2))
    same_rotation(quat_slerp(a, -b, 0.25), quat_from_axis_angle(axis, 0.8))  # sign-aligned
    t = np.array([0.0, 0.3, 1.0])
    got = quat_slerp(a, b, t)
    same_rotation(got, quat_from_axis_angle(axis, 0.4 + 1.6 * t))
    same_rotation(quat_slerp(a, a, 0.7), a)  # nlerp fallback, no NaN


def test_slerp_shortest_path():
    # 350° and 10° about Z: halfway is 0°, not 180°.
    a = quat_from_axis_angle([0, 0, 1], np.radians(350.0))
    b = quat_from_axis_angle([0, 0, 1], np.radians(10.0))
    same_rotation(quat_slerp(a, b, 0.5), [0, 0, 0, 1])


def test_weighted_average_two_equals_slerp_half():
    a, b = QUATS[:100], QUATS[100:]
    qs = np.stack([a, b], axis=1)
    got = quat_weighted_average(qs, np.full((100, 2), 0.5))
    same_rotation(got, quat_slerp(a, b, 0.5))
    same_rotation(quat_weighted_average(np.stack([a, -b], 1), [0.3, 0.3]), quat_slerp(a, b, 0.5))


def test_weighted_average_zero_weights_identity():
    np.testing.assert_array_equal(quat_weighted_average(QUATS[None, :3], [0.0, 0.0, 0.0]), [[0, 0, 0, 1]])


def test_markley_matches_scipy_mean():
    qs = QUATS[:5]
    w = np.array([0.1, 0.5, 0.2, 0.9, 0.3])
    same_rotation(quat_average_markley(qs, w), Rotation.from_quat(qs).mean(weights=w).as_quat())
    signs = np.array([1, -1, 1, -1, -1])[:, None]
    same_rotation(quat_average_markley(qs * signs, w), Rotation.from_quat(qs).mean(weights=w).as_quat())
    np.testing.assert_array_equal(quat_average_markley(qs, np.zeros(5)), [0, 0, 0, 1])


def test_swing_twist_pure_twist():
    theta = np.linspace(-np.pi + 1e-6, np.pi - 1e-6, 41)
    q = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), theta)
    swing, twist = swing_twist(q, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(twist, theta, atol=1e-12)
    same_rotation(swing, np.broadcast_to([0, 0, 0, 1.0], swing.shape))
    _, twist = swing_twist(-q, [2.0, 0.0, 0.0])  # sign and axis length do not matter
    np.testing.assert_allclose(twist, theta, atol=1e-12)
    _, half_turn = swing_twist(quat_from_axis_angle([1.0, 0, 0], -np.pi), [1.0, 0, 0])
    assert half_turn == pytest.approx(np.pi)  # range is (-π, π]


def test_swing_twist_recovers_swing_and_twist():
    beta = np.linspace(-2.5, 2.5, 11)
    theta = np.linspace(-3.0, 3.0, 11)
    swing_in = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), beta)
    twist_in = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), theta)
    swing, twist = swing_twist(quat_multiply(swing_in, twist_in), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(twist, theta, atol=1e-12)
    same_rotation(swing, swing_in)


def test_swing_twist_degenerate_is_zero_twist():
    q = quat_from_axis_angle([0.0, 1.0, 0.0], np.pi)  # 180° swing: no X component at all
    swing, twist = swing_twist(q, [1.0, 0.0, 0.0])
    assert twist == 0.0
    same_rotation(swing, q)


def test_unwrap_near():
    got = unwrap_near([np.radians(-170.0), 0.1, 7.0], [np.radians(190.0), 2 * np.pi, -6.0])
    np.testing.assert_allclose(got, [np.radians(190.0), 0.1 + 2 * np.pi, 7.0 - 4 * np.pi])


def test_orthonormalize_polar_and_reflection():
    rot = Rotation.from_quat(QUATS[:20]).as_matrix()
    l = RNG.normal(size=(20, 3, 3))
    spd = l @ np.swapaxes(l, 1, 2) + 0.5 * np.eye(3)
    np.testing.assert_allclose(orthonormalize(rot @ spd), rot, atol=1e-10)
    mirror = orthonormalize(np.diag([-1.0, 1.0, 1.0]) * 2.0)
    np.testing.assert_allclose(np.linalg.det(mirror), 1.0)
    np.testing.assert_allclose(mirror @ mirror.T, np.eye(3), atol=1e-14)


def test_orthonormalize_mixed_batch_matches_scipy_polar_per_matrix():
    """Scaled rotations (the normalised-columns case), sheared and mirrored matrices in one
    batch: each equals scipy.linalg.polar's rotation (flipped as documented for mirrors),
    and a matrix's result is the same alone as in the batch."""
    from scipy.linalg import polar

    rot = Rotation.from_quat(QUATS[:12]).as_matrix()
    m = rot * RNG.uniform(0.2, 3.0, (12, 1, 3))  # rotation x axis scale
    m[4:8] = m[4:8] @ (np.eye(3) + RNG.normal(0, 0.2, (4, 3, 3)))  # sheared
    m[8:10, :, 0] *= -1.0  # mirrored
    got = orthonormalize(m)
    for i in range(12):
        u, _ = polar(m[i])
        if np.linalg.det(u) < 0:  # the reflection case: flip the weakest singular direction
            w, s, vt = np.linalg.svd(m[i])
            u = w @ np.diag([1.0, 1.0, -1.0]) @ vt
        np.testing.assert_allclose(got[i], u, atol=1e-12)
        np.testing.assert_array_equal(orthonormalize(m[i]), got[i])
    np.testing.assert_allclose(got[:4], rot[:4], atol=1e-15)


def test_decompose_matrix():
    rot = Rotation.from_quat(QUATS[:20]).as_matrix()
    scale = RNG.uniform(0.2, 3.0, (20, 3))
    translate = RNG.normal(size=(20, 3))
    m = np.zeros((20, 4, 4))
    m[:, :3, :3] = rot * scale[:, None, :]
    m[:, :3, 3] = translate
    m[:, 3, 3] = 1.0
    t, r, s = decompose_matrix(m)
    np.testing.assert_allclose(t, translate)
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(s, scale, atol=1e-12)
    # Mirror in y: reported as negative scale x with a rotation that still rebuilds m.
    m[:, :3, 1] *= -1.0
    t, r, s = decompose_matrix(m)
    np.testing.assert_allclose(s, scale * [-1.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0)
    np.testing.assert_allclose(r * s[:, None, :], m[:, :3, :3], atol=1e-12)
