"""Compiled programs cached per spec, so `rigc pose spec.yaml` and `rigc bake` skip
validating and compiling a spec that has not changed.

An entry is `<root>/programs/<key>.rigc` plus `<key>.json`; the key hashes the
spec's absolute path and rigc's own source (an edited rigc never reads
programs compiled by the code before the edit). The JSON lists every file the
compile read — the spec, its includes, meshes, weights, sculpts, animation
layers — and the program's spec hash, which is the hash of exactly those
files' bytes: an entry is used only while they hash the same. The root is
$RIGC_CACHE_DIR (default ~/.cache/rigc); RIGC_CACHE_DIR='' disables caching.
A damaged or foreign entry is ignored and rewritten. The caches together stay under
RIGC_CACHE_MAX (rigc.cache_prune): a hit touches its entry, a store prunes the
least recently used.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from rigc.cache_paths import cache_root, code_hash
from rigc.cache_prune import prune, touch
from rigc.errors import RigcError
from rigc.evaluate.program import Program, spec_hash_of


def _entry(spec: Path) -> Path | None:
    root = cache_root("programs")
    if root is None:
        return None
    key = hashlib.sha256(json.dumps([str(spec.resolve()), code_hash()]).encode()).hexdigest()
    return root / key[:32]


def lookup(spec: str | Path) -> Program | None:
    """The cached program of `spec`, if every file it was compiled from is unchanged."""
    entry = _entry(Path(spec))
    if entry is None:
        return None
    try:
        meta = json.loads(entry.with_suffix(".json").read_text())
        if spec_hash_of(meta["sources"]) != meta["spec_hash"]:
            return None
        program = Program.load(entry.with_suffix(".rigc"))
    except (OSError, ValueError, KeyError, TypeError, RigcError):
        return None
    if program.spec_hash != meta["spec_hash"]:
        return None
    touch(entry.with_suffix(".rigc"), entry.with_suffix(".json"))  # recently used: kept
    return program


def store(spec: str | Path, program: Program) -> None:
    """Remember `program` as the compile of `spec` (best effort: a full disk only loses
    the cache)."""
    entry = _entry(Path(spec))
    if entry is None or not program.sources:
        return
    from rigc.io.atomic import atomic_write_text

    try:
        program.save(entry.with_suffix(".rigc"))
        atomic_write_text(entry.with_suffix(".json"), json.dumps(
            {"spec": str(Path(spec).resolve()), "sources": program.sources,
             "spec_hash": program.spec_hash}) + "\n", durable=False)
    except OSError:
        return
    prune(keep=entry.with_suffix(".rigc"))  # within RIGC_CACHE_MAX, this entry last
