"""An uncompressed (zip64, STORED) .npz written in place, chunk by chunk.

Why: a bake is gigabytes. Writing parts and then copying them into one npz
writes every byte twice and reads it once. Here the layout is fixed up
front — every member's shape is known, so each member's local header, npy
header and data region sit at known offsets — and each chunk of frames is
written once, with `os.pwrite`, at its place. Each member's CRC-32 is carried
from chunk to chunk (a member's chunks arrive in order), and the zip headers
are written last. The writer's progress is a small dict (`state()`): bytes
written and CRC so far per member, so an interrupted bake resumes where it
stopped with byte-identical results.

Readers: `np.load` and `zipfile` (which checks every CRC) read it like any
npz. Member timestamps are fixed (1980-01-01), so equal data gives equal bytes.
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:  # zlib-ng's SIMD CRC-32 is ~3x zlib's (0.1 vs 0.3 ms per 50k-vertex frame here)
    from zlib_ng.zlib_ng import crc32, crc32_combine
except ImportError:  # the same checksum, slower (zlib-ng is a dependency; a platform without it)
    from zlib import crc32

    from rigc.io.crc_combine import crc32_combine

_DOS_DATE = (0 << 9) | (1 << 5) | 1  # 1980-01-01
_DOS_TIME = 0
_VERSION = 45  # zip64
_FFFF32 = 0xFFFFFFFF


@dataclass(frozen=True)
class Member:
    """One array of the npz: `name` (without .npy), little-endian `dtype`, full `shape`."""

    name: str
    dtype: str
    shape: tuple[int, ...]

    @property
    def zip_name(self) -> bytes:
        return f"{self.name}.npy".encode()

    def npy_header(self) -> bytes:
        buf = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            buf, {"descr": self.dtype, "fortran_order": False, "shape": tuple(self.shape)})
        return buf.getvalue()

    @property
    def data_bytes(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) * np.dtype(self.dtype).itemsize


def _local_header(member: Member, crc: int, size: int) -> bytes:
    name = member.zip_name
    extra = struct.pack("<HHQQ", 0x0001, 16, size, size)
    return struct.pack("<IHHHHHIIIHH", 0x04034B50, _VERSION, 0, 0, _DOS_TIME, _DOS_DATE,
                       crc, _FFFF32, _FFFF32, len(name), len(extra)) + name + extra


def _central_entry(member: Member, crc: int, size: int, offset: int) -> bytes:
    name = member.zip_name
    extra = struct.pack("<HHQQQ", 0x0001, 24, size, size, offset)
    return struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, _VERSION, _VERSION, 0, 0, _DOS_TIME,
                       _DOS_DATE, crc, _FFFF32, _FFFF32, len(name), len(extra), 0, 0, 0, 0,
                       _FFFF32) + name + extra


class _OpenFile:
    """An npz file open by descriptor for positioned writes (`self.path`, `self._fd`): its
    OSErrors name the file, and it closes as a context manager."""

    path: Path
    _fd: int

    def _write_at(self, data: np.ndarray, at: int) -> None:
        """The bytes of C-contiguous `data` at offset `at` (pwrite may write less than
        asked: loop)."""
        view = memoryview(data).cast("B")
        with self._named():
            while view:
                n = os.pwrite(self._fd, view, at)
                view, at = view[n:], at + n

    @contextmanager
    def _named(self) -> Iterator[None]:
        """An OSError on the descriptor (e.g. a full disk) says which file."""
        try:
            yield
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(self.path)) from None

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class NpzStream(_OpenFile):
    """Fill `members` of a new npz at `path` (created, or reopened to resume).

    `write(name, array)` appends the next rows of a member (C-contiguous bytes of
    its dtype); `finish()` writes the headers and central directory once every
    member is complete. Nothing is renamed here: the caller owns atomicity.
    """

    def __init__(self, path: str | os.PathLike[str], members: list[Member],
                 state: dict | None = None):
        self.path = Path(path)
        self.members = {m.name: m for m in members}
        self._order = [m.name for m in members]
        # where each member's local header and data start; where the central directory starts
        self._offset, self._data, self.size = _layout(members)
        self.written = {n: 0 for n in self._order}
        self.crc = {n: crc32(self.members[n].npy_header()) for n in self._order}
        if state is not None:
            self.written.update(state["written"])
            self.crc.update(state["crc"])
        flags = os.O_RDWR | os.O_CREAT | (0 if state is not None else os.O_TRUNC)
        self._fd = os.open(self.path, flags, 0o644)

    def state(self) -> dict:
        """Progress to resume from: JSON-ready."""
        return {"written": dict(self.written), "crc": dict(self.crc), "size": self.size}

    def write(self, name: str, array: np.ndarray) -> None:
        m = self.members[name]
        data = np.ascontiguousarray(array, dtype=np.dtype(m.dtype))
        if self.written[name] + data.nbytes > m.data_bytes:
            raise ValueError(f"member {name!r}: more data than its shape {m.shape}")
        self._write_at(data, self._data[name] + self.written[name])
        self.crc[name] = crc32(data, self.crc[name])
        self.written[name] += data.nbytes

    def advance(self, name: str, nbytes: int, crc: int) -> None:
        """Count the next `nbytes` of member `name` as written by someone else (a farm
        worker, NpzRegions.write_rows) whose CRC-32 of those bytes alone is `crc`."""
        m = self.members[name]
        if self.written[name] + nbytes > m.data_bytes:
            raise ValueError(f"member {name!r}: more data than its shape {m.shape}")
        self.crc[name] = crc32_combine(self.crc[name], crc, nbytes)
        self.written[name] += nbytes

    def verify(self) -> bool:
        """Whether the bytes on disk match the CRCs of the `state` this writer resumed."""
        for n in self._order:
            crc, at, left = crc32(self.members[n].npy_header()), self._data[n], self.written[n]
            while left:
                block = os.pread(self._fd, min(left, 1 << 24), at)
                if not block:
                    return False
                crc = crc32(block, crc)
                at, left = at + len(block), left - len(block)
            if crc != self.crc[n]:
                return False
        return True

    def finish(self, durable: bool = True) -> None:
        """Headers, central directory, end records; fsync unless `durable` is False."""
        short = [n for n in self._order if self.written[n] != self.members[n].data_bytes]
        if short:
            raise ValueError(f"members not complete: {short}")
        central = b""
        for n in self._order:
            m = self.members[n]
            size = len(m.npy_header()) + m.data_bytes
            with self._named():
                os.pwrite(self._fd, _local_header(m, self.crc[n], size) + m.npy_header(),
                          self._offset[n])
            central += _central_entry(m, self.crc[n], size, self._offset[n])
        count = len(self._order)
        end64 = self.size + len(central)
        tail = (struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, _VERSION, _VERSION, 0, 0, count,
                            count, len(central), self.size)
                + struct.pack("<IIQI", 0x07064B50, 0, end64, 1)
                + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, min(count, 0xFFFF),
                              min(count, 0xFFFF), min(len(central), _FFFF32), _FFFF32, 0))
        with self._named():
            os.pwrite(self._fd, central + tail, self.size)
            os.ftruncate(self._fd, end64 + len(tail))
            if durable:
                os.fsync(self._fd)

def _layout(members: list[Member]) -> tuple[dict[str, int], dict[str, int], int]:
    """({member: local header offset}, {member: data offset}, central directory offset):
    fixed by the members' names, dtypes and shapes alone."""
    offset, data, at = {}, {}, 0
    for m in members:
        offset[m.name] = at
        at += len(_local_header(m, 0, 0)) + len(m.npy_header())
        data[m.name] = at
        at += m.data_bytes
    return offset, data, at


class NpzRegions(_OpenFile):
    """Rows of members written at their place in an NpzStream's file by another process
    (a farm worker): the file must exist (the coordinating NpzStream made it); nothing is
    truncated. Each write returns the CRC-32 of its bytes alone, which the coordinator
    folds into its stream in frame order (NpzStream.advance)."""

    def __init__(self, path: str | os.PathLike[str], members: list[Member]):
        self.path = Path(path)
        self.members = {m.name: m for m in members}
        _, self._data, _ = _layout(members)
        self._fd = os.open(self.path, os.O_RDWR)

    def write_rows(self, name: str, row: int, array: np.ndarray, crc: int = 0) -> int:
        """Write `array` as rows `row`, `row + len(array)`, ... of member `name`; returns
        crc32 of its bytes continued from `crc` (0: these bytes alone)."""
        m = self.members[name]
        data = np.ascontiguousarray(array, dtype=np.dtype(m.dtype))
        row_bytes = int(np.prod(m.shape[1:], dtype=np.int64)) * data.itemsize
        if row * row_bytes + data.nbytes > m.data_bytes:
            raise ValueError(f"member {name!r}: rows beyond its shape {m.shape}")
        self._write_at(data, self._data[name] + row * row_bytes)
        return crc32(data, crc)
