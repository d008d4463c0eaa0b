"""Many animation curves evaluated at once: (C curves) x (F frames) in a few array ops.

Why: a rig has hundreds of curves and a bake evaluates them chunk after
chunk; one numpy call sequence per curve costs ~0.1 ms of Python overhead
each, more than the arithmetic. The bank concatenates every curve's keys and
does the same math as `rigc.kernels.curve.evaluate_curve` (the reference;
tests compare the two) over a (C, F) grid:
- infinities: per-curve mode codes select the wrap of each out-of-range frame;
- the segment search is one `np.searchsorted` over complex keys
  `curve + 1j * time`, which numpy orders lexicographically (real part, then
  imaginary) — exact, with no scaled-offset rounding;
- the Hermite / step evaluation gathers each sample's segment.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rigc.errors import EvalError
from rigc.kernels.curve import INFINITIES, Curve

_CONSTANT, _LINEAR, _CYCLE, _CYCLE_OFFSET, _OSCILLATE = range(len(INFINITIES))


class CurveBank:
    """A fixed set of prepared curves; `evaluate(frames)` -> (C, F) float64."""

    def __init__(self, curves: Sequence[Curve]):
        self.count = len(curves)
        sizes = np.array([c.times.size for c in curves], dtype=np.int64)
        self.start = np.cumsum(sizes) - sizes
        self.size = sizes
        cat = (lambda name: np.concatenate([getattr(c, name) for c in curves])  # noqa: E731
               if curves else np.zeros(0))
        self.times, self.values = cat("times"), cat("values")
        self.in_slopes, self.out_slopes = cat("in_slopes"), cat("out_slopes")
        self.step = cat("step").astype(bool)
        owner = np.repeat(np.arange(self.count), sizes)
        self._keys = owner + 1j * self.times  # sorted: by curve, then time
        last = self.start + sizes - 1
        if not curves:
            self.start = last = np.zeros(0, dtype=np.int64)
        self.first_t, self.last_t = self.times[self.start], self.times[last]
        self.first_v, self.last_v = self.values[self.start], self.values[last]
        self.pre_slope, self.post_slope = self.in_slopes[self.start], self.out_slopes[last]
        self.pre = np.array([INFINITIES.index(c.pre_infinity) for c in curves], dtype=np.int64)
        self.post = np.array([INFINITIES.index(c.post_infinity) for c in curves], dtype=np.int64)
        self.single = sizes == 1

    def evaluate(self, frames: np.ndarray, compiled: bool = False) -> np.ndarray:
        """(C, F) values at `frames` (F,); compiled: the segment search and Hermite
        evaluation by rigc.kernels.curve_jit (the same values; numba imported then)."""
        f = np.asarray(frames, dtype=np.float64).reshape(1, -1)
        if not np.all(np.isfinite(f)):
            raise EvalError("curve evaluated at a non-finite frame")
        col = lambda a: a[:, None]  # noqa: E731  (per-curve column against the frame row)
        tm = np.broadcast_to(f, (self.count, f.shape[1])).copy()
        offset = np.zeros_like(tm)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for side, modes, slope, edge in ((f < col(self.first_t), self.pre, self.pre_slope,
                                              self.first_t),
                                             (f > col(self.last_t), self.post, self.post_slope,
                                              self.last_t)):
                if side.any():
                    self._wrap(side, modes, slope, edge, f, tm, offset)
            out = self._interpolate(tm, compiled) + offset
        out[self.single] = col(self.first_v[self.single])
        if not np.all(np.isfinite(out)):
            raise EvalError("curve value overflowed to a non-finite number")
        return out

    def _wrap(self, side, modes, slope, edge, f, tm, offset) -> None:
        """Map out-of-range samples to (time inside the keyed range, value offset)."""
        col = lambda a: a[:, None]  # noqa: E731
        hold = side & col((modes == _CONSTANT) | (modes == _LINEAR))
        tm[hold] = np.broadcast_to(col(edge), tm.shape)[hold]
        lin = side & col(modes == _LINEAR)
        offset[lin] = (col(slope) * (f - col(edge)))[lin]
        cyc = side & col(modes >= _CYCLE)
        if not cyc.any():
            return
        period = col(self.last_t - self.first_t)
        n = np.floor((f - col(self.first_t)) / period)
        local = (f - col(self.first_t)) - n * period
        osc = col(modes == _OSCILLATE) & (np.mod(n, 2.0) == 1.0)
        local = np.where(osc, period - local, local)
        wrapped = col(self.first_t) + np.clip(local, 0.0, period)
        tm[cyc] = wrapped[cyc]
        cyo = side & col(modes == _CYCLE_OFFSET)
        offset[cyo] = (n * col(self.last_v - self.first_v))[cyo]

    def _interpolate(self, tm: np.ndarray, compiled: bool = False) -> np.ndarray:
        """Piecewise Hermite / step value of each curve at times within its keyed range."""
        if compiled:
            from rigc.kernels.curve_jit import interpolate

            out = np.empty_like(tm)
            interpolate(self.times, self.values, self.in_slopes, self.out_slopes, self.step,
                        self.start, self.size, tm, out)
            return out
        owner = np.arange(self.count)[:, None]
        i = np.searchsorted(self._keys, owner + 1j * tm, side="right") - 1
        lo = self.start[:, None]
        i = np.clip(i, lo, lo + np.maximum(self.size[:, None] - 2, 0))
        j = np.minimum(i + 1, len(self.times) - 1)
        t0, t1 = self.times[i], self.times[j]
        h = t1 - t0
        s = (tm - t0) / h
        s2 = s * s
        s3 = s2 * s
        cubic = ((2.0 * s3 - 3.0 * s2 + 1.0) * self.values[i]
                 + (s3 - 2.0 * s2 + s) * h * self.out_slopes[i]
                 + (-2.0 * s3 + 3.0 * s2) * self.values[j]
                 + (s3 - s2) * h * self.in_slopes[j])
        return np.where(self.step[i] & (tm < t1), self.values[i], cubic)
