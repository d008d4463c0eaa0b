"""The output guard: one summing pass, exact about which frame is bad."""

import numpy as np
import pytest

from rigc.errors import EvalError
from rigc.evaluate.program import check_finite


def test_huge_but_finite_values_pass_although_their_sum_overflows():
    values = np.full((3, 4, 3), 3.0e38, dtype=np.float32)  # each frame's sum is inf in float32
    check_finite(values, "mesh 'm'", np.arange(1.0, 4.0))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_first_bad_frame_is_named(bad):
    values = np.zeros((5, 2, 3))
    values[3, 1, 2] = bad
    values[4, 0, 0] = bad
    with pytest.raises(EvalError, match="mesh 'm' is not finite at frame 13"):
        check_finite(values, "mesh 'm'", np.arange(10.0, 15.0))
