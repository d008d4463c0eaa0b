"""Where rigc's on-disk caches live, and the fingerprint of rigc's own code.

Caches (simulation state, compiled programs) sit under $RIGC_CACHE_DIR
(default ~/.cache/rigc), one folder per kind; RIGC_CACHE_DIR='' disables
them; rigc.cache_prune keeps them under a size cap. Cached results also key on `code_hash()`: an edited (e.g.
editable-installed) rigc keeps its version number, and must not read results
of the code before the edit.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path


def cache_base() -> Path | None:
    """The folder holding every kind of cache, or None when caching is disabled."""
    value = os.environ.get("RIGC_CACHE_DIR")
    if value == "":
        return None
    return Path(value) if value else Path.home() / ".cache" / "rigc"


def cache_root(kind: str) -> Path | None:
    """The folder for one kind of cache, or None when caching is disabled."""
    base = cache_base()
    return None if base is None else base / kind


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """A hash of rigc's own source files."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()
