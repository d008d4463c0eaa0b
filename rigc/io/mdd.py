"""MDD point caches: every frame's vertex positions, for another program to play back.

Layout (big-endian): int32 frame count F, int32 point count V, F float32
frame times in seconds (frame / fps), then F × V × 3 float32 positions
(world space, spec units, the mesh's vertex order). A rest OBJ with the
same vertices in the same order goes beside it, so the receiving program
has a mesh to apply the cache to.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_write
from rigc.io.rigview import per_mesh_path, rest_points

_HEADER = np.dtype(">i4")
_VALUE = np.dtype(">f4")


def write_mdd(path: str | Path, times: np.ndarray, points: np.ndarray) -> None:
    """times (F,) seconds, points (F, V, 3) -> an MDD file, atomically."""
    points = np.asarray(points)
    if points.ndim != 3 or points.shape[2] != 3 or points.shape[0] != len(times):
        raise ValueError(f"points must be (F, V, 3) with F = {len(times)}, got {points.shape}")
    with atomic_write(path) as fh:
        fh.write(np.array(points.shape[:2], dtype=_HEADER).tobytes())
        fh.write(np.asarray(times, dtype=_VALUE).tobytes())
        fh.write(np.ascontiguousarray(points, dtype=_VALUE).tobytes())


def read_mdd(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """An MDD file -> (times (F,) float64 seconds, points (F, V, 3) float64)."""
    data = Path(path).read_bytes()
    if len(data) < 8:
        raise SpecError(f"'{path}' is not an MDD file (too short)", Mark(str(path)))
    frames, count = (int(x) for x in np.frombuffer(data, _HEADER, 2))
    need = 8 + 4 * frames + 12 * frames * count
    if frames < 0 or count < 0 or len(data) != need:
        raise SpecError(f"'{path}' is not an MDD file: header says {frames} frames of {count} "
                        f"points ({need} bytes), the file has {len(data)}", Mark(str(path)))
    times = np.frombuffer(data, _VALUE, frames, 8).astype(np.float64)
    points = np.frombuffer(data, _VALUE, frames * count * 3, 8 + 4 * frames)
    return times, points.reshape(frames, count, 3).astype(np.float64)


def mdd_paths(program: Program, path: str | Path) -> list[tuple[Path, Path]]:
    """(.mdd, rest .obj) per mesh: path, or path.<mesh>.mdd with several meshes; the .obj
    beside it with the same stem."""
    several = len(program.meshes) > 1
    targets = [per_mesh_path(Path(path), m.name, several) for m in program.meshes]
    return [(t, t.with_suffix(".obj")) for t in targets]


def export_mdd(program: Program, frames: np.ndarray, path: str | Path) -> list[Path]:
    """One .mdd per mesh plus its rest .obj (named by mdd_paths)."""
    from rigc.io.meshio import write_mesh

    result = program.evaluate(frames)
    rest = rest_points(program)
    written = []
    for m, (target, obj) in zip(program.meshes, mdd_paths(program, path)):
        write_mdd(target, np.asarray(frames) / program.fps, result.meshes[m.name])
        write_mesh(obj, rest[m.name], m.faces, m.uvs)
        written += [target, obj]
    return written
