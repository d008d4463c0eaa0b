"""Atomic file writes: every file rigc writes goes through here.

A reader (or a crash) must never see a half-written mesh, cache or program.
Data goes to a temporary file in the target's own folder (so the final
`os.replace` is a same-filesystem rename, atomic on POSIX and Windows), is
flushed and fsync'ed, and only then renamed over the target. On any
exception the temporary file is removed and the previous file is untouched.

`durable=False` skips the fsyncs (still atomic against a killed process, not
against a power cut) for files that are caches validated when read back: a
bake's parts and journal. Every deliverable is durable.
"""

from __future__ import annotations

import os
import stat
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any

import numpy as np

# Fixed member timestamp so that equal arrays give byte-identical .npz files.
_NPZ_DATE = (1980, 1, 1, 0, 0, 0)
_MODES = {"wb": None, "w": "utf-8", "wt": "utf-8"}


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once at import: os.umask can only be read by setting it, which is not
# thread-safe to do on every write.
_UMASK = _current_umask()


def _final_mode(path: Path) -> int:
    """Permissions for the new file: the old file's, else what open() would give.

    NamedTemporaryFile creates files 0600; without this every rewritten file
    would silently become private.
    """
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        return 0o666 & ~_UMASK


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable; not every platform can open a folder."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        with suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb",
                 durable: bool = True) -> Iterator[IO[Any]]:
    """Yield a file object whose contents replace `path` only if the block succeeds.

    `mode` is "wb" (bytes) or "w"/"wt" (UTF-8 text, platform newlines).
    Parent folders are created. The temporary file is `.NAME.XXXX.tmp` next
    to the target.
    """
    if mode not in _MODES:
        raise ValueError(f"atomic_write mode must be one of {sorted(_MODES)}, got {mode!r}")
    target = Path(path)
    with _naming(target, None):
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = tempfile.NamedTemporaryFile(
            mode=mode,
            encoding=_MODES[mode],
            delete=False,
            dir=target.parent,
            prefix="." + target.name + ".",
            suffix=".tmp",
        )
    try:
        with _naming(target, tmp.name):
            with tmp:
                yield tmp
                tmp.flush()
                if durable:
                    os.fsync(tmp.fileno())
            commit_file(tmp.name, target, durable)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(tmp.name)
        raise


@contextmanager
def _naming(target: Path, tmp: str | None) -> Iterator[None]:
    """An OSError while writing names the target, never the hidden temporary file: a full
    disk or a refused folder raises with the temporary's name or with no name at all.
    Errors about other files (`filename` set to something else) pass unchanged."""
    try:
        yield
    except OSError as exc:
        hidden = exc.filename is None or str(exc.filename) == tmp or (
            tmp is None and Path(exc.filename).name.startswith("." + target.name + "."))
        if exc.errno is None or not hidden:
            raise
        raise OSError(exc.errno, exc.strerror, str(target)) from None


def commit_file(done: str | os.PathLike[str], target: str | os.PathLike[str],
                durable: bool = True) -> None:
    """Rename a finished (already flushed) file over `target`, keeping target's mode."""
    target = Path(target)
    os.chmod(done, _final_mode(target))
    os.replace(done, target)
    if durable:
        _fsync_dir(target.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, durable: bool = True) -> None:
    """Atomically replace `path` with `data`."""
    with atomic_write(path, "wb", durable) as f:
        f.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str, durable: bool = True) -> None:
    """Atomically replace `path` with `text` as UTF-8, newlines written verbatim."""
    atomic_write_bytes(path, text.encode("utf-8"), durable)


def atomic_save_npz(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray],
                    durable: bool = True) -> None:
    """Atomically write an uncompressed .npz that `np.load` reads.

    Written member by member (what `np.savez` does internally) rather than
    through `np.savez(f, **arrays)`, so that any key works (`np.savez` would
    clash with a key named "file" or "allow_pickle"), object arrays are
    refused (no pickles in rigc's caches), and member timestamps are fixed:
    the same arrays always give the same bytes.
    """
    with atomic_write(path, "wb", durable) as f, \
            zipfile.ZipFile(f, mode="w", allowZip64=True) as zf:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_NPZ_DATE)
            with zf.open(info, mode="w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
