"""Golden meshes: the product's memory of what every shipped rig produces.

golden/<spec stem>/meshes.npz holds float32 (frames, vertices, 3) per mesh
and `frames`; meta.json records the rigc and schema versions, the spec hash,
the frames, vertex counts and tolerance. Checks compare with a tolerance on
each vertex's distance, never bytes, and say beside the error numbers when
the spec hash differs from meta.json's (the spec, a file it reads or rigc
changed since the golden was written).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from rigc import SCHEMA_VERSION, __version__
from rigc.errors import Mark, SpecError
from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_save_npz, atomic_write_text
from rigc.io.npzdata import read_own_npz


@dataclass
class MeshCheck:
    mesh: str
    ok: bool
    message: str
    worst_frame: float | None = None
    worst_vertex: int | None = None
    worst_error: float | None = None
    heatmap: str | None = None  # picture of the error at the worst frame (failures only)


@dataclass
class SpecCheck:
    spec: str
    ok: bool
    meshes: list[MeshCheck] = field(default_factory=list)
    message: str = ""
    spec_changed: str = ""  # why the spec hash differs from meta.json's, if it does


def golden_frames(program: Program, spec: str) -> tuple[list[float], float]:
    g = program.tests.get("golden")
    if not g:
        raise SpecError("spec has no 'tests: {golden: {frames: [...]}}' section",
                        Mark(spec))
    return [float(f) for f in g["frames"]], float(g["atol"])


def golden_files(spec: str, root: Path) -> tuple[Path, Path]:
    """(meshes.npz, meta.json) of a spec's golden, under root/<spec stem>/."""
    folder = root / Path(spec).stem
    return folder / "meshes.npz", folder / "meta.json"


def heatmap_path(folder: Path, spec: str, mesh: str) -> Path:
    """Where `check` draws a failing mesh's error: <folder>/<spec stem>.<mesh>.heatmap.png."""
    return Path(folder) / f"{Path(spec).stem}.{mesh}.heatmap.png"


def update(program: Program, spec: str, root: Path) -> Path:
    frames, atol = golden_frames(program, spec)
    result = program.evaluate(frames)
    meshes_file, meta_file = golden_files(spec, root)
    arrays = {name: pts.astype(np.float32) for name, pts in result.meshes.items()}
    arrays["frames"] = np.asarray(frames, dtype=np.float64)
    atomic_save_npz(meshes_file, arrays)
    meta = {"rigc": __version__, "schema": SCHEMA_VERSION, "spec_hash": program.spec_hash,
            "frames": frames, "atol": atol,
            "vertex_counts": {m.name: m.vertex_count for m in program.meshes}}
    atomic_write_text(meta_file, json.dumps(meta, indent=2) + "\n")
    return meshes_file.parent


def check(program: Program, spec: str, root: Path, heatmap_dir: Path | None = None) -> SpecCheck:
    """Compare with the goldens; a failing mesh gets a heat-map PNG in heatmap_dir (if given)."""
    frames, atol = golden_frames(program, spec)
    folder = root / Path(spec).stem
    if not (folder / "meshes.npz").exists():
        return SpecCheck(spec, False, message=f"no golden in {folder} (run 'rigc golden update "
                                              f"{spec}')")
    stored = read_own_npz(folder / "meshes.npz")
    if stored is None or "frames" not in stored:
        return SpecCheck(spec, False, message=f"{folder / 'meshes.npz'} cannot be read (damaged or "
                                              f"not a golden): restore it from version control, "
                                              f"or run 'rigc golden update {spec}'")
    gold_frames = stored.pop("frames")
    if len(gold_frames) != len(frames) or not np.allclose(gold_frames, frames):
        return SpecCheck(spec, False, message=f"golden frames {gold_frames.tolist()} differ from "
                                              f"the spec's test frames {frames}")
    result = program.evaluate(frames)
    out = SpecCheck(spec, True, spec_changed=_spec_changed(program, folder / "meta.json"))
    for name, pts in result.meshes.items():
        if name not in stored:
            out.meshes.append(MeshCheck(name, False, "mesh has no golden"))
            continue
        gold = stored.pop(name)
        if gold.shape != pts.shape:
            out.meshes.append(MeshCheck(name, False, f"vertex count changed: golden has "
                                                     f"{gold.shape[1]}, now {pts.shape[1]}"))
            continue
        err = np.linalg.norm(pts - gold.astype(np.float64), axis=-1)  # (F, V)
        f, v = np.unravel_index(int(np.argmax(err)), err.shape)
        worst = float(err[f, v])
        ok = worst <= atol
        msg = (f"max error {worst:.3g} at frame {frames[f]:g}, vertex {v}"
               + ("" if ok else f" (tolerance {atol:g})"))
        out.meshes.append(MeshCheck(name, ok, msg, frames[f], int(v), worst))
        if not ok and heatmap_dir is not None:
            from rigc.io.render import heatmap

            faces = next(m.faces for m in program.meshes if m.name == name)
            picture = heatmap_path(heatmap_dir, spec, name)
            heatmap(np.asarray(pts[f]), faces, err[f], picture, f"{Path(spec).stem} / {name}: "
                    f"{msg}", program.units)
            out.meshes[-1].heatmap = str(picture)
    for name in stored:
        out.meshes.append(MeshCheck(name, False, "golden mesh no longer produced by the spec"))
    out.ok = all(m.ok for m in out.meshes)
    return out


def _spec_changed(program: Program, meta_path: Path) -> str:
    """'' if meta.json's spec hash is the program's; else what changed, with both hashes
    (the hash covers rigc's version and every file the compile read)."""
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError):
        return "the golden has no readable meta.json, so whether the spec changed is unknown"
    stored = meta.get("spec_hash") if isinstance(meta, dict) else None
    if stored == program.spec_hash:
        return ""
    if not isinstance(stored, str):
        return "meta.json records no spec hash, so whether the spec changed is unknown"
    what = "the spec or a file it reads"
    if meta.get("rigc") != __version__:
        what = f"rigc (golden written by {meta.get('rigc')}, now {__version__}) or the spec"
    return (f"{what} changed since the golden was written (spec hash {stored[:12]} in "
            f"meta.json, now {program.spec_hash[:12]})")


def write_report(path: Path, checks: list[SpecCheck]) -> None:
    data = {"ok": all(c.ok for c in checks), "specs": [asdict(c) for c in checks]}
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
