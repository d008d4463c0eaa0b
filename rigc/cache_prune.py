"""A size cap on rigc's on-disk caches, kept by dropping the least recently used entries.

The caches (compiled programs, simulation checkpoints: rigc.cache_paths) share one cap,
RIGC_CACHE_MAX bytes (a number, optionally with K, M, G or T: powers of 1024), 2 GiB by
default. An entry is one item of a kind's folder: a simulation's folder, or a program's
`<key>.rigc` and `<key>.json` together. Its last use is its newest modification time;
using an entry touches it (`touch`), so entries in use stay and the ones not read for
longest go first. Half-written temporary files (`.NAME.XXXX.tmp`, rigc.io.atomic) are
neither counted nor removed: a writer is still working on them.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from rigc.cache_paths import cache_base
from rigc.errors import Mark, SpecError

DEFAULT_CACHE_MAX = 2 << 30
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([kmgt]?)(?:i?b)?\s*$", re.IGNORECASE)
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def cache_max() -> int:
    """The cap in bytes: RIGC_CACHE_MAX, e.g. '500M', '2G', '1048576'; else 2 GiB."""
    value = os.environ.get("RIGC_CACHE_MAX")
    if value is None or value.strip() == "":
        return DEFAULT_CACHE_MAX
    m = _SIZE.match(value)
    if not m:
        raise SpecError(f"RIGC_CACHE_MAX='{value}' is not a size: give bytes, or a number "
                        "with K, M, G or T (e.g. 500M, 2G)", Mark("RIGC_CACHE_MAX"))
    return int(float(m.group(1)) * _UNITS[m.group(2).lower()])


def touch(*paths: Path) -> None:
    """Mark entries as just used (best effort: a read-only cache still works)."""
    for path in paths:
        try:
            os.utime(path)
        except OSError:
            pass


def prune(keep: Path | None = None) -> bool:
    """Remove least recently used entries until every cache together fits the cap.

    `keep` (an entry's path, e.g. the program just stored or the simulation being
    extended) goes last, only if it alone exceeds the cap. Returns whether it stayed."""
    base = cache_base()
    if base is None or not base.is_dir():
        return True
    limit = cache_max()
    entries = _entries(base)
    total = sum(size for _, size, _ in entries)
    key = _entry_key(keep) if keep is not None else None
    mine = [e for e in entries if e[2][0] == key]
    for _, size, (_, paths) in sorted((e for e in entries if e[2][0] != key),
                                      key=lambda e: e[0]):
        if total <= limit:
            break
        for path in paths:
            _remove(path)
        total -= size
    if total <= limit or not mine:
        return True
    for path in mine[0][2][1]:
        _remove(path)
    return False


def _entry_key(path: Path) -> tuple[str, str]:
    """(kind folder, entry name): a program's two files are one entry."""
    path = Path(path)
    return str(path.parent), path.name if path.is_dir() else path.name.split(".", 1)[0]


def _entries(base: Path) -> list[tuple[float, int, tuple[tuple[str, str], list[Path]]]]:
    """(last use, bytes, (key, paths)) of every entry of every kind."""
    grouped: dict[tuple[str, str], list[Path]] = {}
    for kind in base.iterdir():
        if not kind.is_dir():
            continue
        for item in kind.iterdir():
            if item.name.startswith("."):  # a temporary file being written
                continue
            grouped.setdefault(_entry_key(item), []).append(item)
    out = []
    for key, paths in grouped.items():
        used, size = 0.0, 0
        for path in paths:
            try:
                used = max(used, path.stat().st_mtime)
                size += _size(path)
            except OSError:  # removed meanwhile by another process
                continue
        out.append((used, size, (key, paths)))
    return out


def _size(path: Path) -> int:
    if not path.is_dir():
        return path.stat().st_size
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            try:
                total += os.stat(os.path.join(root, name)).st_size
            except OSError:
                pass
    return total


def _remove(path: Path) -> None:
    try:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()
    except OSError:
        pass
