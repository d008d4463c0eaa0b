"""Mesh sequences: one OBJ or PLY per frame (`name.0001.obj`), vertex order kept.

Files are numbered by frame (4 digits, zero-padded; `name.-005.obj` for a
negative frame) when every frame is a whole number, else by 1-based index,
so a fractional range never produces colliding names. With several meshes
each gets its own sequence, `name.<mesh>.0001.obj`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rigc.evaluate.program import Program
from rigc.io.bake import chunk_size
from rigc.io.meshio import write_mesh
from rigc.io.rigview import per_mesh_path


def frame_numbers(frames: np.ndarray) -> list[int]:
    """Whole frames name themselves; otherwise files are numbered 1, 2, 3..."""
    frames = np.asarray(frames, dtype=np.float64)
    if np.all(frames == np.round(frames)):
        return [int(f) for f in frames]
    return list(range(1, len(frames) + 1))


def sequence_path(path: Path, mesh: str, several: bool, number: int) -> Path:
    base = per_mesh_path(path, mesh, several)
    return base.with_name(f"{base.stem}.{number:04d}{base.suffix}")


def sequence_paths(program: Program, frames: np.ndarray, path: str | Path) -> list[list[Path]]:
    """Per mesh, the file of each frame, in frame order."""
    numbers = frame_numbers(frames)
    several = len(program.meshes) > 1
    return [[sequence_path(Path(path), m.name, several, n) for n in numbers]
            for m in program.meshes]


def export_sequence(program: Program, frames: np.ndarray, path: str | Path) -> list[Path]:
    """Write every frame of every mesh; evaluated in chunks to bound memory."""
    paths = sequence_paths(program, frames, path)
    step = chunk_size(program)
    written = []
    for start in range(0, len(frames), step):
        result = program.evaluate(frames[start:start + step])
        for m, targets in zip(program.meshes, paths):
            for i, pts in enumerate(result.meshes[m.name]):
                write_mesh(targets[start + i], pts, m.faces, m.uvs)
                written.append(targets[start + i])
    return written
