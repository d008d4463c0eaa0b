"""Animation curve files (`<stem>.anim.npz`): the keys of many curves beside a spec.

A spec's inline `keys: [[frame, value], ...]` is readable, but a long imported clip
(10,000 frames on 200 joints is 6,000,000 keys) would make the YAML larger than rigc
reads. The keys then live in an npz that an `animation:` entry names:

    animation:
      hip.rotateX: {file: walk.anim.npz, curve: hip.rotateX, tangents: linear}

Format: one array per curve, named by the curve, of shape (K, 2) float64, the
columns being a key's frame and value: exactly the inline `keys` list as an array,
so the same numbers reach `build_curve` and the bake is bit-identical to the inline
form. The curve's rules (tangents, infinity) stay readable in the spec entry. A (K, 4)
array adds each key's in and out slope (value per frame), as an inline key
`[frame, value, inSlope, outSlope]` does (an imported glTF CUBICSPLINE channel).

A quaternion rotation curve (a node with `rotateInterpolation: quaternion`) is an
array whose rows are [frame, x, y, z, w] (K, 5), [frame, rx, ry, rz] in degrees
(K, 4), or for cubicSpline [frame, x, y, z, w, in-tangent (4), out-tangent (4)]
(K, 13), named by a `quaternionCurve:` entry:

    animation:
      hip.rotate: {file: walk.anim.npz, quaternionCurve: hip.rotate}
Read through rigc.io.npzdata, so the file obeys the weights files' rules (a regular
file, bounded size, no pickles).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_save_npz
from rigc.io.npzdata import read_npz

SUFFIX = ".anim.npz"


def read_curves(path: Path, shown: str, wanted: Mapping[str, Mark],
                file_mark: Mark, widths: Mapping[str, tuple[int, ...]] | None = None
                ) -> dict[str, np.ndarray]:
    """{curve name: (K, W) float64 keys} for every name in `wanted`, read in one pass.

    `wanted` maps each curve name to the mark of the spec entry that names it, so a
    missing curve or a bad shape is reported at that entry; `file_mark` locates
    errors about the file itself (missing, not an npz, too large). `widths` gives the
    row widths W a curve may have (quaternion curves: (5, 4, 13)); otherwise W is 2."""
    widths = widths or {}
    arrays = read_npz(path, shown, (), file_mark, optional=tuple(wanted))
    out = {}
    for name, mark in wanted.items():
        keys = arrays.get(name)
        if keys is None:
            raise SpecError(f"curve file '{shown}' has no curve '{name}' (its curves are "
                            "the npz's array names)", mark)
        allowed = widths.get(name, (2,))
        if keys.ndim != 2 or keys.shape[1] not in allowed or keys.shape[0] < 1:
            what = ("(keys, 2): each row a key's frame and value (or (keys, 4) with its in "
                    "and out slope)" if 2 in allowed else
                    "(keys, 5) [frame, x, y, z, w], (keys, 4) [frame, rx, ry, rz] or for "
                    "cubicSpline (keys, 13)")
            raise SpecError(f"curve '{name}' in '{shown}' has shape {keys.shape}; a curve is "
                            f"{what}", mark)
        out[name] = keys.astype(np.float64, copy=False)
    return out


def save_curves(path: str | Path, curves: Mapping[str, np.ndarray]) -> None:
    """Write {curve name: (K, W) keys} atomically as a curve file (float64): W is 2 for a
    scalar curve, 4, 5 or 13 for a quaternion rotation curve."""
    arrays = {name: np.asarray(keys, dtype=np.float64) for name, keys in curves.items()}
    bad = [name for name, keys in arrays.items()
           if keys.ndim != 2 or keys.shape[1] not in (2, 4, 5, 13)]
    if bad:
        raise ValueError(f"curve '{bad[0]}' has shape {arrays[bad[0]].shape}, not (K, 2) "
                         "or a quaternion curve's (K, 4), (K, 5) or (K, 13)")
    atomic_save_npz(path, arrays)
