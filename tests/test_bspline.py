"""Interpolating B-splines: checked against the points themselves, lines by
hand, knots by hand, and scipy's own interpolation and derivatives."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.interpolate

from rigc.kernels.bspline import (
    BSpline,
    averaged_knots,
    chord_params,
    interpolating_bspline,
    interpolation_matrix,
)


@pytest.mark.parametrize("M, degree", [(2, 3), (3, 3), (4, 3), (12, 3), (9, 2), (7, 1), (15, 5)])
def test_passes_through_points_at_chord_params(M, degree):
    pts = np.random.default_rng(M * 10 + degree).normal(size=(M, 3))
    spline, ctrl = interpolating_bspline(pts, degree)
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    u = np.concatenate([[0], np.cumsum(chords)]) / chords.sum()
    np.testing.assert_allclose(spline.evaluate(ctrl, u), pts, atol=1e-12)
    assert spline.degree == min(degree, M - 1)
    assert ctrl.shape == (M, 3)


def test_matches_scipy_interpolation_with_same_knots():
    pts = np.random.default_rng(2).normal(size=(10, 3))
    spline, ctrl = interpolating_bspline(pts)
    ref = scipy.interpolate.make_interp_spline(chord_params(pts), pts, k=3, t=spline.knots)
    np.testing.assert_allclose(ctrl, ref.c, atol=1e-10)


def test_averaged_knots_by_hand():
    knots = averaged_knots([0.0, 0.25, 0.5, 0.75, 1.0], 3)
    np.testing.assert_allclose(knots, [0, 0, 0, 0, 0.5, 1, 1, 1, 1])
    knots = averaged_knots([0.0, 0.1, 0.4, 0.6, 1.0], 2)
    np.testing.assert_allclose(knots, [0, 0, 0, 0.25, 0.5, 1, 1, 1])


def test_reproduces_straight_line_exactly():
    rng = np.random.default_rng(4)
    A, B = rng.normal(size=3), rng.normal(size=3)
    s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 8)]))
    pts = A + s[:, None] * (B - A)
    spline, ctrl = interpolating_bspline(pts)
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(spline.evaluate(ctrl, u), A + u[:, None] * (B - A), atol=1e-12)
    np.testing.assert_allclose(spline.derivative(ctrl, u), np.broadcast_to(B - A, (101, 3)), atol=1e-10)


def test_matrix_fit_applies_per_frame():
    rng = np.random.default_rng(6)
    rest = np.cumsum(rng.uniform(0.5, 1.0, size=(8, 3)), axis=0)
    params = chord_params(rest)
    A = interpolation_matrix(params)
    spline = BSpline(averaged_knots(params), 3)
    moving = rest + 0.3 * rng.normal(size=(20, 8, 3))
    ctrl = A @ moving
    np.testing.assert_allclose(spline.evaluate(ctrl, params), moving, atol=1e-12)
    batch_spline, batch_ctrl = interpolating_bspline(moving, params=params)
    np.testing.assert_allclose(batch_ctrl, ctrl, atol=1e-12)
    assert spline.evaluate(ctrl, np.linspace(0, 1, 33)).shape == (20, 33, 3)


def test_derivatives_match_scipy():
    pts = np.random.default_rng(8).normal(size=(9, 3))
    spline, ctrl = interpolating_bspline(pts)
    u = np.linspace(0, 1, 57)
    ref = scipy.interpolate.BSpline(spline.knots, ctrl, 3)
    for nu in (1, 2):
        np.testing.assert_allclose(spline.derivative(ctrl, u, nu), ref.derivative(nu)(u), atol=1e-9)


def test_parameters_outside_domain_are_clipped():
    pts = np.random.default_rng(10).normal(size=(5, 3))
    spline, ctrl = interpolating_bspline(pts)
    out = spline.evaluate(ctrl, [-0.5, 1.5])
    np.testing.assert_allclose(out, pts[[0, -1]], atol=1e-12)


def test_coincident_points_raise():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(ValueError, match="coincident curve points 1 and 2"):
        interpolating_bspline(pts)
    with pytest.raises(ValueError, match="at least 2 points"):
        interpolating_bspline(pts[:1], params=[0.0])
    with pytest.raises(ValueError, match="at least 2 points"):
        interpolating_bspline(pts[:1])
