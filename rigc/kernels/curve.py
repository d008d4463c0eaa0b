"""Keyframe animation curves, Maya-like, keyed in frames.

`build_curve` turns user keys into a prepared `Curve` (per-key slopes resolved
once); `evaluate_curve` is a vectorised lookup over any number of frames.

Conventions:
- Time unit is the frame; fractional frames are valid.
- Slopes are value per frame. Segment i -> i+1 is a cubic Hermite using key
  i's out-slope and key i+1's in-slope, unless key i is 'step' (then it holds
  values[i] on [times[i], times[i+1]) and reaches values[i+1] at times[i+1]).
- A key's tangent type sets both its in- and out-slope:
  linear  in = secant of the left segment, out = secant of the right one
          (an end key uses its one segment for both);
  flat    0;
  step    0 (the step itself lives in `Curve.step`);
  spline  non-uniform Catmull-Rom (v[i+1]-v[i-1])/(t[i+1]-t[i-1]); end keys
          use the one-sided secant;
  auto    never overshoots: 0 at a local extremum or next to an equal
          neighbour, else the Fritsch-Carlson weighted harmonic mean of the
          two secants (as in PCHIP), which keeps every segment monotone; end
          keys are flat, as Maya's auto tangents.
- Cyclic tangents (opt-in, `cyclic=True`, needs cycle or cycleOffset
  infinity on a side): the first and last keys are one loop key, so both get
  the slope their rule gives with the neighbours across the loop: the
  secant on their left is the last segment's, (v[-1]-v[-2])/(t[-1]-t[-2]),
  and on their right the first segment's, (v[1]-v[0])/(t[1]-t[0]). That is
  the curve continued by its infinity (cycleOffset's offset cancels in a
  secant; a cycle whose end values differ jumps anyway), so the in-slope at
  the last key equals the out-slope at the first and the loop point is C1.
  linear then takes these secants as in/out, spline their time-weighted
  mean (Catmull-Rom across the loop), auto their Fritsch-Carlson mean.
- Infinity (outside [times[0], times[-1]]): constant holds the end value;
  linear continues with the end key's outer slope (first key's in-slope,
  last key's out-slope); cycle repeats the keyed range (period
  P = times[-1] - times[0]); cycleOffset also adds (values[-1] - values[0])
  per cycle; oscillate ping-pongs (mirrors at each end, period 2P).
- Degenerate: a single key is a constant curve whatever the tangents and
  infinities (P = 0 cannot cycle). Key indices in messages are 0-based.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rigc.errors import EvalError, SpecError

TANGENTS = ("linear", "step", "flat", "spline", "auto")
INFINITIES = ("constant", "linear", "cycle", "cycleOffset", "oscillate")

_LOOPING = ("cycle", "cycleOffset")  # infinities under which the ends meet
_ARRAY_FIELDS = ("times", "values", "in_slopes", "out_slopes", "step")


@dataclass(frozen=True, eq=False)
class Curve:
    """Prepared curve: all fields numpy arrays or str so it serialises to npz/JSON trivially.

    eq=False: numpy fields make field-wise == ambiguous; compare arrays explicitly.
    """

    times: np.ndarray  # (K,) float64, strictly increasing
    values: np.ndarray  # (K,) float64
    in_slopes: np.ndarray  # (K,) float64, value per frame
    out_slopes: np.ndarray  # (K,) float64
    step: np.ndarray  # (K,) bool: segment starting at key i holds value i
    pre_infinity: str
    post_infinity: str


def build_curve(
    times: Sequence[float] | np.ndarray,
    values: Sequence[float] | np.ndarray,
    tangents: str | Sequence[str],
    pre_infinity: str = "constant",
    post_infinity: str = "constant",
    cyclic: bool = False,
) -> Curve:
    """Validate keys and resolve every key's slopes; raises SpecError on bad input.

    `cyclic` computes the end keys' slopes across the loop (module docstring).
    """
    t = _float_keys(times, "key times")
    v = _float_keys(values, "key values")
    if t.shape != v.shape:
        raise SpecError(f"curve has {t.size} key times but {v.size} key values")
    _check_times(t)
    _check_finite(v, "key value")
    kinds = _tangent_kinds(tangents, t.size)
    _check_infinity(pre_infinity, "pre")
    _check_infinity(post_infinity, "post")
    if cyclic and not {pre_infinity, post_infinity} & set(_LOOPING):
        raise SpecError("cyclic tangents need cycle or cycleOffset infinity "
                        f"(this curve has {pre_infinity} before and {post_infinity} after)")
    in_s, out_s = _slopes(t, v, kinds, cyclic)
    step = kinds == TANGENTS.index("step")
    return _freeze(t, v, in_s, out_s, step, pre_infinity, post_infinity)


def with_slopes(curve: Curve, keys, in_slopes, out_slopes) -> Curve:
    """`curve` with the given in- and out-slopes (value per frame) at the key indices `keys`
    in place of the ones its tangent rules gave: keys whose tangents a file states, e.g. a
    glTF CUBICSPLINE sampler's (its tangents per second divided by the fps). The segment
    from key i is then the cubic Hermite of values[i], out_slopes[i], values[i+1] and
    in_slopes[i+1], as before; such keys are not steps. Raises SpecError for a
    non-finite slope."""
    keys = np.asarray(keys, dtype=np.int64)
    in_given = _float_keys(in_slopes, "in-slopes") if keys.size else np.zeros(0)
    out_given = _float_keys(out_slopes, "out-slopes") if keys.size else np.zeros(0)
    if in_given.shape != keys.shape or out_given.shape != keys.shape:
        raise SpecError(f"{keys.size} keys with slopes but {in_given.size} in-slopes and "
                        f"{out_given.size} out-slopes")
    _check_finite(in_given, "in-slope")
    _check_finite(out_given, "out-slope")
    in_s, out_s, step = (np.array(a) for a in (curve.in_slopes, curve.out_slopes, curve.step))
    in_s[keys], out_s[keys], step[keys] = in_given, out_given, False
    return _freeze(curve.times, curve.values, in_s, out_s, step, curve.pre_infinity,
                   curve.post_infinity)


def evaluate_curve(curve: Curve, frames: np.ndarray) -> np.ndarray:
    """Curve value at each frame: (F,) -> (F,) float64 (any shape is kept).

    Raises EvalError for non-finite frames or a non-finite result (e.g. linear
    infinity pushed to overflow).
    """
    f = np.asarray(frames, dtype=np.float64)
    if not np.all(np.isfinite(f)):
        raise EvalError("curve evaluated at a non-finite frame")
    t, v = curve.times, curve.values
    if t.size == 1:
        return np.full(f.shape, v[0])
    tm = f.copy()
    offset = np.zeros_like(f)
    with np.errstate(over="ignore", invalid="ignore"):  # checked below
        for mask, mode, slope, edge in (
            (f < t[0], curve.pre_infinity, curve.in_slopes[0], t[0]),
            (f > t[-1], curve.post_infinity, curve.out_slopes[-1], t[-1]),
        ):
            if np.any(mask):
                tm[mask], offset[mask] = _wrap(f[mask], mode, slope, edge, t, v)
        out = _interpolate(curve, tm) + offset
    if not np.all(np.isfinite(out)):
        raise EvalError("curve value overflowed to a non-finite number")
    return out


def curve_to_arrays(curve: Curve) -> dict[str, np.ndarray]:
    """Plain arrays for the compiled-program artefact; infinities as 0-d unicode arrays."""
    d = {name: np.array(getattr(curve, name)) for name in _ARRAY_FIELDS}
    d["pre_infinity"] = np.array(curve.pre_infinity)
    d["post_infinity"] = np.array(curve.post_infinity)
    return d


def curve_from_arrays(d: Mapping[str, np.ndarray]) -> Curve:
    """Inverse of `curve_to_arrays` (accepts an NpzFile); re-validates, raises SpecError."""
    missing = [k for k in (*_ARRAY_FIELDS, "pre_infinity", "post_infinity") if k not in d]
    if missing:
        raise SpecError(f"curve data is missing {', '.join(missing)}")
    t = _float_keys(d["times"], "key times")
    v, in_s, out_s = (_float_keys(d[k], k) for k in ("values", "in_slopes", "out_slopes"))
    step = np.asarray(d["step"])
    if any(a.shape != t.shape for a in (v, in_s, out_s, step)):
        raise SpecError("curve data arrays have mismatched lengths")
    if step.dtype != np.bool_:
        raise SpecError("curve data 'step' must be a bool array")
    _check_times(t)
    for a, what in ((v, "key value"), (in_s, "in-slope"), (out_s, "out-slope")):
        _check_finite(a, what)
    pre, post = str(d["pre_infinity"]), str(d["post_infinity"])
    _check_infinity(pre, "pre")
    _check_infinity(post, "post")
    return _freeze(t, v, in_s, out_s, step, pre, post)


def _freeze(t, v, in_s, out_s, step, pre: str, post: str) -> Curve:
    """Build a Curve from private read-only copies, so frozen means frozen."""
    arrays = []
    for a in (t, v, in_s, out_s, step):
        a = np.array(a)
        a.setflags(write=False)
        arrays.append(a)
    return Curve(*arrays, pre_infinity=pre, post_infinity=post)


def _float_keys(x, what: str) -> np.ndarray:
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):
        raise SpecError(f"{what} must be a flat list of numbers") from None
    if a.dtype.kind not in "iuf":
        raise SpecError(f"{what} must be numbers")
    a = a.astype(np.float64)
    if a.ndim != 1 or a.size == 0:
        raise SpecError(f"{what} must be a non-empty flat list of numbers")
    return a


def _check_finite(a: np.ndarray, what: str) -> None:
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise SpecError(f"{what}s must be finite (key {bad[0]} is {a[bad[0]]})")


def _check_times(t: np.ndarray) -> None:
    _check_finite(t, "key time")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = bad[0] + 1
        raise SpecError(
            f"key times must be strictly increasing "
            f"(key {i} at frame {t[i]:g} after frame {t[i - 1]:g})"
        )


def _check_infinity(mode: object, side: str) -> None:
    if not isinstance(mode, str) or mode not in INFINITIES:
        raise SpecError(
            f"unknown {side}-infinity {mode!r}; expected one of {', '.join(INFINITIES)}"
        )


def _tangent_kinds(tangents: str | Sequence[str], k: int) -> np.ndarray:
    """Index into TANGENTS per key (one rule for all keys: checked once, not per key)."""
    if isinstance(tangents, str):
        if tangents not in TANGENTS:
            raise SpecError(f"unknown tangent type {tangents!r}; expected one of "
                            f"{', '.join(TANGENTS)}")
        return np.full(k, TANGENTS.index(tangents), dtype=np.int64)
    names = list(tangents)
    if len(names) != k:
        raise SpecError(f"curve has {k} keys but {len(names)} tangent types")
    for i, name in enumerate(names):
        if not isinstance(name, str) or name not in TANGENTS:
            raise SpecError(
                f"unknown tangent type {name!r} at key {i}; "
                f"expected one of {', '.join(TANGENTS)}"
            )
    return np.array([TANGENTS.index(n) for n in names], dtype=np.int64)


def _slopes(
    t: np.ndarray, v: np.ndarray, kinds: np.ndarray, cyclic: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(in_slopes, out_slopes) per key from its tangent type; (K,) each."""
    k = t.size
    if k == 1:
        return np.zeros(1), np.zeros(1)
    h = np.diff(t)
    with np.errstate(over="ignore", invalid="ignore"):
        d = np.diff(v) / h
        lin_in = np.concatenate([d[:1], d])
        lin_out = np.concatenate([d, d[-1:]])
        spline = lin_in.copy()
        spline[-1] = d[-1]
        spline[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])
        auto = np.zeros(k)
        auto[1:-1] = _fritsch_carlson(d[:-1], d[1:], h[:-1], h[1:])
        if cyclic:
            # The loop key: left secant/interval the last segment's, right the first's.
            dl, dr, hl, hr = d[-1:], d[:1], h[-1:], h[:1]
            lin_in[[0, -1]] = dl[0]
            lin_out[[0, -1]] = dr[0]
            spline[[0, -1]] = ((hl * dl + hr * dr) / (hl + hr))[0]
            auto[[0, -1]] = _fritsch_carlson(dl, dr, hl, hr)[0]
    zero = np.zeros(k)
    # Order follows TANGENTS: linear, step, flat, spline, auto.
    in_s = np.choose(kinds, [lin_in, zero, zero, spline, auto])
    out_s = np.choose(kinds, [lin_out, zero, zero, spline, auto])
    if not (np.all(np.isfinite(in_s)) and np.all(np.isfinite(out_s))):
        raise SpecError("key values are too large for their spacing: curve slopes overflow")
    return in_s, out_s


def _fritsch_carlson(
    d0: np.ndarray, d1: np.ndarray, h0: np.ndarray, h1: np.ndarray
) -> np.ndarray:
    """Interior PCHIP slope: 0 at extrema/plateaus, else a weighted harmonic mean.

    The mean is < 3x either secant, inside Fritsch-Carlson's monotone region.
    """
    w0 = 2.0 * h1 + h0
    w1 = h1 + 2.0 * h0
    same = (d0 * d1) > 0
    safe0 = np.where(same, d0, 1.0)
    safe1 = np.where(same, d1, 1.0)
    return np.where(same, (w0 + w1) / (w0 / safe0 + w1 / safe1), 0.0)


def _wrap(
    f: np.ndarray, mode: str, slope: float, edge: float, t: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Map out-of-range frames to (time inside the keyed range, value offset)."""
    if mode == "constant":
        return np.full_like(f, edge), np.zeros_like(f)
    if mode == "linear":
        return np.full_like(f, edge), slope * (f - edge)
    period = t[-1] - t[0]
    n = np.floor((f - t[0]) / period)
    local = (f - t[0]) - n * period
    offset = np.zeros_like(f)
    if mode == "oscillate":
        odd = np.mod(n, 2.0) == 1.0
        local = np.where(odd, period - local, local)
    elif mode == "cycleOffset":
        offset = n * (v[-1] - v[0])
    return t[0] + np.clip(local, 0.0, period), offset


def _interpolate(curve: Curve, tm: np.ndarray) -> np.ndarray:
    """Piecewise Hermite / step value at times within [times[0], times[-1]]."""
    t, v = curve.times, curve.values
    i = np.clip(np.searchsorted(t, tm, side="right") - 1, 0, t.size - 2)
    t0, t1 = t[i], t[i + 1]
    h = t1 - t0
    s = (tm - t0) / h
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    cubic = (
        h00 * v[i]
        + h10 * h * curve.out_slopes[i]
        + h01 * v[i + 1]
        + h11 * h * curve.in_slopes[i + 1]
    )
    return np.where(curve.step[i] & (tm < t1), v[i], cubic)
