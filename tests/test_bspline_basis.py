"""rigc.kernels.bspline.basis_matrix (plain numpy Cox-de Boor, so a program load never
imports scipy.interpolate) against scipy's BSpline, an independent implementation, and
against the partition of unity."""

import numpy as np
import pytest
import scipy.interpolate

from rigc.kernels.bspline import basis_matrix


def _random_knots(rng, degree):
    inner = np.sort(rng.random(rng.integers(0, 8)))
    if inner.size > 1 and rng.random() < 0.4:
        inner[1] = inner[0]  # a repeated interior knot
    return np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)]), inner


@pytest.mark.parametrize("degree", [1, 2, 3, 4])
def test_basis_and_derivatives_equal_scipy(degree):
    rng = np.random.default_rng(degree)
    for _ in range(40):
        knots, inner = _random_knots(rng, degree)
        count = knots.size - degree - 1
        u = np.concatenate([rng.random(30), [0.0, 1.0], inner])  # ends and knots included
        for nu in range(degree + 2):
            expected = scipy.interpolate.BSpline(knots, np.eye(count), degree)(u, nu)
            np.testing.assert_allclose(basis_matrix(knots, degree, u, nu), expected,
                                       rtol=0, atol=1e-12 * max(1.0, np.abs(expected).max()))


def test_partition_of_unity_at_the_domain_ends():
    knots = np.array([0, 0, 0, 0, 0.3, 0.7, 1, 1, 1, 1.0])
    values = basis_matrix(knots, 3, np.array([0.0, 0.3, 0.5, 1.0]))
    np.testing.assert_allclose(values.sum(axis=1), 1.0, atol=1e-15)
    assert values[0, 0] == 1.0 and values[-1, -1] == 1.0  # clamped: the end points are ctrl
