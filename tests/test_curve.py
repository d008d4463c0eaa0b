"""Animation curves: expectations by hand, by scipy, or by a curve's defining identity."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline

from rigc.errors import EvalError, SpecError
from rigc.kernels.curve import (
    INFINITIES,
    TANGENTS,
    build_curve,
    curve_from_arrays,
    curve_to_arrays,
    evaluate_curve,
)


def ev(curve, frames) -> np.ndarray:
    return evaluate_curve(curve, np.asarray(frames, dtype=np.float64))


def test_names():
    assert TANGENTS == ("linear", "step", "flat", "spline", "auto")
    assert INFINITIES == ("constant", "linear", "cycle", "cycleOffset", "oscillate")


def test_linear_by_hand_including_fractional_frames():
    c = build_curve([1, 5, 7], [0, 8, 2], "linear")
    got = ev(c, [1, 3, 5, 6, 6.5, 7, 2.25, 1.5])
    np.testing.assert_allclose(got, [0, 4, 8, 5, 3.5, 2, 2.5, 1.0], atol=1e-12)


def test_keys_are_hit_exactly_for_every_type():
    t, v = [0.0, 3.0, 4.5, 10.0], [1.0, -2.0, 7.0, 0.5]
    for kind in TANGENTS:
        np.testing.assert_array_equal(ev(build_curve(t, v, kind), t), v)


def test_step_holds_until_next_key():
    c = build_curve([0, 10, 20], [1, 5, -3], "step")
    got = ev(c, [0, 0.5, 9.999, 10, 15.25, 19.9, 20, 30, -4])
    np.testing.assert_array_equal(got, [1, 1, 1, 5, 5, 5, -3, -3, 1])


def test_per_key_tangents_step_only_affects_its_own_segment():
    # key 0 step, key 1 linear, key 2 linear: [0,10] holds 1, [10,20] is a line 5 -> -3.
    c = build_curve([0, 10, 20], [1, 5, -3], ["step", "linear", "linear"])
    np.testing.assert_allclose(ev(c, [5, 10, 15, 17.5]), [1, 5, 1, -1], atol=1e-12)


def test_flat_tangents_zero_derivative_at_keys():
    t = np.array([0.0, 4.0, 9.0, 12.0])
    c = build_curve(t, [0.0, 3.0, -1.0, 5.0], "flat")
    e = 1e-5
    right = (ev(c, t[:-1] + e) - ev(c, t[:-1])) / e
    left = (ev(c, t[1:]) - ev(c, t[1:] - e)) / e
    np.testing.assert_allclose(right, 0.0, atol=1e-3)
    np.testing.assert_allclose(left, 0.0, atol=1e-3)


def test_spline_three_keys_hand_hermite():
    # slopes: key0 secant 2, key1 (2-0)/(6-0) = 1/3, key2 secant -1/2.
    # t=1: h=2, s=1/2 -> 0.5*0 + 0.125*2*2 + 0.5*4 - 0.125*2*(1/3) = 29/12
    # t=4: h=4, s=1/2 -> 0.5*4 + 0.125*4/3 + 0.5*2 + 0.125*4*0.5   = 41/12
    c = build_curve([0, 2, 6], [0, 4, 2], "spline")
    np.testing.assert_allclose(ev(c, [1, 4]), [29 / 12, 41 / 12], rtol=1e-14)
    ref = CubicHermiteSpline([0, 2, 6], [0, 4, 2], [2, 1 / 3, -0.5])
    x = np.linspace(0, 6, 61)
    np.testing.assert_allclose(ev(c, x), ref(x), atol=1e-12)


def test_mixed_types_match_scipy_hermite():
    t, v = [0.0, 1.0, 3.0, 4.0], [0.0, 2.0, 2.5, -1.0]
    c = build_curve(t, v, ["flat", "spline", "linear", "auto"])
    # in/out slopes: k0 0; k1 (2.5-0)/3; k2 in (2.5-2)/2, out (-1-2.5)/1; k3 auto end -> 0.
    s1 = 2.5 / 3
    x = np.linspace(0, 4, 81)
    seg = [
        CubicHermiteSpline([0, 1], [0, 2], [0, s1]),
        CubicHermiteSpline([1, 3], [2, 2.5], [s1, 0.25]),
        CubicHermiteSpline([3, 4], [2.5, -1], [-3.5, 0]),
    ]
    want = np.where(x < 1, seg[0](x), np.where(x < 3, seg[1](x), seg[2](x)))
    np.testing.assert_allclose(ev(c, x), want, atol=1e-12)


@st.composite
def monotone_keys(draw):
    k = draw(st.integers(2, 8))
    gaps = draw(st.lists(st.floats(0.05, 20), min_size=k - 1, max_size=k - 1))
    rises = draw(st.lists(st.floats(0, 100), min_size=k - 1, max_size=k - 1))
    sign = draw(st.sampled_from([1.0, -1.0]))
    t = np.concatenate([[draw(st.floats(-50, 50))], np.cumsum(gaps)])
    t[1:] += t[0]
    v = sign * np.concatenate([[0.0], np.cumsum(rises)])
    return t, v


@settings(max_examples=150, deadline=None)
@given(monotone_keys())
def test_auto_never_overshoots_on_monotone_keys(keys):
    t, v = keys
    c = build_curve(t, v, "auto")
    x = np.linspace(t[0], t[-1], 4001)
    y = ev(c, x)
    tol = 1e-9 * (1 + np.abs(v).max())
    sign = 1.0 if v[-1] >= v[0] else -1.0
    assert np.all(sign * np.diff(y) >= -tol)
    # every segment stays between its own two key values
    i = np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2)
    lo = np.minimum(v[i], v[i + 1]) - tol
    hi = np.maximum(v[i], v[i + 1]) + tol
    assert np.all((y >= lo) & (y <= hi))


def test_auto_flat_at_extrema_and_smooth_on_monotone_run():
    t = np.array([0.0, 5.0, 8.0, 12.0, 20.0])
    v = np.array([0.0, 10.0, 4.0, 2.0, 9.0])  # key 1 max, key 3 min, keys 2 on a run
    c = build_curve(t, v, "auto")
    e = 1e-6
    deriv = (ev(c, t + e) - ev(c, t - e)) / (2 * e)
    np.testing.assert_allclose(deriv[[0, 1, 3, 4]], 0.0, atol=1e-4)  # extrema + flat ends
    # key 2 (run 10 -> 4 -> 2): PCHIP's weighted harmonic mean, same as scipy's
    from scipy.interpolate import PchipInterpolator

    want = PchipInterpolator(t, v).derivative()(8.0)
    np.testing.assert_allclose(deriv[2], want, rtol=1e-5)
    assert deriv[2] < 0


def test_cycle_repeats_exactly_far_away():
    t = [0.0, 3.0, 7.0, 10.0]
    c = build_curve(t, [1.0, 4.0, -2.0, 6.0], "spline", "cycle", "cycle")
    period = 10.0
    f = np.array([1000.0, 1000.37, -500.0, -500.81, 12.5, -3.25, 0.4])
    np.testing.assert_allclose(ev(c, f + period), ev(c, f), atol=1e-12, rtol=0)
    # and equal to the keyed range at the same phase
    np.testing.assert_allclose(ev(c, [1003.0, -493.0, 21.5]), ev(c, [3.0, 7.0, 1.5]), atol=1e-12)


def test_cycle_offset_adds_per_cycle_offset():
    c = build_curve([0, 10, 20], [0.0, 5.0, 3.0], "spline", "cycleOffset", "cycleOffset")
    f = np.array([0.0, 2.5, 5.0, 13.0, 19.0])
    for n in (-3, -1, 1, 2, 50):
        np.testing.assert_allclose(ev(c, f + 20 * n), ev(c, f) + 3.0 * n, atol=1e-10)
    # continuous across the wrap: the end of a cycle meets the next one's start
    np.testing.assert_allclose(ev(c, [20.0, 40.0]), [3.0, 6.0], atol=1e-12)


def test_oscillate_mirrors_at_both_ends():
    c = build_curve([2, 6, 12], [0.0, 7.0, 3.0], "spline", "oscillate", "oscillate")
    x = np.array([0.0, 0.5, 3.3, 7.0, 9.75])
    np.testing.assert_allclose(ev(c, 12 + x), ev(c, 12 - x), atol=1e-12)  # mirror at last key
    np.testing.assert_allclose(ev(c, 2 - x), ev(c, 2 + x), atol=1e-12)  # mirror at first key
    f = np.array([3.1, 7.0, 11.9, -40.0, 100.5])
    np.testing.assert_allclose(ev(c, f + 20), ev(c, f), atol=1e-12)  # period 2 * 10


def test_linear_infinity_continues_end_slopes():
    c = build_curve([0, 10, 14], [0.0, 5.0, 13.0], "linear", "linear", "linear")
    np.testing.assert_allclose(ev(c, [-4, -100]), [-2.0, -50.0], atol=1e-12)
    np.testing.assert_allclose(ev(c, [16, 114]), [17.0, 213.0], atol=1e-12)
    s = build_curve([0, 10, 14], [0.0, 5.0, 13.0], "spline", "linear", "linear")
    np.testing.assert_allclose(ev(s, [-4, 16]), [-2.0, 17.0], atol=1e-12)  # one-sided secants
    f = build_curve([0, 10, 14], [0.0, 5.0, 13.0], "flat", "linear", "linear")
    np.testing.assert_allclose(ev(f, [-4, 16]), [0.0, 13.0], atol=1e-12)


def test_constant_infinity_holds_end_values():
    c = build_curve([1, 4], [2.0, -6.0], "spline")
    np.testing.assert_array_equal(ev(c, [-1e6, 0.999, 4.001, 1e6]), [2.0, 2.0, -6.0, -6.0])


def test_single_key_is_constant():
    for mode in INFINITIES:
        c = build_curve([5.0], [3.5], "spline", mode, mode)
        np.testing.assert_array_equal(ev(c, [-100, 5, 5.5, 1e4]), 3.5)


def test_walk_cycle_is_periodic_with_period_24():
    t = [1, 7, 13, 19, 25]
    v = [0.0, 30.0, 0.0, -30.0, 0.0]
    c = build_curve(t, v, "spline", "cycle", "cycle")
    f = np.linspace(-100, 100, 2001)
    np.testing.assert_allclose(ev(c, f + 24), ev(c, f), atol=1e-12, rtol=0)
    np.testing.assert_allclose(ev(c, [1, 25, 49, -23]), 0.0, atol=1e-12)


def test_vectorised_100k_frames_fast():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.5, 3, 60))
    c = build_curve(t, rng.normal(size=60), "auto", "cycleOffset", "oscillate")
    f = rng.uniform(t[0] - 500, t[-1] + 500, 100_000)
    start = time.perf_counter()
    y = ev(c, f)
    assert time.perf_counter() - start < 0.5
    assert y.shape == (100_000,) and y.dtype == np.float64 and np.all(np.isfinite(y))


def test_round_trip_through_npz():
    c = build_curve([0, 2, 5], [1.0, 3.0, 0.0], ["step", "auto", "linear"], "cycle", "linear")
    buf = io.BytesIO()
    np.savez(buf, **curve_to_arrays(c))
    buf.seek(0)
    with np.load(buf) as data:
        back = curve_from_arrays(data)
    assert (back.pre_infinity, back.post_infinity) == ("cycle", "linear")
    f = np.linspace(-10, 20, 301)
    np.testing.assert_array_equal(ev(back, f), ev(c, f))


def test_curve_is_read_only():
    c = build_curve([0, 1], [0, 1], "linear")
    with pytest.raises(ValueError):
        c.values[0] = 5.0


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(times=[0, 7, 5], values=[0, 1, 2]), "key 2 at frame 5 after frame 7"),
        (dict(times=[0, 3, 3], values=[0, 1, 2]), "strictly increasing"),
        (dict(times=[0, np.nan], values=[0, 1]), "key times must be finite"),
        (dict(times=[0, 1], values=[0, np.inf]), "key values must be finite"),
        (dict(times=[0, 1], values=[0, 1, 2]), "2 key times but 3 key values"),
        (dict(times=[], values=[]), "non-empty"),
        (dict(times=["a", "b"], values=[0, 1]), "key times must be numbers"),
        (dict(times=[[0, 1], [2]], values=[0, 1]), "key times"),
        (dict(times=[0, 1], values=[0, 1], tangents="bezier"), "unknown tangent type 'bezier'"),
        (dict(times=[0, 1], values=[0, 1], tangents=["flat"]), "2 keys but 1 tangent types"),
        (dict(times=[0, 1], values=[0, 1], tangents=["flat", 3]), "at key 1"),
        (dict(times=[0, 1], values=[0, 1], pre_infinity="loop"), "unknown pre-infinity 'loop'"),
        (dict(times=[0, 1], values=[0, 1], post_infinity="Cycle"), "unknown post-infinity"),
        (dict(times=[0, 1e-300], values=[-1e308, 1e308]), "overflow"),
    ],
)
def test_bad_input_raises_spec_error(kwargs, fragment):
    kwargs = {"tangents": "linear", **kwargs}
    with pytest.raises(SpecError, match=fragment):
        build_curve(**kwargs)


def test_bad_artefact_raises_spec_error():
    d = curve_to_arrays(build_curve([0, 1], [0, 1], "linear"))
    with pytest.raises(SpecError, match="missing"):
        curve_from_arrays({k: d[k] for k in d if k != "step"})
    with pytest.raises(SpecError, match="strictly increasing"):
        curve_from_arrays({**d, "times": np.array([1.0, 0.0])})
    with pytest.raises(SpecError, match="unknown post-infinity"):
        curve_from_arrays({**d, "post_infinity": np.array("nope")})


def test_non_finite_frames_and_overflow_raise_eval_error():
    c = build_curve([0, 1], [0, 1e300], "linear", "linear", "linear")
    with pytest.raises(EvalError):
        ev(c, [np.nan])
    with pytest.raises(EvalError, match="non-finite"):
        ev(c, [1e10])
