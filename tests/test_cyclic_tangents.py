"""Cyclic tangents: the loop key's slopes come from across the loop.

Expectations are computed independently of the kernel: the keys are unrolled
over several periods (cycleOffset adding its offset per period) and the
continued curve's slope is taken from scipy's PCHIP (the auto rule is
Fritsch-Carlson, which is PCHIP's interior rule) or from Catmull-Rom's
definition on the unrolled keys; the evaluated curve's derivative on each side
of the loop point is measured by fitting the exact cubic of each segment.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

from rigc.errors import SpecError
from rigc.kernels.curve import build_curve, evaluate_curve
from rigc.kernels.curve_bank import CurveBank

# The loop key is mid-motion in both: rising through it, uneven spacing.
KEYS = {
    "cycle": ([0.0, 5.0, 12.0, 20.0, 24.0], [0.0, 8.0, 3.0, -4.0, 0.0]),
    "cycleOffset": ([0.0, 6.0, 10.0, 19.0], [0.0, 3.0, 2.5, 9.0]),
}


def unrolled(t, v, mode, periods=range(-2, 3)):
    """The keys repeated over several periods, as the infinity continues them."""
    t, v = np.asarray(t), np.asarray(v)
    period, shift = t[-1] - t[0], (v[-1] - v[0]) if mode == "cycleOffset" else 0.0
    tt = np.concatenate([t[:-1] + n * period for n in periods] + [t[-1:] + periods[-1] * period])
    vv = np.concatenate([v[:-1] + n * shift for n in periods] + [v[-1:] + periods[-1] * shift])
    return tt, vv


def expected_loop_slope(rule, t, v, mode):
    tt, vv = unrolled(t, v, mode)
    loop = float(t[0])
    if rule == "auto":
        return float(PchipInterpolator(tt, vv).derivative()(loop))
    i = int(np.flatnonzero(tt == loop)[0])
    return (vv[i + 1] - vv[i - 1]) / (tt[i + 1] - tt[i - 1])  # Catmull-Rom


def one_sided_derivatives(evaluate, t_loop, h_left, h_right):
    """d/dt just before and just after the loop point, from the exact cubic of each segment."""
    s = np.array([0.0, 1 / 3, 2 / 3, 1.0])
    left = evaluate(t_loop - h_left * s)  # the last segment, s measured backwards
    right = evaluate(t_loop + h_right * np.array([0.2, 0.4, 0.6, 0.8]))
    dl = -np.polyfit(s, left, 3)[-2] / h_left
    dr = np.polyfit(np.array([0.2, 0.4, 0.6, 0.8]), right, 3)[-2] / h_right
    return dl, dr


@pytest.mark.parametrize("rule", ["auto", "spline"])
@pytest.mark.parametrize("mode", ["cycle", "cycleOffset"])
def test_loop_point_is_c1_with_the_continued_curves_slope(rule, mode):
    t, v = KEYS[mode]
    curve = build_curve(t, v, rule, mode, mode, cyclic=True)
    want = expected_loop_slope(rule, t, v, mode)
    assert abs(want) > 0.5  # mid-motion: a one-sided or flat end would differ
    period = t[-1] - t[0]
    for evaluate in (lambda f: evaluate_curve(curve, f),
                     lambda f: CurveBank([curve]).evaluate(f)[0]):
        for loop in (t[-1], t[-1] + period, t[0] - period):  # every loop point looks the same
            dl, dr = one_sided_derivatives(evaluate, loop, t[-1] - t[-2], t[1] - t[0])
            assert abs(dl - dr) < 1e-9, (dl, dr)
            assert abs(dl - want) < 1e-9, (dl, want)


@pytest.mark.parametrize("mode", ["cycle", "cycleOffset"])
def test_cyclic_auto_is_pchip_of_the_unrolled_keys_everywhere(mode):
    """Not just the slope: three whole periods equal scipy's PCHIP through five of them."""
    t, v = KEYS[mode]
    curve = build_curve(t, v, "auto", mode, mode, cyclic=True)
    tt, vv = unrolled(t, v, mode)
    period = t[-1] - t[0]
    f = np.linspace(t[0] - period, t[-1] + period, 3001)
    np.testing.assert_allclose(evaluate_curve(curve, f), PchipInterpolator(tt, vv)(f),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", ["cycle", "cycleOffset"])
def test_cyclic_spline_is_catmull_rom_of_the_unrolled_keys_everywhere(mode):
    t, v = KEYS[mode]
    curve = build_curve(t, v, "spline", mode, mode, cyclic=True)
    tt, vv = unrolled(t, v, mode)
    slopes = np.zeros_like(vv)  # the outermost keys lie outside the frames compared
    slopes[1:-1] = (vv[2:] - vv[:-2]) / (tt[2:] - tt[:-2])
    period = t[-1] - t[0]
    f = np.linspace(t[0] - period, t[-1] + period, 3001)
    np.testing.assert_allclose(evaluate_curve(curve, f), CubicHermiteSpline(tt, vv, slopes)(f),
                               rtol=0, atol=1e-9)


def test_linear_takes_the_secants_across_the_loop():
    t, v = KEYS["cycle"]
    c = build_curve(t, v, "linear", "cycle", "cycle", cyclic=True)
    last, first = (0.0 - -4.0) / 4.0, (8.0 - 0.0) / 5.0
    np.testing.assert_allclose([c.in_slopes[0], c.out_slopes[0]], [last, first])
    np.testing.assert_allclose([c.in_slopes[-1], c.out_slopes[-1]], [last, first])


def test_default_is_one_sided_so_existing_curves_do_not_move():
    t, v = KEYS["cycle"]
    c = build_curve(t, v, "auto", "cycle", "cycle")
    assert c.out_slopes[0] == 0.0 and c.in_slopes[-1] == 0.0  # flat ends, as before
    s = build_curve(t, v, "spline", "cycle", "cycle")
    assert s.out_slopes[0] == pytest.approx(8.0 / 5.0)  # one-sided secant


def test_cyclic_tangents_need_a_looping_infinity():
    with pytest.raises(SpecError, match="cyclic tangents need cycle or cycleOffset"):
        build_curve([0, 1, 2], [0, 1, 0], "auto", "constant", "oscillate", cyclic=True)
    # one looping side is enough: the loop point exists there
    build_curve([0, 1, 2], [0, 1, 0], "auto", "constant", "cycle", cyclic=True)


def test_random_cyclic_curves_bank_equals_reference():
    rng = np.random.default_rng(7)
    curves = []
    for _ in range(30):
        k = int(rng.integers(2, 8))
        times = np.cumsum(rng.uniform(0.5, 9.0, size=k))
        rule = ["linear", "spline", "auto", "flat"][int(rng.integers(0, 4))]
        mode = ["cycle", "cycleOffset"][int(rng.integers(0, 2))]
        curves.append(build_curve(times, rng.uniform(-40, 40, k), rule, mode, mode, cyclic=True))
    frames = np.linspace(-200, 250, 4001)
    bank = CurveBank(curves).evaluate(frames)
    for c, row in zip(curves, bank):
        np.testing.assert_allclose(row, evaluate_curve(c, frames), rtol=1e-12, atol=1e-9)


def test_spec_tangents_cyclic_is_auto_across_the_loop():
    from rigc.nodes.animation import CurveSpec, curve_from_spec

    t, v = KEYS["cycleOffset"]
    keys = [[a, b] for a, b in zip(t, v)]
    c = curve_from_spec(CurveSpec(keys=keys, tangents="cyclic", infinity="cycleOffset"), None)
    want = expected_loop_slope("auto", t, v, "cycleOffset")
    assert c.out_slopes[0] == pytest.approx(want, abs=1e-12)
    s = curve_from_spec(CurveSpec(keys=keys, tangents="spline", cyclicTangents=True,
                                  infinity="cycleOffset"), None)
    assert s.in_slopes[-1] == pytest.approx(expected_loop_slope("spline", t, v, "cycleOffset"))


def test_walk_cycle_body_keeps_its_speed_through_the_loop():
    """specs/walk_cycle.yaml: the pelvis height's velocity at frame 25 (= frame 1) is the same
    on both sides and is the continued curve's auto slope: 90.5 -> 90 -> 88.5 is mid-motion."""
    from pathlib import Path

    from rigc.api import load

    program = load(Path(__file__).parents[1] / "specs" / "walk_cycle.yaml")
    height = lambda f: program.evaluate(np.asarray(f, float)).matrices["pelvis"][:, 1, 3]  # noqa: E731
    t = [1, 4, 7, 10, 13, 16, 19, 22, 25]
    v = [90, 88.5, 92, 90.5, 90, 88.5, 92, 90.5, 90]
    want = expected_loop_slope("auto", t, v, "cycle")
    for loop in (25.0, 49.0):
        dl, dr = one_sided_derivatives(height, loop, 3.0, 3.0)
        assert abs(dl - dr) < 1e-9 and abs(dl - want) < 1e-9, (dl, dr, want)
    assert want == pytest.approx(-0.25)  # harmonic mean of -1/6 and -1/2: 2 / (-6 - 2)
