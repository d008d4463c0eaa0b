"""Numeric bounds shared by every layer (the spec's frame ranges, the CLI's --frame and
--frames, Program.evaluate, the spec's and --set's numbers), kept here so that no layer
imports upward to find them."""

from __future__ import annotations

import re

import numpy as np

from rigc.errors import Mark, SpecError

MAX_FRAMES = 1_000_000  # frames in one range, a frame's magnitude, a simulation's length
MAX_NUMBER = 1e12  # no rig needs more (1e12 cm is 1e7 km); far below where products overflow

_RANGE = re.compile(r"^\s*(-?\d+(?:\.\d*)?)\s*:\s*(-?\d+(?:\.\d*)?)\s*$")


def parse_frame_range(text: str) -> tuple[float, float]:
    """'A:B' (both ends included) -> (A, B); raises ValueError with a clear message."""
    m = _RANGE.match(str(text))
    if not m:
        raise ValueError(f"'{text}' is not a frame range 'A:B'")
    a, b = float(m.group(1)), float(m.group(2))
    if b < a:
        raise ValueError(f"frame range '{text}' ends before it starts")
    if not b - a < MAX_FRAMES:  # also catches ends too large to be finite
        raise ValueError(f"frame range '{text}' spans more than {MAX_FRAMES} frames")
    if max(abs(a), abs(b)) > MAX_FRAMES:
        raise ValueError(f"frame range '{text}' goes beyond frame ±{MAX_FRAMES}")
    return a, b


def whole_frames(first: float, last: float) -> np.ndarray:
    """(F,) float64: first, first + 1, ... up to last, both ends included."""
    return np.arange(first, last + 1e-9, 1.0)


def frames_option(text: str | None, default: tuple[float, float]) -> np.ndarray:
    """`--frames A:B` as whole_frames, or those of `default` (the spec's range) when not
    given; a bad range is a SpecError at --frames."""
    if text is None:
        return whole_frames(*default)
    try:
        return whole_frames(*parse_frame_range(text))
    except ValueError as exc:
        raise SpecError(str(exc), Mark("--frames")) from None
