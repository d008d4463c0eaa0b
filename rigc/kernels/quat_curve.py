"""Quaternion rotation curves: one curve for a node's whole rotation, keyed in frames.

Why: independent Euler curves interpolate angles, which is not how glTF, USD or a
game engine interpolate a rotation (they slerp). A node with
`rotateInterpolation: quaternion` is animated by one `QuatCurve` instead, so an
imported clip is exact at any time, between keys included.

Conventions (those of the glTF 2.0 spec's animation sampling, times in frames):
- keys: times (K,) strictly increasing, quaternions (K, 4) (x, y, z, w), normalised
  when the curve is built (a zero quaternion is refused);
- "linear": slerp between neighbouring keys along the shortest arc (the math of
  rigc.kernels.rotation.quat_slerp, per segment);
- "step": key i's rotation on [times[i], times[i+1]); key i+1's at times[i+1];
- "cubicSpline": per segment the cubic Hermite of the components,
  p(s) = h00 q_i + h10 d b_i + h01 q_{i+1} + h11 d a_{i+1}  (d = segment length in
  frames, b the out-tangents, a the in-tangents, in quaternion components per
  frame), normalised after; no sign flip between keys, as glTF says;
- infinity (outside [times[0], times[-1]]): "constant" holds the end key, "cycle"
  repeats the keyed range with period times[-1] - times[0]; a single key is
  constant.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rigc.errors import EvalError, SpecError
from rigc.kernels.rotation import quat_normalize

INTERPOLATIONS = ("linear", "step", "cubicSpline")
QUAT_INFINITIES = ("constant", "cycle")
_ARRAY_FIELDS = ("times", "quats", "in_tangents", "out_tangents")
_TINY = 1e-12  # a key quaternion shorter than this has no direction
_SLERP_EPS = 1e-9  # keys closer than this (4D angle, radians) are nlerped, as quat_slerp does


@dataclass(frozen=True, eq=False)
class QuatCurve:
    """A prepared quaternion curve (plain arrays and strings, so it saves to npz/JSON)."""

    times: np.ndarray  # (K,) float64 frames, strictly increasing
    quats: np.ndarray  # (K, 4) float64 unit quaternions (x, y, z, w)
    in_tangents: np.ndarray  # (K, 4) float64 per frame (zeros unless cubicSpline)
    out_tangents: np.ndarray  # (K, 4) float64 per frame
    interpolation: str
    pre_infinity: str = "constant"
    post_infinity: str = "constant"


def build_quat_curve(times, quats, interpolation: str = "linear", in_tangents=None,
                     out_tangents=None, pre_infinity: str = "constant",
                     post_infinity: str = "constant") -> QuatCurve:
    """Validate keys (SpecError names the key, 0-based) and normalise the quaternions.

    times (K,), quats (K, 4); in/out tangents (K, 4) are required for cubicSpline and
    refused otherwise."""
    curve = _checked(times, quats, interpolation, in_tangents, out_tangents, pre_infinity,
                     post_infinity)
    return _freeze(curve.times, quat_normalize(curve.quats), curve.in_tangents,
                   curve.out_tangents, interpolation, pre_infinity, post_infinity)


def _checked(times, quats, interpolation, in_tangents, out_tangents, pre_infinity,
             post_infinity) -> QuatCurve:
    """The keys validated, as given (not normalised)."""
    t = np.asarray(times, dtype=np.float64)
    q = np.asarray(quats, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or q.shape != (t.size, 4):
        raise SpecError(f"a quaternion curve needs K key times and K quaternions (got times "
                        f"{t.shape} and quaternions {q.shape})")
    _finite(t, "key time")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = bad[0] + 1
        raise SpecError(f"key times must be strictly increasing (key {i} at frame {t[i]:g} "
                        f"after frame {t[i - 1]:g})")
    _finite(q, "key quaternion")
    short = np.flatnonzero(np.linalg.norm(q, axis=1) < _TINY)
    if short.size:
        raise SpecError(f"key {short[0]}'s quaternion is zero: it is no rotation")
    if interpolation not in INTERPOLATIONS:
        raise SpecError(f"unknown rotation interpolation {interpolation!r}; expected one of "
                        f"{', '.join(INTERPOLATIONS)}")
    for mode, side in ((pre_infinity, "pre"), (post_infinity, "post")):
        if mode not in QUAT_INFINITIES:
            raise SpecError(f"a quaternion curve's {side}-infinity is one of "
                            f"{', '.join(QUAT_INFINITIES)}, not {mode!r}")
    cubic = interpolation == "cubicSpline"
    if cubic != (in_tangents is not None and out_tangents is not None):
        raise SpecError("cubicSpline keys give [frame, [x, y, z, w], [in tangent], "
                        "[out tangent]]; linear and step keys give no tangents")
    zeros = np.zeros_like(q)
    a = zeros if not cubic else np.asarray(in_tangents, dtype=np.float64).reshape(q.shape)
    b = zeros if not cubic else np.asarray(out_tangents, dtype=np.float64).reshape(q.shape)
    _finite(a, "in-tangent")
    _finite(b, "out-tangent")
    return _freeze(t, q, a, b, interpolation, pre_infinity, post_infinity)


def evaluate_quat_curve(curve: QuatCurve, frames) -> np.ndarray:
    """(F,) frames -> (F, 4) unit quaternions; EvalError for a non-finite frame."""
    f = _finite_frames(frames)
    t, q = curve.times, curve.quats
    if t.size == 1:
        return np.repeat(q, f.size, axis=0)
    k, s = _segments_at(curve, f)
    if curve.interpolation == "step":
        return np.where((s >= 1.0)[:, None], q[k + 1], q[k])
    if curve.interpolation == "linear":
        return _slerp_rows(_slerp_table(q), k, s)
    d = t[k + 1] - t[k]
    s2, s3 = s * s, s * s * s
    h00, h10 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s
    h01, h11 = -2 * s3 + 3 * s2, s3 - s2
    p = (h00[:, None] * q[k] + (h10 * d)[:, None] * curve.out_tangents[k]
         + h01[:, None] * q[k + 1] + (h11 * d)[:, None] * curve.in_tangents[k + 1])
    return quat_normalize(p)


def _finite_frames(frames) -> np.ndarray:
    """Frames as a flat float64 array; EvalError for a non-finite one."""
    f = np.asarray(frames, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(f)):
        raise EvalError("curve evaluated at a non-finite frame")
    return f


def _segments_at(curve: QuatCurve, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's segment k (F,) (keys k, k+1) and fraction s (F,) in it, after the
    curve's infinities (a curve of at least two keys)."""
    t = curve.times
    first, last = t[0], t[-1]
    tm = f.copy()
    period = last - first
    for mask, mode in ((f < first, curve.pre_infinity), (f > last, curve.post_infinity)):
        if mode == "cycle":
            tm[mask] = first + np.mod(f[mask] - first, period)
    tm = np.clip(tm, first, last)
    k = np.clip(np.searchsorted(t, tm, side="right") - 1, 0, t.size - 2)
    return k, (tm - t[k]) / (t[k + 1] - t[k])


class SlerpTable(NamedTuple):
    """Per segment of slerp curves (S segments): start and sign-aligned end keys a, b
    (S, 4), the angle theta (S,), sin(theta) (1 where nlerped) and whether it is nlerped."""

    a: np.ndarray
    b: np.ndarray
    theta: np.ndarray
    sin_theta: np.ndarray
    close: np.ndarray


def _slerp_table(q: np.ndarray) -> SlerpTable:
    """The per-segment work of slerping keys q (K, 4), done once per segment instead of
    once per frame: rigc.kernels.rotation.quat_slerp's math (the next key sign-aligned, the
    angle as 2·atan2(|a-b|, |a+b|), nlerp below 1e-9 rad)."""
    a, b = q[:-1], q[1:]
    b = np.where(np.sum(a * b, axis=1, keepdims=True) < 0.0, -b, b)
    theta = 2.0 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
    close = theta < _SLERP_EPS
    return SlerpTable(a, b, theta, np.where(close, 1.0, np.sin(theta)), close)


def _slerp_rows(table: SlerpTable, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Slerp from key k to key k+1 of `table`'s segments at fraction s (k, s of any shape)
    -> (..., 4): every row by the same elementwise steps, so a row's bits do not depend on
    which others are evaluated with it."""
    th, sn, near = table.theta[k], table.sin_theta[k], table.close[k]
    wa = np.where(near, 1.0 - s, np.sin((1.0 - s) * th) / sn)
    wb = np.where(near, s, np.sin(s * th) / sn)
    return quat_normalize(wa[..., None] * table.a[k] + wb[..., None] * table.b[k])


class SlerpBank:
    """Linear (slerp) quaternion curves of at least two keys evaluated together: their
    segment tables concatenated once, then one gather and one set of elementwise steps
    over curves × frames instead of a dozen array operations per curve (an imported clip
    keys every joint: 100 curves of 440 keys cost 0.08 ms a frame one by one). The values
    are evaluate_quat_curve's bit for bit (tests/test_quaternion_curves.py)."""

    def __init__(self, curves: list[QuatCurve]):
        self.curves = curves
        tables = [_slerp_table(c.quats) for c in curves] or [_slerp_table(np.zeros((1, 4)))]
        self.offsets = np.cumsum([0] + [len(t.theta) for t in tables])[:-1]
        self.table = SlerpTable(*(np.concatenate(parts) for parts in zip(*tables)))

    def evaluate(self, frames) -> np.ndarray:
        """(F,) frames -> (N, F, 4) unit quaternions of the N curves."""
        f = _finite_frames(frames)
        k = np.empty((len(self.curves), f.size), dtype=np.int64)
        s = np.empty((len(self.curves), f.size))
        for n, (curve, offset) in enumerate(zip(self.curves, self.offsets)):
            segment, s[n] = _segments_at(curve, f)
            k[n] = segment + offset
        return _slerp_rows(self.table, k, s)


def quat_curve_to_arrays(curve: QuatCurve) -> dict[str, np.ndarray]:
    """Plain arrays for the compiled-program artefact (strings as 0-d unicode arrays)."""
    d = {name: np.array(getattr(curve, name)) for name in _ARRAY_FIELDS}
    for name in ("interpolation", "pre_infinity", "post_infinity"):
        d[name] = np.array(getattr(curve, name))
    return d


def quat_curve_from_arrays(d: Mapping[str, np.ndarray]) -> QuatCurve:
    """Inverse of quat_curve_to_arrays; re-validates (a damaged artefact is a SpecError),
    without normalising again, so a loaded program evaluates bit for bit as compiled."""
    missing = [k for k in (*_ARRAY_FIELDS, "interpolation", "pre_infinity", "post_infinity")
               if k not in d]
    if missing:
        raise SpecError(f"quaternion curve data is missing {', '.join(missing)}")
    interpolation = str(d["interpolation"])
    cubic = interpolation == "cubicSpline"
    return _checked(d["times"], d["quats"], interpolation,
                            d["in_tangents"] if cubic else None,
                            d["out_tangents"] if cubic else None,
                            str(d["pre_infinity"]), str(d["post_infinity"]))


def _finite(a: np.ndarray, what: str) -> None:
    bad = np.flatnonzero(~np.isfinite(a).reshape(len(a), -1).all(axis=1))
    if bad.size:
        raise SpecError(f"{what}s must be finite (key {bad[0]} is not)")


def _freeze(t, q, a, b, interpolation: str, pre: str, post: str) -> QuatCurve:
    """A QuatCurve of private read-only copies, so frozen means frozen."""
    arrays = []
    for x in (t, q, a, b):
        x = np.array(x, dtype=np.float64)
        x.setflags(write=False)
        arrays.append(x)
    return QuatCurve(*arrays, interpolation=interpolation, pre_infinity=pre,
                     post_infinity=post)
