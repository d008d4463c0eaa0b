"""Reading a `.rigc` file safely: bounded reads, then a check of what was read.

Why: `rigc pose prog.rigc` must fail with exit 2 on a damaged, truncated,
foreign or hostile file (a zip bomb, an array header claiming a huge shape,
a FIFO), never hang, exhaust memory or crash later with exit 3.

Reading: only a regular file of at most MAX_BYTES; a zip whose members are
all stored uncompressed (`np.savez` never compresses, so memory used is
bounded by the file's size) and are `.npy` arrays whose header claims no
more bytes than the member holds, of a plain (non-object) dtype.

Checking (check_program): every op reads only slots written by an op before
it and its own arrays agree with its slots (Op.problems: transforms, fused
batches, skin clusters, blend shapes, mesh sources, attribute sources, twist
distributions; other kinds do not check theirs yet), every mesh, world matrix and attribute slot
is written by some op, mesh faces index their vertices, UVs have one row per
vertex, and the rig description is consistent with the ops
(rigc.evaluate.rig.Rig.problems).
"""

from __future__ import annotations

import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.npzdata import read_member

MAX_BYTES = 4 << 30  # the largest program rigc reads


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
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
            if sum(m.file_size for m in members) > info.st_size:
                raise refuse("its members claim more bytes than the file holds")
            for m in members:
                if m.compress_type != zipfile.ZIP_STORED or not m.filename.endswith(".npy"):
                    raise refuse(f"member '{m.filename}' is not a stored .npy array")
                try:
                    arrays[m.filename[:-4]] = read_member(z, m)
                except ValueError as exc:  # the header does not fit the member, or no array
                    raise refuse(str(exc)) from None
    except SpecError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile,
            NotImplementedError) as exc:
        raise refuse(f"{type(exc).__name__}: {exc}") from None
    return arrays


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
