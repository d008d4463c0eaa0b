"""Opening a user's input file without blocking and reading it without running away.

Every file rigc reads on a user's behalf (a spec, an include, a mesh, a sculpt, weights,
an animation, a glTF and its buffers) must be a regular file: a FIFO would block the open
or the read forever, and a device such as /dev/zero reports size 0 and never ends. The
file is opened with O_NONBLOCK (so opening a FIFO with no writer returns at once) and its
type is checked with fstat on the open descriptor (no window between the check and the
open). Reads stop one byte past their limit.

The errors are OSErrors whose str() is a plain sentence, so each reader's existing
"cannot read 'x': ..." handling names the file the way the user wrote it.
"""

from __future__ import annotations

import errno
import os
import stat
from typing import BinaryIO

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


class InputFileError(OSError):
    """A file rigc refuses to read: not a regular file, or larger than its limit."""

    def __init__(self, message: str, filename: str):
        super().__init__(errno.EINVAL, message, filename)

    def __str__(self) -> str:
        return self.strerror


def open_regular(path: str | os.PathLike[str]) -> BinaryIO:
    """`path` opened for binary reading, if it is a regular file.

    Raises FileNotFoundError, IsADirectoryError (callers already word those), or
    InputFileError for a FIFO, device or socket."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    fd = os.open(path, flags)
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
            raise InputFileError(f"it is {kind}, not a regular file; rigc reads only regular "
                                 "files", str(path))
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | os.PathLike[str], limit: int, what: str = "file") -> bytes:
    """All of a regular file's bytes, at most `limit` of them (InputFileError beyond).

    The read is sized by fstat, not by `limit`: read(n) allocates n bytes up front, so
    reading a small file with a limit of gigabytes would itself exhaust a capped memory."""
    with open_regular(path) as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > limit:
            raise InputFileError(f"it is {size} bytes, more than the {limit} allowed for a "
                                 f"{what}", str(path))
        data = fh.read(size + 1)  # one more: a file that grew meanwhile is read on
        while len(data) <= limit and (block := fh.read(min(1 << 20, limit + 1 - len(data)))):
            data += block
    if len(data) > limit:
        raise InputFileError(f"it holds more than {limit} bytes, the limit for a {what}",
                             str(path))
    return data


def check_regular(path: str | os.PathLike[str]) -> None:
    """Raise as open_regular would, for a reader that opens `path` itself (np.load)."""
    with open_regular(path):
        pass
