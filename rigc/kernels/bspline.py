"""Interpolating B-spline curves, fitted once and evaluated per frame by matmul.

The fit is global interpolation (Piegl & Tiller, The NURBS Book, sec. 9.2.1):
M points get M control points, a clamped knot vector whose interior knots
average `degree` consecutive parameters (eq. 9.8), and parameters from
normalised chord length (eq. 9.5), so the curve runs over u in [0, 1] and
passes through point i at u = params[i]. Because the fit is linear in the
points, `interpolation_matrix` gives the (M, M) matrix A with
ctrl = A @ points: a rig fits the knots once from its rest points and applies A
to the moving points every frame; `BSpline.basis` likewise gives a design
matrix evaluated once, so curve samples are `basis @ ctrl`.

Fewer points than degree + 1 lower the degree to M - 1 (two points give a
line), everywhere in this module. Coincident consecutive points (zero chord)
raise ValueError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _degree(M: int, degree: int) -> int:
    if M < 2:
        raise ValueError(f"a curve needs at least 2 points, got {M}")
    if degree < 1:
        raise ValueError(f"degree must be >= 1, got {degree}")
    return min(degree, M - 1)


def chord_params(points) -> np.ndarray:
    """Normalised cumulative chord lengths (M,) in [0, 1] of points (..., M, 3);
    for a batch, chord lengths are averaged over the leading axes (one shared
    parametrisation)."""
    pts = np.asarray(points, dtype=float)
    _degree(pts.shape[-2] if pts.ndim >= 2 else 0, 1)
    chords = np.linalg.norm(np.diff(pts, axis=-2), axis=-1).reshape(-1, pts.shape[-2] - 1).mean(axis=0)
    if np.any(chords <= 1e-12 * max(chords.max(initial=0.0), 1e-300)):
        i = int(np.argmax(chords <= 1e-12 * max(chords.max(initial=0.0), 1e-300)))
        raise ValueError(f"coincident curve points {i} and {i + 1}: chord-length parameters need distinct points")
    cum = np.concatenate([[0.0], np.cumsum(chords)])
    return cum / cum[-1]


def averaged_knots(params, degree: int = 3) -> np.ndarray:
    """Clamped knot vector (M + p + 1,) on [0, 1] for interpolation at `params`
    (M,), interior knots averaging p consecutive parameters."""
    u = np.asarray(params, dtype=float)
    p = _degree(u.size, degree)
    inner = np.convolve(u[1:-1], np.ones(p) / p, mode="valid") if u.size > p + 1 else np.empty(0)
    return np.concatenate([np.zeros(p + 1), inner, np.ones(p + 1)])


@dataclass(frozen=True, eq=False)
class BSpline:
    """A clamped B-spline basis: `knots` (C + degree + 1,), `degree`.
    Control points live outside (..., C, 3), so one basis serves every frame."""

    knots: np.ndarray
    degree: int

    @property
    def n_ctrl(self) -> int:
        return self.knots.size - self.degree - 1

    def basis(self, u, nu: int = 0) -> np.ndarray:
        """Design matrix (U, C) of the nu-th derivative of the basis functions
        at parameters u (U,), clipped to the domain [knots[p], knots[-p-1]]."""
        u = np.clip(np.asarray(u, dtype=float), self.knots[self.degree], self.knots[-self.degree - 1])
        return basis_matrix(np.asarray(self.knots, dtype=float), self.degree, u, nu)

    def evaluate(self, ctrl, u) -> np.ndarray:
        """Curve points (..., U, 3) at u (U,) for control points (..., C, 3)."""
        return self.basis(u) @ np.asarray(ctrl, dtype=float)

    def derivative(self, ctrl, u, nu: int = 1) -> np.ndarray:
        """nu-th derivative d^nu c / du^nu (..., U, 3) at u (U,)."""
        return self.basis(u, nu) @ np.asarray(ctrl, dtype=float)


def interpolation_matrix(params, degree: int = 3) -> np.ndarray:
    """(M, M) matrix A such that ctrl = A @ points interpolates the points at
    `params` with the knots `averaged_knots(params, degree)`."""
    u = np.asarray(params, dtype=float)
    spline = BSpline(averaged_knots(u, degree), _degree(u.size, degree))
    colloc = spline.basis(u)
    return np.linalg.solve(colloc, np.eye(u.size))


def interpolating_bspline(points, degree: int = 3, params=None) -> tuple[BSpline, np.ndarray]:
    """Fit points (..., M, 3): returns (BSpline, ctrl (..., M, 3)) with the
    curve through point i at u = params[i]. params default to
    `chord_params(points)`; pass the rest points' params to keep one
    parametrisation while the points move."""
    pts = np.asarray(points, dtype=float)
    u = chord_params(pts) if params is None else np.asarray(params, dtype=float)
    if u.shape != pts.shape[-2:-1]:
        raise ValueError(f"params must be ({pts.shape[-2]},), got {u.shape}")
    spline = BSpline(averaged_knots(u, degree), _degree(u.size, degree))
    return spline, interpolation_matrix(u, degree) @ pts


def basis_matrix(knots: np.ndarray, degree: int, u: np.ndarray, nu: int = 0) -> np.ndarray:
    """(U, C) values of the nu-th derivative of the C = len(knots) - degree - 1 B-spline
    basis functions at u (U,) inside the domain [knots[degree], knots[-degree-1]].

    Cox-de Boor's recursion (The NURBS Book, eq. 2.5) on whole columns, vectorised over
    u, with the derivative recursion N'(i,k) = k/(t[i+k]-t[i]) N(i,k-1) - k/(t[i+k+1]-
    t[i+1]) N(i+1,k-1) (eq. 2.7) and 0/0 = 0 at repeated knots. The span of u is the
    half-open [t[j], t[j+1]) clamped to the domain, so the domain's right end belongs to
    the last span, as scipy's BSpline evaluates it. Plain numpy because a rig evaluates
    bases at load (spline IK, lofts): importing scipy.interpolate for them cost a cached
    `rigc pose` of the creature ~0.4 s."""
    t = np.asarray(knots, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    count = t.size - degree - 1
    if nu > degree:
        return np.zeros((u.size, count))
    span = np.clip(np.searchsorted(t, u, side="right") - 1, degree, count - 1)
    values = np.zeros((u.size, t.size - 1))
    values[np.arange(u.size), span] = 1.0  # degree 0
    for k in range(1, degree + 1):
        left, right = _ratio(t[k:-1] - t[:-k - 1]), _ratio(t[k + 1:] - t[1:-k])
        if k > degree - nu:  # a derivative step
            values = k * (values[:, :-1] * left - values[:, 1:] * right)
        else:
            values = ((u[:, None] - t[:-k - 1]) * left * values[:, :-1]
                      + (t[k + 1:] - u[:, None]) * right * values[:, 1:])
    return values


def _ratio(denominator: np.ndarray) -> np.ndarray:
    """1/denominator, 0 where the knots repeat (the recursion's 0/0 = 0)."""
    out = np.zeros_like(denominator)
    np.divide(1.0, denominator, out=out, where=denominator > 0)
    return out
