"""One bake at a time per output: a lock file in the bake's working folder.

Why: two bakes to the same OUT.npz would both write `OUT.npz.parts/bake.npz.tmp`
in place and rewrite one journal; the result would match neither. So the bake
that fills the output (the in-place stream, and the assembly of farm parts,
which is the same step) holds `OUT.npz.parts/lock` from planning until the
output is renamed into place and the folder removed. Farm jobs (`--part-of`)
write their own parts atomically and take no lock.

How: `fcntl.flock(LOCK_EX | LOCK_NB)` on the lock file, which holds the owner's
pid and host for the message a second bake prints. The kernel drops the lock
when its process ends however it ends (SIGKILL included), so a stale lock is
simply free: the next bake takes it over without guessing whether a pid is
alive or was reused. Locks are POSIX (fcntl); on NFS, Linux maps flock to
byte-range locks, which the server arbitrates.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from pathlib import Path

from rigc.errors import Mark, SpecError

LOCK = "lock"


class BakeLock:
    """`with BakeLock(folder, out):` holds `folder/lock` or raises a SpecError (exit 2)
    naming the pid that holds it. The folder is created if missing."""

    def __init__(self, folder: Path, out: Path):
        self.folder, self.out = Path(folder), Path(out)
        self.path = self.folder / LOCK
        self._fd = -1

    def __enter__(self) -> BakeLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        for _ in range(20):  # the holder may remove the folder between our steps: try again
            self.folder.mkdir(parents=True, exist_ok=True)
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except FileNotFoundError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise SpecError(f"another bake ({holder}) is writing this output; wait for it "
                                f"to finish or stop it (its lock: {self.path})",
                                Mark(str(self.out))) from None
            if _same_file(fd, self.path):  # not a lock file its last holder just removed
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
                self._fd = fd
                return
            os.close(fd)
        raise SpecError(f"could not take the lock {self.path}: it keeps disappearing",
                        Mark(str(self.out)))

    def release(self) -> None:
        """Drop the lock (closing the file does; the file itself goes with the folder)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _holder(fd: int) -> str:
    """What the lock file says about its holder; it writes that right after locking."""
    for _ in range(20):
        text = os.pread(fd, 200, 0).decode(errors="replace").strip()
        if text:
            return text
        time.sleep(0.01)
    return "pid unknown"


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except FileNotFoundError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)
