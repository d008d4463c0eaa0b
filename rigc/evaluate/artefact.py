"""Reading a `.rigc` file safely: bounded reads, then a check of what was read.

Why: `rigc pose prog.rigc` must fail with exit 2 on a damaged, truncated,
foreign or hostile file (a zip bomb, an array header claiming a huge shape,
a FIFO), never hang, exhaust memory or crash later with exit 3.

Reading: only a regular file of at most MAX_BYTES; a zip whose members are
all stored uncompressed (`np.savez` never compresses, so memory
used is bounded by the file's size) and are `.npy` arrays whose header claims
no more bytes than the member holds, of a plain (non-object) dtype, whose
bytes match their CRC-32. Each member is read with positioned reads at its
local header rather than through zipfile's per-member file objects, and the
few distinct .npy headers of a program (its 700 members hold a dozen shapes)
are parsed once: a cached program loads in ~6 ms instead of ~23 (the farm
benchmark's 100-joint rig, 711 members, 8 MB), which every `rigc pose` and
`rigc bake` of an unchanged spec pays at start-up.

Checking (check_program): every op reads only slots written by an op before
it and its own arrays agree with its slots (Op.problems: transforms, fused
batches, skin clusters, blend shapes, mesh sources, attribute sources, twist
distributions; other kinds do not check theirs yet), every mesh, world matrix and attribute slot
is written by some op, mesh faces index their vertices, UVs have one row per
vertex, and the rig description is consistent with the ops
(rigc.evaluate.rig.Rig.problems).
"""

from __future__ import annotations

import io
import os
import stat
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
from numpy.lib import format as npy

from rigc.errors import Mark, SpecError
from rigc.io.npzdata import npy_header
from rigc.regular_files import open_regular

MAX_BYTES = 4 << 30  # the largest program rigc reads
# a zip member's local header: signature, 22 bytes rigc does not need, name and extra lengths
_LOCAL_HEADER = struct.Struct("<4s22xHH")
_LOCAL_SIGNATURE = b"PK\x03\x04"
_NPY_LENGTH_BYTES = {(1, 0): 2, (2, 0): 4, (3, 0): 4}  # .npy version: its header length's field


def read_arrays(path: str | Path, limit: int = MAX_BYTES) -> dict[str, np.ndarray]:
    """Every array of the npz at `path`, by member name without `.npy`."""
    where = Mark(str(path))

    def refuse(why: str) -> SpecError:
        return SpecError(f"'{path}' is not a compiled rigc program ({why})", where)

    try:
        info = os.stat(path)
    except OSError as exc:
        raise SpecError(f"cannot read '{path}': {exc.strerror or exc}", where) from None
    if not stat.S_ISREG(info.st_mode):
        raise refuse("not a regular file")
    if info.st_size > limit:
        raise refuse(f"{info.st_size} bytes, more than the {limit} a program may have")
    arrays: dict[str, np.ndarray] = {}
    try:
        with open_regular(path) as fh:  # no FIFO swapped in since the stat
            with zipfile.ZipFile(fh) as z:  # reads the central directory only
                members = z.infolist()
            if sum(m.file_size for m in members) > info.st_size:
                raise refuse("its members claim more bytes than the file holds")
            headers: dict[bytes, tuple] = {}
            for m in members:
                if m.compress_type != zipfile.ZIP_STORED or not m.filename.endswith(".npy"):
                    raise refuse(f"member '{m.filename}' is not a stored .npy array")
                try:
                    arrays[m.filename[:-4]] = _stored_array(fh.fileno(), info.st_size, m,
                                                            headers)
                except ValueError as exc:  # the header does not fit the member, or no array
                    raise refuse(str(exc)) from None
    except SpecError:
        raise
    except MemoryError:
        raise refuse("its arrays are too large to load into memory") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile,
            NotImplementedError) as exc:
        raise refuse(f"{type(exc).__name__}: {exc}") from None
    return arrays


def _stored_array(fd: int, size: int, member: zipfile.ZipInfo, headers: dict) -> np.ndarray:
    """The .npy array of STORED `member` of the zip open as `fd` (`size` bytes), read with
    positioned reads: its local header must be one and name the member, its .npy header
    (parsed once per distinct header, into `headers`) a known version with no Python
    objects, claiming no more bytes than the member holds, and its bytes must match their
    CRC-32. The array is read straight into a buffer of its own (aligned, writable, as
    np.load gives it). ValueError says what is wrong."""
    key = member.filename.removesuffix(".npy")
    at = member.header_offset
    local = os.pread(fd, _LOCAL_HEADER.size, at)
    if len(local) < _LOCAL_HEADER.size:
        raise ValueError(f"array '{key}': its zip entry lies outside the file")
    signature, name_bytes, extra_bytes = _LOCAL_HEADER.unpack(local)
    name_at = at + _LOCAL_HEADER.size
    start = name_at + name_bytes + extra_bytes
    end = start + member.compress_size
    encoding = "utf-8" if member.flag_bits & 0x800 else "cp437"
    if (signature != _LOCAL_SIGNATURE or end > size
            or os.pread(fd, name_bytes, name_at) != member.orig_filename.encode(encoding)):
        raise ValueError(f"array '{key}': its zip entry is damaged")
    prefix = os.pread(fd, min(12, end - start), start)
    version = tuple(prefix[6:8])
    if prefix[:6] != npy.MAGIC_PREFIX or len(prefix) < 10:
        raise ValueError(f"array '{key}' is not a .npy array")
    if version not in _NPY_LENGTH_BYTES:
        raise ValueError(f"array '{key}' has an unknown .npy format version {version}")
    length_bytes = _NPY_LENGTH_BYTES[version]
    header_end = start + 8 + length_bytes + int.from_bytes(prefix[8:8 + length_bytes], "little")
    if header_end > end:
        raise ValueError(f"array '{key}': its .npy header runs past its file member")
    raw = os.pread(fd, header_end - start, start)
    if raw not in headers:
        headers[raw] = npy_header(io.BytesIO(raw), key)
    shape, fortran, dtype = headers[raw]
    count = int(np.prod(shape, dtype=object))
    claimed = count * dtype.itemsize
    if header_end + claimed > end:
        raise ValueError(f"array '{key}' claims shape {tuple(shape)} ({claimed} bytes) but "
                         f"its file member holds {end - header_end} bytes")
    array = np.empty(count, dtype=dtype)
    body = memoryview(array).cast("B")
    done = 0
    while done < claimed:
        got = os.preadv(fd, [body[done:]], header_end + done)
        if got == 0:
            raise ValueError(f"array '{key}' is truncated")
        done += got
    crc = zlib.crc32(body, zlib.crc32(raw))
    crc = zlib.crc32(os.pread(fd, end - header_end - claimed, header_end + claimed), crc)
    if crc != member.CRC:
        raise ValueError(f"array '{key}': its bytes do not match their CRC-32 (a damaged file)")
    return array.reshape(shape[::-1]).T if fortran else array.reshape(shape)


def check_program(program) -> str | None:
    """The first inconsistency of a loaded Program, or None."""
    numbers = (program.fps, *program.frame_range)
    if (len(program.frame_range) != 2 or not all(isinstance(x, (int, float)) for x in numbers)
            or not np.isfinite(numbers).all() or program.fps <= 0):
        return f"fps {program.fps!r} or frame range {program.frame_range!r} is not usable"
    written: set[str] = set()
    for i, op in enumerate(program.ops):
        if not all(isinstance(s, str) for s in (*op.inputs, *op.outputs)):
            return f"op {i} ({op.OPCODE}) has a slot that is not a name"
        trouble = op.problems()
        if trouble:
            return f"op {i} ({op.label}): {trouble[0]}"
        for s in op.inputs:
            if s not in written:
                return f"op {i} ({op.label}) reads '{s}', which no op before it writes"
        written.update(op.outputs)
    sources = {m.name: program.ops[m.source] for m in program.rig.meshes
               if 0 <= m.source < len(program.ops)}
    for m in program.meshes:
        rest = getattr(sources.get(m.name), "rest", None)
        if rest is not None and len(rest) != m.vertex_count:
            return f"mesh '{m.name}': {len(rest)} rest points for {m.vertex_count} vertices"
        if m.slot not in written:
            return f"mesh '{m.name}': no op writes its points '{m.slot}'"
        faces = m.faces
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
            return f"mesh '{m.name}': faces have shape {faces.shape} of {faces.dtype}"
        if faces.size and (faces.min() < 0 or faces.max() >= m.vertex_count):
            return f"mesh '{m.name}': a face names a vertex outside 0..{m.vertex_count - 1}"
        if m.uvs is not None and m.uvs.shape != (m.vertex_count, 2):
            return f"mesh '{m.name}': UVs have shape {m.uvs.shape} for {m.vertex_count} vertices"
    for name, slot in program.transforms.items():
        if slot not in written:
            return f"no op writes the world matrix of '{name}'"
    for name, info in program.attributes.items():
        if info.base_slot is not None and info.base_slot not in written:
            return f"no op writes the base value of '{name}'"
    problems = program.rig.problems(program.ops)
    return problems[0] if problems else None
