"""IK kernels: expectations from geometry by hand, scipy rotations, or a
second construction -- never the solver's own output fed back."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigc.kernels.ik import (
    check_bone_lengths,
    place_chain_on_curve,
    solve_rotate_plane,
    solve_single_chain,
    solve_spline_ik,
)

RNG_SEED = 1234


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def perp(v, a):
    return v - np.sum(v * a, axis=-1, keepdims=True) * a


def bone_frames(P, rng):
    """World rotations with X along each bone (random roll); end joint random."""
    F, N, _ = P.shape
    Rw = np.empty((F, N, 3, 3))
    for i in range(N - 1):
        x = unit(P[:, i + 1] - P[:, i])
        y = unit(perp(rng.normal(size=(F, 3)), x))
        Rw[:, i] = np.stack([x, y, np.cross(x, y)], axis=-1)
    Rw[:, -1] = Rotation.random(F, random_state=rng).as_matrix()
    return Rw


def random_chain(F, N, rng, straight=False):
    L = rng.uniform(0.5, 3.0, size=(F, N - 1))
    d = unit(rng.normal(size=(F, N - 1, 3)))
    if straight:
        d[:] = d[:, :1]
    P = np.concatenate([rng.normal(size=(F, 1, 3)), np.zeros((F, N - 1, 3))], axis=1)
    P[:, 1:] = P[:, :1] + np.cumsum(L[..., None] * d, axis=1)
    return P, L


def assert_orthonormal(R):
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def assert_local_offsets_kept(P, Rw, P_new, Rw_new, scale=1.0):
    """Child offsets in the parent's local frame are those of the FK chain."""
    b = np.diff(P, axis=1)
    b_new = np.diff(P_new, axis=1)
    local = np.einsum("fnji,fnj->fni", Rw[:, :-1], b)
    np.testing.assert_allclose(b_new, scale * np.einsum("fnij,fnj->fni", Rw_new[:, :-1], local), atol=1e-9)


def reachable_two_bone(F, rng):
    P, L = random_chain(F, 3, rng)
    Rw = bone_frames(P, rng)
    lo, hi = np.abs(L[:, 0] - L[:, 1]) + 0.05, L.sum(1) - 0.05
    target = P[:, 0] + unit(rng.normal(size=(F, 3))) * rng.uniform(lo, hi)[:, None]
    pole = P[:, 0] + 3.0 * rng.normal(size=(F, 3))
    return P, Rw, L, target, pole


# --------------------------------------------------------------------------- two bones


def test_two_bone_reaches_with_pole_plane_and_side():
    rng = np.random.default_rng(RNG_SEED)
    P, Rw, L, target, pole = reachable_two_bone(2000, rng)
    Rw_new, P_new = solve_rotate_plane(P, Rw, target, pole)
    s = P[:, 0]
    np.testing.assert_allclose(P_new[:, 0], s, atol=0)
    np.testing.assert_allclose(P_new[:, 2], target, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P_new, axis=1), axis=-1), L, atol=1e-9)
    normal = unit(np.cross(target - s, pole - s))
    assert np.abs(np.sum((P_new[:, 1] - s) * normal, axis=-1)).max() < 1e-9
    toward_pole = perp(pole - s, unit(target - s))
    assert np.all(np.sum((P_new[:, 1] - s) * toward_pole, axis=-1) > 0)
    assert_orthonormal(Rw_new)
    assert_local_offsets_kept(P, Rw, P_new, Rw_new)
    # The end joint is carried by its parent's delta.
    D1 = Rw_new[:, 1] @ np.swapaxes(Rw[:, 1], -1, -2)
    np.testing.assert_allclose(Rw_new[:, 2], D1 @ Rw[:, 2], atol=1e-12)


def test_two_bone_345_by_hand():
    P = np.array([[[0.0, 0, 0], [3, 0, 0], [3, 4, 0]]])
    Rw = np.broadcast_to(np.eye(3), (1, 3, 3, 3))
    _, P_new = solve_rotate_plane(P, Rw, [[0.0, 0, 5]], [[0.0, 10, 0]])
    # cos(start angle) = (9 + 25 - 16) / (2*3*5) = 3/5; middle toward the pole (+Y).
    np.testing.assert_allclose(P_new[0], [[0, 0, 0], [0, 2.4, 1.8], [0, 0, 5]], atol=1e-12)
    b0, b1 = P_new[0, 1] - P_new[0, 0], P_new[0, 2] - P_new[0, 1]
    knee = np.degrees(np.arccos(np.dot(-b0, b1) / (3 * 4)))
    assert knee == pytest.approx(90.0, abs=1e-9)


def test_twist_rolls_middle_about_start_target_axis():
    rng = np.random.default_rng(7)
    P, Rw, _, target, pole = reachable_two_bone(500, rng)
    twist = rng.uniform(-3.0, 3.0, size=500)
    _, P0 = solve_rotate_plane(P, Rw, target, pole)
    Rw_t, P_t = solve_rotate_plane(P, Rw, target, pole, twist=twist)
    k = unit(target - P[:, 0])
    v0 = perp(P0[:, 1] - P[:, 0], k)
    vt = perp(P_t[:, 1] - P[:, 0], k)
    angle = np.arctan2(np.sum(k * np.cross(v0, vt), -1), np.sum(v0 * vt, -1))
    np.testing.assert_allclose(angle, twist, atol=1e-9)
    np.testing.assert_allclose(P_t[:, 2], target, atol=1e-9)
    assert_orthonormal(Rw_t)


def test_out_of_reach_straightens_along_the_ray():
    rng = np.random.default_rng(3)
    P, L = random_chain(200, 3, rng)
    Rw = bone_frames(P, rng)
    direction = unit(rng.normal(size=(200, 3)))
    target = P[:, 0] + direction * (L.sum(1) * rng.uniform(1.0, 5.0, 200))[:, None]
    Rw_new, P_new = solve_rotate_plane(P, Rw, target, P[:, 0] + rng.normal(size=(200, 3)))
    np.testing.assert_allclose(P_new[:, 1], P[:, 0] + L[:, :1] * direction, atol=1e-9)
    np.testing.assert_allclose(P_new[:, 2], P[:, 0] + L.sum(1, keepdims=True) * direction, atol=1e-9)
    assert_orthonormal(Rw_new)


def test_stretch_scales_bones_to_reach():
    P = np.array([[[0.0, 0, 0], [3, 0, 0], [3, 4, 0]]])
    Rw = bone_frames(P, np.random.default_rng(0))
    target = np.array([[0.0, 14.0, 0.0]])
    Rw_new, P_new = solve_rotate_plane(P, Rw, target, None, stretch=True)
    np.testing.assert_allclose(P_new[0], [[0, 0, 0], [0, 6, 0], [0, 14, 0]], atol=1e-12)
    assert_local_offsets_kept(P, Rw, P_new, Rw_new, scale=2.0)
    # In reach: no stretch.
    _, P_in = solve_rotate_plane(P, Rw, [[0.0, 5.0, 0.0]], None, stretch=True)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P_in, axis=1), axis=-1), [[3, 4]], atol=1e-12)


def test_soft_ik_formula():
    P = np.array([[[0.0, 0, 0], [3, 0, 0], [3, 4, 0]]])
    Rw = bone_frames(P, np.random.default_rng(0))
    D = np.array([5.0, 6.5, 7.0, 20.0])
    target = np.stack([D, 0 * D, 0 * D], -1)
    # Reach 7, softness 1: identity up to 6, then 6 + (1 - exp(-(D - 6))).
    expect = np.where(D <= 6, D, 6 + 1 - np.exp(-(D - 6)))
    _, P_new = solve_rotate_plane(P, Rw, target, None, soft=1.0)
    np.testing.assert_allclose(P_new[:, 2, 0], expect, atol=1e-12)
    np.testing.assert_allclose(P_new[:, 2, 1:], 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P_new, axis=1), axis=-1), [[3, 4]] * 4, atol=1e-9)
    # With stretch the end lands on the target; bones scale by D / softened reach.
    _, P_s = solve_rotate_plane(P, Rw, target, None, soft=1.0, stretch=True)
    np.testing.assert_allclose(P_s[:, 2], target, atol=1e-9)
    lengths = np.linalg.norm(np.diff(P_s, axis=1), axis=-1)
    np.testing.assert_allclose(lengths, np.array([3, 4]) * (D / expect)[:, None], atol=1e-9)


def test_target_at_start_keeps_fk_direction():
    P = np.array([[[1.0, 2, 3], [4, 2, 3], [4, 6, 3]]])  # FK start->end along (3, 4, 0)/5
    Rw = bone_frames(P, np.random.default_rng(0))
    Rw_new, P_new = solve_rotate_plane(P, Rw, P[:, 0], [[0.0, 0.0, 9.0]])
    assert np.isfinite(P_new).all() and np.isfinite(Rw_new).all()
    # Folded as far as it goes: end 4 - 3 = 1 along the FK direction.
    np.testing.assert_allclose(P_new[0, 2], [1.6, 2.8, 3.0], atol=1e-9)
    # Equal bones, fully folded FK chain, target at the start: still finite.
    P2 = np.array([[[0.0, 0, 0], [2, 0, 0], [0, 0, 0]]])
    Rw2 = np.broadcast_to(np.eye(3), (1, 3, 3, 3))
    for pole in (None, [[0.0, 0, 0]], [[0.0, 5, 0]]):
        R, Pn = solve_rotate_plane(P2, Rw2, [[0.0, 0, 0]], pole)
        assert np.isfinite(Pn).all() and np.isfinite(R).all()
        assert_orthonormal(R)
        np.testing.assert_allclose(np.linalg.norm(np.diff(Pn, axis=1), axis=-1), [[2, 2]], atol=1e-9)


def test_collinear_pole_falls_back_to_fk_plane():
    rng = np.random.default_rng(11)
    P, Rw, _, target, _ = reachable_two_bone(100, rng)
    pole = P[:, 0] + (target - P[:, 0]) * rng.uniform(-3, 3, size=(100, 1))
    R_pole, P_pole = solve_rotate_plane(P, Rw, target, pole)
    R_none, P_none = solve_rotate_plane(P, Rw, target, None)
    assert np.isfinite(P_pole).all()
    np.testing.assert_allclose(P_pole, P_none, atol=1e-12)
    np.testing.assert_allclose(R_pole, R_none, atol=1e-12)


def test_straight_fk_chain_and_collinear_pole_uses_joint_z():
    """Straight chain along X, identity rotations, pole on start->target: the
    plane normal is joint 0's world Z swung onto the target (X -> Y about Z
    keeps Z), so the middle sits on the +X side: s + 3*(0.6*Y + 0.8*X)."""
    straight = np.array([[0.0, 0, 0], [3, 0, 0], [7, 0, 0]])
    bent = np.array([[0.0, 0, 0], [3, 0, 0], [3, 4, 0]])
    P = np.stack([straight, bent])
    Rw = np.broadcast_to(np.eye(3), (2, 3, 3, 3))
    target = np.array([[0.0, 5, 0], [0.0, 0, 5]])
    pole = np.array([[0.0, 10, 0], [0.0, 10, 0]])
    Rw_new, P_new = solve_rotate_plane(P, Rw, target, pole)
    np.testing.assert_allclose(P_new[0], [[0, 0, 0], [2.4, 1.8, 0], [0, 5, 0]], atol=1e-12)
    # Frames are independent: each frame alone gives the same answer.
    for f in range(2):
        R1, P1 = solve_rotate_plane(P[f:f + 1], Rw[f:f + 1], target[f:f + 1], pole[f:f + 1])
        np.testing.assert_allclose(P1[0], P_new[f], atol=1e-15)
        np.testing.assert_allclose(R1[0], Rw_new[f], atol=1e-15)


def test_single_chain_is_rigid_swing_when_distance_matches():
    """Target at the FK start->end distance: the chain is only swung by the
    smallest rotation taking start->end onto start->target."""
    rng = np.random.default_rng(5)
    P, _ = random_chain(300, 3, rng)
    Rw = bone_frames(P, rng)
    s = P[:, 0]
    e = P[:, 2] - s
    target = s + Rotation.random(300, random_state=rng).apply(e)
    a, b = unit(e), unit(target - s)
    axis = unit(np.cross(a, b))
    R_min = Rotation.from_rotvec(axis * np.arccos(np.clip(np.sum(a * b, -1), -1, 1))[:, None]).as_matrix()
    Rw_new, P_new = solve_single_chain(P, Rw, target)
    np.testing.assert_allclose(P_new, s[:, None] + np.einsum("fij,fnj->fni", R_min, P - s[:, None]), atol=1e-9)
    np.testing.assert_allclose(Rw_new, R_min[:, None] @ Rw, atol=1e-9)


def test_broadcast_leading_axis_one():
    rng = np.random.default_rng(9)
    P, Rw, _, target, pole = reachable_two_bone(1, rng)
    targets = P[:, 0] + unit(rng.normal(size=(6, 3))) * 2.0
    twist = np.linspace(-1, 1, 6)
    R_b, P_b = solve_rotate_plane(P, Rw, targets, pole, twist=twist)
    R_t, P_t = solve_rotate_plane(np.repeat(P, 6, 0), np.repeat(Rw, 6, 0), targets,
                                  np.repeat(pole, 6, 0), twist=twist)
    assert P_b.shape == (6, 3, 3) and R_b.shape == (6, 3, 3, 3)
    np.testing.assert_allclose(P_b, P_t, atol=1e-15)
    np.testing.assert_allclose(R_b, R_t, atol=1e-15)


@pytest.mark.parametrize("N", [2, 3, 5])
def test_never_nan_on_degenerate_inputs(N):
    rng = np.random.default_rng(13)
    P, _ = random_chain(50, N, rng)
    Ps, _ = random_chain(50, N, rng, straight=True)
    P = np.concatenate([P, Ps])
    Rw = bone_frames(P, rng)
    s = P[:, 0]
    e = P[:, -1] - s
    cases = [s, s - e, s + 1e-14, P[:, -1], s + 100 * e]
    for target in cases:
        for pole in (None, s, target, s + 2 * (target - s), P[:, 1]):
            R, Pn = solve_rotate_plane(P, Rw, target, pole, twist=0.3)
            assert np.isfinite(R).all() and np.isfinite(Pn).all()
            assert_orthonormal(R)


# --------------------------------------------------------------------------- one bone


def test_single_joint_aims_and_rolls_to_pole():
    rng = np.random.default_rng(17)
    F = 300
    P, L = random_chain(F, 2, rng)
    Rw = bone_frames(P, rng)
    s = P[:, 0]
    target = s + 4.0 * rng.normal(size=(F, 3))
    pole = s + 4.0 * rng.normal(size=(F, 3))
    twist = rng.uniform(-3, 3, F)
    Rw_new, P_new = solve_rotate_plane(P, Rw, target, pole, twist=twist)
    aim = unit(target - s)
    np.testing.assert_allclose(P_new[:, 1], s + L * aim, atol=1e-9)
    np.testing.assert_allclose(Rw_new[:, 0, :, 0], aim, atol=1e-9)
    y_expect = Rotation.from_rotvec(aim * twist[:, None]).apply(unit(perp(pole - s, aim)))
    np.testing.assert_allclose(Rw_new[:, 0, :, 1], y_expect, atol=1e-9)
    assert_orthonormal(Rw_new)
    assert_local_offsets_kept(P, Rw, P_new, Rw_new)


def test_single_joint_without_pole_is_smallest_aim():
    rng = np.random.default_rng(19)
    F = 200
    P, _ = random_chain(F, 2, rng)
    Rw = bone_frames(P, rng)
    s = P[:, 0]
    target = s + rng.normal(size=(F, 3))
    a, b = unit(P[:, 1] - s), unit(target - s)
    R_min = Rotation.from_rotvec(unit(np.cross(a, b)) * np.arccos(np.sum(a * b, -1))[:, None]).as_matrix()
    for pole in (None, s + (target - s) * 2.5):  # no pole, or a collinear one
        Rw_new, _ = solve_rotate_plane(P, Rw, target, pole)
        np.testing.assert_allclose(Rw_new, R_min[:, None] @ Rw, atol=1e-9)


# --------------------------------------------------------------------------- longer chains


def test_long_chain_fabrik_in_pole_plane():
    rng = np.random.default_rng(23)
    F, N = 300, 5
    P, L = random_chain(F, N, rng)
    Rw = bone_frames(P, rng)
    s = P[:, 0]
    target = s + unit(rng.normal(size=(F, 3))) * (L.sum(1) * rng.uniform(0.3, 0.8, F))[:, None]
    pole = s + 3.0 * rng.normal(size=(F, 3))
    Rw_new, P_new = solve_rotate_plane(P, Rw, target, pole)
    np.testing.assert_allclose(P_new[:, -1], target, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P_new, axis=1), axis=-1), L, atol=1e-9)
    normal = unit(np.cross(target - s, pole - s))
    assert np.abs(np.einsum("fni,fi->fn", P_new - s[:, None], normal)).max() < 1e-9
    assert_orthonormal(Rw_new)
    assert_local_offsets_kept(P, Rw, P_new, Rw_new)
    # Out of reach: straight along the ray.
    far = s + unit(target - s) * 10 * L.sum(1, keepdims=True)
    _, P_far = solve_rotate_plane(P, Rw, far, pole)
    cum = np.concatenate([np.zeros((F, 1)), np.cumsum(L, 1)], 1)
    np.testing.assert_allclose(P_far, s[:, None] + cum[..., None] * unit(target - s)[:, None], atol=1e-9)


def test_zero_length_bone_raises():
    P = np.array([[[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]]])
    with pytest.raises(ValueError, match="zero-length bone 1"):
        check_bone_lengths(P[0])
    with pytest.raises(ValueError, match="zero-length bone 1"):
        solve_rotate_plane(P, np.broadcast_to(np.eye(3), (1, 4, 3, 3)), [[1.0, 1, 0]])
    check_bone_lengths(np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]]))


# --------------------------------------------------------------------------- spline IK


def point_to_polyline(points, curve):
    """Distance of each point (F,N,3) to the polyline curve (F,S,3)."""
    A, B = curve[:, None, :-1], curve[:, None, 1:]
    v = B - A
    t = np.clip(np.sum((points[:, :, None] - A) * v, -1) / np.sum(v * v, -1), 0, 1)
    closest = A + t[..., None] * v
    return np.linalg.norm(points[:, :, None] - closest, axis=-1).min(-1)


def arc_curves(F, S, rng):
    """Wiggly 3D curves, one per frame."""
    u = np.linspace(0, 1, S)
    amp = rng.uniform(0.5, 2.0, (F, 1))
    freq = rng.uniform(1.0, 3.0, (F, 1))
    return np.stack([10 * u + 0 * amp, amp * np.sin(freq * np.pi * u), amp * np.cos(freq * 2 * u)], -1)


def test_place_chain_chords_and_on_polyline():
    rng = np.random.default_rng(29)
    F, S = 50, 200
    curve = arc_curves(F, S, rng)
    lengths = rng.uniform(0.3, 0.8, 9)
    joints = place_chain_on_curve(curve, lengths)
    np.testing.assert_allclose(joints[:, 0], curve[:, 0], atol=0)
    np.testing.assert_allclose(np.linalg.norm(np.diff(joints, axis=1), axis=-1),
                               np.broadcast_to(lengths, (F, 9)), atol=1e-9)
    assert point_to_polyline(joints, curve).max() < 1e-9
    # Joints advance along the curve: arc-length parameter increases.
    order = np.argmin(np.linalg.norm(joints[:, :, None] - curve[:, None], axis=-1), axis=-1)
    assert np.all(np.diff(order, axis=1) >= 0)


def walk_reference(curve, lengths):
    """Per-frame Python walk along the polyline (np.roots for each crossing)."""
    tangent = unit(curve[-1] - curve[-2])
    pts = list(curve) + [curve[-1] + tangent * 1e6]
    p, seg, joints = curve[0], 0, [curve[0]]
    for L in lengths:
        A = p
        while np.linalg.norm(pts[seg + 1] - p) < L:
            seg += 1
            A = pts[seg]
        v, r = pts[seg + 1] - A, A - p
        roots = np.roots([v @ v, 2 * r @ v, r @ r - L * L]).real
        p = A + roots.max() * v
        joints.append(p)
    return np.array(joints)


def test_place_chain_matches_walk_on_tight_helix():
    """A coil much narrower than the bones: many samples inside each sphere,
    so the exit lies far along the curve."""
    th = np.linspace(0, 12 * np.pi, 900)
    radius = np.array([0.05, 0.2, 0.4])[:, None]
    helix = np.stack([radius * np.cos(th), radius * np.sin(th), 0.02 * th + 0 * radius], -1)
    lengths = np.array([0.5, 0.3, 0.7, 0.25, 0.6])
    joints = place_chain_on_curve(helix, lengths)
    for f in range(3):
        np.testing.assert_allclose(joints[f], walk_reference(helix[f], lengths), atol=1e-9)


def test_place_chain_matches_walk_on_doubling_back_curve():
    """Out and back three times, then away: the first exit is almost half the
    curve on (beyond the solver's first search window)."""
    legs = [0, 1, 0, 1, 0, 1, 0, 10]
    x = np.concatenate([np.linspace(a, b, 41)[:-1] for a, b in zip(legs, legs[1:])] + [[10.0]])
    curve = np.stack([x, 0.01 * np.arange(x.size), 0 * x], -1)
    lengths = np.array([1.5, 2.0, 1.0])
    joints = place_chain_on_curve(curve[None], lengths)
    np.testing.assert_allclose(joints[0], walk_reference(curve, lengths), atol=1e-9)


def test_place_chain_runs_off_along_end_tangent():
    line = np.stack([np.linspace(0, 5, 11), np.zeros(11), np.zeros(11)], -1)[None]
    joints = place_chain_on_curve(line, [2.0, 2.0, 2.0, 2.0])
    np.testing.assert_allclose(joints[0, :, 0], [0, 2, 4, 6, 8], atol=1e-12)
    np.testing.assert_allclose(joints[0, :, 1:], 0, atol=1e-12)
    # Quarter circle of radius 1 ending with tangent +Y at (0, 1): overrun goes up.
    th = np.linspace(-np.pi / 2, 0, 400)
    arc = np.stack([np.cos(th) - 1, np.sin(th) + 1, 0 * th], -1)[None]
    joints = place_chain_on_curve(arc, [0.5] * 8)
    end, tangent = arc[0, -1], unit(arc[0, -1] - arc[0, -2])
    beyond = joints[0, -3:] - end
    np.testing.assert_allclose(np.cross(beyond, tangent), 0, atol=1e-12)
    assert np.all(beyond @ tangent > 0)
    np.testing.assert_allclose(np.linalg.norm(np.diff(joints[0], axis=0), axis=-1), 0.5, atol=1e-12)


def test_place_chain_stretch_and_start():
    line = np.stack([np.linspace(0, 10, 21), np.zeros(21), np.zeros(21)], -1)[None]
    joints = place_chain_on_curve(line, [1.0, 2.0, 3.0], stretch=True)
    np.testing.assert_allclose(joints[0, :, 0], [0, 10 / 6, 5, 10], atol=1e-12)
    joints = place_chain_on_curve(line, [1.0, 2.0], start=0.25)
    np.testing.assert_allclose(joints[0, :, 0], [2.5, 3.5, 5.5], atol=1e-12)


def test_spline_ik_roll_twist_linear_and_minimal_swing():
    rng = np.random.default_rng(31)
    F, N = 40, 8
    P, L = random_chain(F, N, rng)
    Rw = bone_frames(P, rng)
    curve = 3.0 * arc_curves(F, 600, rng) + P[:, :1]  # longer than any chain
    roll = rng.uniform(-1, 1, F)
    twist = rng.uniform(-2, 2, F)
    R0, P0 = solve_spline_ik(P, Rw, curve, 0.0, 0.0)
    R1, P1 = solve_spline_ik(P, Rw, curve, roll, twist)
    np.testing.assert_allclose(P0, P1, atol=0)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P1, axis=1), axis=-1), L, atol=1e-9)
    assert point_to_polyline(P1, curve).max() < 1e-9
    assert_orthonormal(R1)
    assert_local_offsets_kept(P, Rw, P1, R1)
    a = unit(np.diff(P, axis=1))
    a_new = unit(np.diff(P1, axis=1))
    # Without roll: the smallest rotation from the FK bone to the new bone.
    rotvec = Rotation.from_matrix((R0[:, :-1] @ np.swapaxes(Rw[:, :-1], -1, -2)).reshape(-1, 3, 3)).as_rotvec()
    angle = np.arccos(np.clip(np.sum(a * a_new, -1), -1, 1))
    expect = unit(np.cross(a, a_new)) * angle[..., None]
    np.testing.assert_allclose(rotvec.reshape(F, N - 1, 3), expect, atol=1e-9)
    # Roll: about the new bone by roll + twist * i / (N - 2).
    rel = Rotation.from_matrix((R1[:, :-1] @ np.swapaxes(R0[:, :-1], -1, -2)).reshape(-1, 3, 3)).as_rotvec()
    theta = roll[:, None] + twist[:, None] * np.arange(N - 1) / (N - 2)
    np.testing.assert_allclose(rel.reshape(F, N - 1, 3), a_new * theta[..., None], atol=1e-9)
    # End joint carried by its parent.
    D = R1[:, -2] @ np.swapaxes(Rw[:, -2], -1, -2)
    np.testing.assert_allclose(R1[:, -1], D @ Rw[:, -1], atol=1e-12)
