"""Compiled segment search and Hermite / step evaluation of a CurveBank
(rigc.kernels.curve_bank.CurveBank._interpolate is the reference).

Why: the reference finds every sample's segment with one np.searchsorted over complex
keys (curve + 1j·time) of all C·F samples, then gathers each segment's keys: for 300
three-key curves over 10,000 frames that is 3 M complex comparisons and a dozen (C, F)
gathers, ≈ 0.3 s. Here each sample is a binary search in its own curve's keys and the
same Hermite formula, term by term in the reference's order, so the values are the
reference's (tests/test_curve_jit.py compares them bit for bit).
"""

from __future__ import annotations

from rigc.kernels.numba_start import njit  # cached kernels load without numba's registries



@njit(cache=True, nogil=True, error_model="numpy")
def interpolate(times, values, in_slopes, out_slopes, step, start, size, tm, out):
    """out (C, F) = each curve c's value at the times tm[c] (within its keyed range):
    times, values, in/out slopes, step (K,) every curve's keys concatenated, curve c's
    keys at start[c] : start[c] + size[c]."""
    last = len(times) - 1
    for c in range(tm.shape[0]):
        lo = start[c]
        hi = lo + max(size[c] - 2, 0)
        for f in range(tm.shape[1]):
            t = tm[c, f]
            a, b = lo, lo + size[c]  # first key time > t in [lo, lo + size): side="right"
            while a < b:
                mid = (a + b) // 2
                if times[mid] <= t:
                    a = mid + 1
                else:
                    b = mid
            i = min(max(a - 1, lo), hi)
            j = min(i + 1, last)
            t0, t1 = times[i], times[j]
            h = t1 - t0
            s = (t - t0) / h
            s2 = s * s
            s3 = s2 * s
            if step[i] and t < t1:
                out[c, f] = values[i]
                continue
            out[c, f] = ((2.0 * s3 - 3.0 * s2 + 1.0) * values[i]
                         + (s3 - 2.0 * s2 + s) * h * out_slopes[i]
                         + (-2.0 * s3 + 3.0 * s2) * values[j]
                         + (s3 - s2) * h * in_slopes[j])
