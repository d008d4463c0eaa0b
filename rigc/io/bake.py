"""Bakes: evaluate a frame range in chunks and stream it to an npz.

Layout (a contract: scripts depend on it): one float32 array per mesh,
named after the mesh, shape (frames, vertices, 3), world positions in spec
units in the mesh's vertex order; plus a float64 array `frames`. Stored
uncompressed. Chunks are written into memory-mapped .npy files in a hidden
folder beside the output, then streamed into the zip, which is renamed into
place: memory stays bounded and a crash never leaves a half-written file.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_write

CHUNK_BYTES = 64 * 1024 * 1024  # float64 evaluation buffer per chunk


def chunk_size(program: Program) -> int:
    verts = max(1, sum(m.vertex_count for m in program.meshes))
    return int(max(1, min(2000, CHUNK_BYTES // (verts * 3 * 8))))


def bake(program: Program, frames: np.ndarray, out: str | Path,
         overrides: dict[str, float] | None = None, progress: bool | None = None) -> None:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = np.asarray(frames, dtype=np.float64)
    step = chunk_size(program)
    show = sys.stderr.isatty() if progress is None else progress
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".parts", dir=out.parent))
    try:
        maps = {m.name: np.lib.format.open_memmap(tmpdir / f"{i}.npy", mode="w+", dtype="<f4",
                                                  shape=(len(frames), m.vertex_count, 3))
                for i, m in enumerate(program.meshes)}
        with _progress(show, len(frames), program.name) as advance:
            for start in range(0, len(frames), step):
                batch = frames[start:start + step]
                result = program.evaluate(batch, overrides)
                for name, pts in result.meshes.items():
                    maps[name][start:start + len(batch)] = pts
                advance(len(batch))
        for m in maps.values():
            m.flush()
        arrays = {name: tmpdir / f"{i}.npy" for i, name in enumerate(maps)}
        del maps
        write_npz_from_files(out, arrays, {"frames": frames})
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def write_npz_from_files(out: Path, files: dict[str, Path], arrays: dict[str, np.ndarray]) -> None:
    """An uncompressed npz assembled from .npy files on disk plus small arrays."""
    with atomic_write(out) as fh:
        with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, path in files.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                with open(path, "rb") as src, zf.open(info, "w", force_zip64=True) as dst:
                    shutil.copyfileobj(src, dst, 16 * 1024 * 1024)
            for name, arr in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                with zf.open(info, "w", force_zip64=True) as dst:
                    np.lib.format.write_array(dst, np.ascontiguousarray(arr), allow_pickle=False)


class _progress:
    """A rich progress bar on a terminal; silent when piped."""

    def __init__(self, show: bool, total: int, name: str):
        self.show, self.total, self.name = show, total, name

    def __enter__(self):
        if not self.show:
            return lambda n: None
        from rich.progress import Progress

        self._bar = Progress(transient=True)
        self._bar.start()
        task = self._bar.add_task(f"baking {self.name}", total=self.total)
        return lambda n: self._bar.advance(task, n)

    def __exit__(self, *exc):
        if self.show:
            self._bar.stop()
        return False
