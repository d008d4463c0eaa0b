"""The curve bank (all curves at once) against the per-curve reference evaluator."""

import numpy as np
import pytest

from rigc.errors import EvalError
from rigc.kernels.curve import INFINITIES, TANGENTS, build_curve, evaluate_curve
from rigc.kernels.curve_bank import CurveBank


def _random_curves(rng, count):
    curves = []
    for _ in range(count):
        k = int(rng.integers(1, 7))
        times = np.cumsum(rng.uniform(0.5, 12.0, size=k)) + rng.uniform(-20, 20)
        if rng.random() < 0.5:
            times = np.round(times)  # integer keys: frames land exactly on them
            times = times + np.arange(k)  # keep them strictly increasing
        values = rng.uniform(-50, 50, size=k)
        tangents = [TANGENTS[i] for i in rng.integers(0, len(TANGENTS), size=k)]
        pre, post = (INFINITIES[i] for i in rng.integers(0, len(INFINITIES), size=2))
        curves.append(build_curve(times, values, tangents, pre, post))
    return curves


@pytest.mark.parametrize("seed", range(6))
def test_bank_matches_reference_everywhere(seed):
    rng = np.random.default_rng(seed)
    curves = _random_curves(rng, 40)
    keys = np.concatenate([c.times for c in curves])
    frames = np.concatenate([np.arange(-120, 160, 0.5), keys, rng.uniform(-500, 500, 200)])
    bank = CurveBank(curves).evaluate(frames)
    assert bank.shape == (len(curves), len(frames))
    for c, row in zip(curves, bank):
        np.testing.assert_allclose(row, evaluate_curve(c, frames), rtol=1e-12, atol=1e-9)


def test_step_holds_until_the_next_key_exactly():
    curve = build_curve([0.0, 10.0, 20.0], [1.0, 5.0, 2.0], "step")
    out = CurveBank([curve, curve]).evaluate(np.array([9.999999, 10.0, 19.5, 20.0, 25.0]))
    np.testing.assert_array_equal(out[0], [1.0, 5.0, 5.0, 2.0, 2.0])


def test_single_key_and_empty_frames():
    bank = CurveBank([build_curve([3.0], [7.0], "auto", "cycle", "oscillate")])
    np.testing.assert_array_equal(bank.evaluate(np.array([-1e6, 3.0, 1e6])), [[7.0] * 3])
    assert bank.evaluate(np.zeros(0)).shape == (1, 0)
    assert CurveBank([]).evaluate(np.arange(3.0)).shape == (0, 3)


def test_non_finite_frames_and_overflow_are_errors():
    bank = CurveBank([build_curve([0.0, 1.0], [0.0, 1e11], "linear", "linear", "linear")])
    with pytest.raises(EvalError, match="non-finite frame"):
        bank.evaluate(np.array([np.nan]))
    with pytest.raises(EvalError, match="overflowed"):
        bank.evaluate(np.array([1e300]))
