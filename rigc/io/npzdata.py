"""Numeric arrays from a user's npz file (weights, deltas, maps): every failure located.

One reader for every per-vertex data file a spec references, so each gets
the same checks: the file exists and is an npz (not a bare .npy, not a
damaged zip), holds the named arrays, and they are real numbers (no
complex, structured or object dtypes; pickles are never loaded).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError


def read_npz(path: Path, shown: str, required: tuple[str, ...], mark: Mark,
             optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The named arrays as float64 (integer arrays keep an integer dtype)."""
    want = ", ".join(f"'{k}'" for k in required)
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise SpecError(f"'{shown}' is a single .npy array; rigc needs an npz holding "
                                f"{want}", mark)
            missing = [k for k in required if k not in data.files]
            if missing:
                raise SpecError(f"'{shown}' has no array '{missing[0]}' (it holds "
                                f"{', '.join(data.files) or 'nothing'})", mark)
            arrays = {k: data[k] for k in required + tuple(k for k in optional
                                                            if k in data.files)}
    except FileNotFoundError:
        raise SpecError(f"file '{shown}' not found", mark) from None
    except IsADirectoryError:
        raise SpecError(f"'{shown}' is a folder, not an npz file", mark) from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, TypeError) as exc:
        raise SpecError(f"'{shown}' is not a readable npz file ({exc})", mark) from None
    out = {}
    for key, value in arrays.items():
        if value.dtype.kind in "iu":
            out[key] = value.astype(np.int64)
        elif value.dtype.kind in "fb":
            out[key] = value.astype(np.float64)
        else:
            raise SpecError(f"'{shown}': array '{key}' has dtype {value.dtype}; it must hold "
                            "real numbers", mark)
    return out
