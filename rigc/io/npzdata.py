"""Numeric arrays from a user's npz file (weights, deltas, maps): every failure located.

One reader for every per-vertex data file a spec references, so each gets
the same checks: the file exists and is an npz (not a bare .npy, not a
damaged zip), holds the named arrays, and they are real numbers (no
complex, structured or object dtypes; pickles are never loaded).
"""

from __future__ import annotations

import tokenize
import zipfile
from pathlib import Path

import numpy as np
from numpy.lib import format as npy

from rigc.errors import Mark, SpecError
from rigc.regular_files import open_regular

MAX_NPZ_BYTES = 2 << 30  # the named arrays' uncompressed bytes, together
_HEADERS = {(1, 0): npy.read_array_header_1_0, (2, 0): npy.read_array_header_2_0,
            (3, 0): npy.read_array_header_2_0}  # 3.0 is 2.0 with UTF-8 field names


def read_npz(path: Path, shown: str, required: tuple[str, ...], mark: Mark,
             optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The named arrays as float64 (integer arrays keep an integer dtype).

    Bounded before anything is inflated: a regular file only; the members' declared
    uncompressed sizes (zipfile never inflates past them) at most MAX_NPZ_BYTES together;
    each array's header shape no larger than its member (a header claiming 10^12 values
    would otherwise be allocated first and found short after)."""
    want = ", ".join(f"'{k}'" for k in required)
    try:
        with open_regular(path) as fh:
            if fh.read(6) == npy.MAGIC_PREFIX:
                raise SpecError(f"'{shown}' is a single .npy array; rigc needs an npz holding "
                                f"{want}", mark)
            fh.seek(0)
            with zipfile.ZipFile(fh) as zf:
                members = {i.filename[:-4]: i for i in zf.infolist()
                           if i.filename.endswith(".npy")}
                missing = [k for k in required if k not in members]
                if missing:
                    raise SpecError(f"'{shown}' has no array '{missing[0]}' (it holds "
                                    f"{', '.join(members) or 'nothing'})", mark)
                keys = required + tuple(k for k in optional if k in members)
                total = sum(members[k].file_size for k in keys)
                if total > MAX_NPZ_BYTES:
                    raise SpecError(f"'{shown}': its arrays {', '.join(keys)} inflate to "
                                    f"{total} bytes; rigc reads at most {MAX_NPZ_BYTES} bytes "
                                    "of arrays from one file", mark)
                arrays = {k: _member(zf, members[k], shown, mark) for k in keys}
    except FileNotFoundError:
        raise SpecError(f"file '{shown}' not found", mark) from None
    except IsADirectoryError:
        raise SpecError(f"'{shown}' is a folder, not an npz file", mark) from None
    except MemoryError:
        raise SpecError(f"'{shown}' holds arrays too large to load into memory", mark) from None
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


# what np.load raises for a file it cannot read whole: damaged (zipfile's CRC check), cut,
# foreign, or with a header numpy did not write (its parser's SyntaxError, TokenError)
UNREADABLE = (OSError, ValueError, KeyError, EOFError, MemoryError, zipfile.BadZipFile,
              SyntaxError, TypeError, RecursionError, tokenize.TokenError)


def read_own_npz(path: Path, names: list[str] | None = None) -> dict[str, np.ndarray] | None:
    """All arrays (or `names`) of an npz rigc wrote itself, a cache it can remake (a bake
    part, a simulation checkpoint, a golden), or None when it cannot be read whole, so the
    caller recomputes it or says so: bit rot or a foreign file there is never a traceback.
    Pickles are never loaded; zipfile checks each member's CRC-32 as it is read."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {n: npz[n] for n in (npz.files if names is None else names)}
    except UNREADABLE:
        return None


def read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    """One .npy member of an open zip, its header checked before anything is allocated:
    a known format version, no Python objects, and a shape whose bytes fit in the member
    (a header claiming 10^12 values would otherwise be allocated first and found short
    after). The array is read straight into its own buffer. ValueError says what is wrong.
    Used for user data files (read_npz), whose members may be compressed; compiled programs,
    always stored, are read from their bytes (rigc.evaluate.artefact)."""
    key = info.filename.removesuffix(".npy")
    with zf.open(info) as member:
        shape, fortran, dtype = npy_header(member, key)
        count = int(np.prod(shape, dtype=object))
        claimed, room = count * dtype.itemsize, info.file_size - member.tell()
        if claimed > room:
            raise ValueError(f"array '{key}' claims shape {tuple(shape)} ({claimed} bytes) but "
                             f"its file member holds {room} bytes")
        array = np.empty(count, dtype=dtype)  # writable, as np.load gives it
        if claimed and member.readinto(memoryview(array).cast("B")) != claimed:
            raise ValueError(f"array '{key}' is truncated")
    return array.reshape(shape[::-1]).T if fortran else array.reshape(shape)


def npy_header(stream, key: str) -> tuple[tuple[int, ...], bool, np.dtype]:
    """The .npy header at `stream`'s position, magic string included: (shape, Fortran
    order, dtype), checked to be a known format version with no Python objects. numpy's
    parser (literal_eval, size-limited) raises SyntaxError or TokenError as well as
    ValueError for a damaged or hostile header; every failure here is a ValueError naming
    array `key`."""
    version = npy.read_magic(stream)
    if version not in _HEADERS:
        raise ValueError(f"array '{key}' has an unknown .npy format version {version}")
    try:
        shape, fortran, dtype = _HEADERS[version](stream)
    except (SyntaxError, TypeError, RecursionError, tokenize.TokenError) as exc:
        raise ValueError(f"array '{key}': its .npy header is unreadable ({exc})") from None
    if dtype.hasobject:
        raise ValueError(f"array '{key}' holds Python objects (rigc never loads pickles)")
    return shape, fortran, dtype


def _member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, shown: str, mark: Mark) -> np.ndarray:
    try:
        return read_member(zf, info)
    except ValueError as exc:
        raise SpecError(f"'{shown}': {exc}", mark) from None
