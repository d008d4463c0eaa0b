"""Bakes: evaluate a frame range in chunks ("parts") and assemble one npz.

Layout (a contract: scripts depend on it): one float32 array per mesh,
named after the mesh, shape (frames, vertices, 3), world positions in spec
units in the mesh's vertex order; plus a float64 array `frames`. Stored
uncompressed, with fixed zip timestamps, so the same bake is byte-identical.

Every bake, local or on a farm, goes through the same steps:
1. plan: frames not covered by valid parts already in `OUT.npz.parts/` are
   split into chunks (so an interrupted bake resumes, skipping finished parts);
2. each chunk is evaluated and written atomically as its own part file
   (`part_<first>_<last>.npz`), by this process, a process pool or Dask;
   rigs with simulation ops run their chunks in order in one task;
3. `manifest.json` in the parts folder records every finished part, and is
   rewritten after each;
4. the parts are streamed into `OUT.npz` (written to a temporary file and
   renamed), and the parts folder is removed.
A farm job (`part_of=True`) does step 2 for its frames only.
"""

from __future__ import annotations

import json
import shutil
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc import __version__
from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_save_npz, atomic_write, atomic_write_text

CHUNK_BYTES = 64 * 1024 * 1024  # float64 evaluation buffer per chunk
_DATE = (1980, 1, 1, 0, 0, 0)


def chunk_size(program: Program) -> int:
    verts = max(1, sum(m.vertex_count for m in program.meshes))
    return int(max(1, min(2000, CHUNK_BYTES // (verts * 3 * 8))))


def parts_folder(out: Path) -> Path:
    return out.parent / (out.name + ".parts")


def part_path(folder: Path, frames: np.ndarray) -> Path:
    return folder / f"part_{frames[0]:g}_{frames[-1]:g}.npz"


@dataclass
class BakePlan:
    frames: np.ndarray
    done: list[tuple[int, int, Path]] = field(default_factory=list)  # (start, stop, part)
    todo: list[tuple[int, int]] = field(default_factory=list)  # index ranges to evaluate

    def ordered_parts(self, folder: Path) -> list[Path]:
        spans = self.done + [(a, b, part_path(folder, self.frames[a:b])) for a, b in self.todo]
        return [p for _, _, p in sorted(spans)]


def plan(program: Program, frames: np.ndarray, folder: Path, chunk: int) -> BakePlan:
    """Reuse valid parts that match a contiguous run of `frames`; chunk the rest."""
    result = BakePlan(frames=frames)
    covered = np.zeros(len(frames), dtype=bool)
    for path in sorted(folder.glob("part_*.npz")) if folder.is_dir() else []:
        meta = read_part_meta(path)
        if meta is None or meta["spec_hash"] != program.spec_hash:
            continue
        pf = meta["frames"]
        hits = np.flatnonzero(frames == pf[0])
        if len(hits) == 0:
            continue
        a = int(hits[0])
        b = a + len(pf)
        if b <= len(frames) and np.array_equal(frames[a:b], pf) and not covered[a:b].any():
            covered[a:b] = True
            result.done.append((a, b, path))
    i = 0
    while i < len(frames):
        if covered[i]:
            i += 1
            continue
        j = i
        while j < len(frames) and not covered[j] and j - i < chunk:
            j += 1
        result.todo.append((i, j))
        i = j
    return result


def read_part_meta(path: Path) -> dict | None:
    try:
        with np.load(path, allow_pickle=False) as npz:
            meta = json.loads(bytes(npz["__meta__"]).decode())
            meta["frames"] = npz["frames"]
        return meta
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        return None  # a damaged or foreign file is simply recomputed


def write_part(program: Program, frames: np.ndarray, folder: Path,
               overrides: dict[str, float] | None) -> Path:
    """Evaluate one chunk and write it atomically as a part file."""
    result = program.evaluate(frames, overrides)
    arrays = {name: np.asarray(p, dtype=np.float32) for name, p in result.meshes.items()}
    arrays["frames"] = np.asarray(frames, dtype=np.float64)
    meta = {"rigc": __version__, "spec_hash": program.spec_hash}
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    path = part_path(folder, frames)
    atomic_save_npz(path, arrays)
    return path


def write_manifest(folder: Path, program: Program, frames: np.ndarray, done: list[Path],
                   complete: bool) -> None:
    data = {"rigc": __version__, "spec_hash": program.spec_hash,
            "frames": {"first": float(frames[0]), "last": float(frames[-1]),
                       "count": int(len(frames))},
            "parts": sorted(p.name for p in done), "complete": complete}
    atomic_write_text(folder / "manifest.json", json.dumps(data, indent=1) + "\n")


def assemble(parts: list[Path], out: Path, meshes: list[tuple[str, int]],
             frames: np.ndarray) -> None:
    """Stream parts (in frame order) into one uncompressed npz, atomically."""
    with atomic_write(out) as fh:
        with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, count in meshes:
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_DATE)
                with zf.open(info, "w", force_zip64=True) as dst:
                    header = {"descr": "<f4", "fortran_order": False,
                              "shape": (len(frames), count, 3)}
                    np.lib.format.write_array_header_1_0(dst, header)
                    for part in parts:
                        with np.load(part, allow_pickle=False) as npz:
                            dst.write(np.ascontiguousarray(npz[name], dtype="<f4").tobytes())
            info = zipfile.ZipInfo("frames.npy", date_time=_DATE)
            with zf.open(info, "w", force_zip64=True) as dst:
                np.lib.format.write_array(dst, np.asarray(frames, dtype=np.float64),
                                          allow_pickle=False)


def bake(program: Program, frames: np.ndarray, out: str | Path,
         overrides: dict[str, float] | None = None, progress: bool | None = None,
         chunk: int | None = None, executor=None, part_of: bool = False) -> BakePlan:
    """Bake `frames` to `out` (or, with part_of, write only this job's part)."""
    out = Path(out)
    frames = np.asarray(frames, dtype=np.float64)
    folder = parts_folder(out)
    if part_of:
        write_part(program, frames, folder, overrides)
        return BakePlan(frames=frames)
    chunk = chunk or chunk_size(program)
    the_plan = plan(program, frames, folder, chunk)
    _prefer_fast_kernels(program, len(frames))
    done = [p for _, _, p in the_plan.done]
    show = sys.stderr.isatty() if progress is None else progress
    with _progress(show, len(frames), program.name) as advance:
        advance(sum(b - a for a, b, _ in the_plan.done))
        chunks = [frames[a:b] for a, b in the_plan.todo]
        runner = executor or run_sequential
        for path, count in runner(program, chunks, folder, overrides):
            done.append(path)
            write_manifest(folder, program, frames, done, complete=False)
            advance(count)
    write_manifest(folder, program, frames, done, complete=True)
    assemble(the_plan.ordered_parts(folder), out,
             [(m.name, m.vertex_count) for m in program.meshes], frames)
    shutil.rmtree(folder, ignore_errors=True)
    return the_plan


def _prefer_fast_kernels(program: Program, frames: int) -> None:
    """Long bakes amortise numba's start-up (~1 s): use the compiled skinning kernels
    (rigc.kernels.skin_fast) unless the user chose with RIGC_FAST."""
    from rigc.kernels import skin_fast

    work = frames * sum(m.vertex_count for m in program.meshes)
    if skin_fast.DEFAULT is None and work >= 25_000_000:
        skin_fast.DEFAULT = True


def run_sequential(program: Program, chunks, folder: Path, overrides):
    """The in-process executor: chunks in order (simulation state carries over)."""
    for frames in chunks:
        yield write_part(program, frames, folder, overrides), len(frames)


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
