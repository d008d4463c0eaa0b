"""Farm bakes without rigc's executors: the job list any farm scheduler submits, and the
assembly's check of the parts those jobs wrote.

`rigc farm plan` writes one idempotent `rigc bake ... --part-of OUT.npz` job per chunk
(each writes OUT.npz.parts/part_<first>_<last>.npz atomically; run twice, it writes the
same bytes) and one assembly job depending on all of them (`rigc bake ... --assemble`).
The evaluation path is decided once, for the whole range (rigc.io.bake.kernel_choice),
and spelled out (`--kernels`) in every job, so every part takes it. The assembly refuses
(SpecError, exit 2) a missing part, or one made from another spec, with other settings
(frames, chunk, kernels, --set) or by another rigc: check_parts names each.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np

from rigc import __version__
from rigc.cache_paths import code_hash
from rigc.errors import Mark, SpecError
from rigc.io.bake import (kernel_choice, kernel_name, part_path, parts_folder,
                          read_part_meta, settings_of)

FORMAT = "rigc-farm-plan"
FORMAT_VERSION = 1


def chunks(frames: np.ndarray, chunk: int) -> list[np.ndarray]:
    """The bake's frames cut into parts of `chunk` frames (the last may be shorter)."""
    return [frames[a:a + chunk] for a in range(0, len(frames), chunk)]


def _range(frames: np.ndarray) -> str:
    return f"{frames[0]:g}:{frames[-1]:g}"


def make_plan(program, spec: str | Path, frames: np.ndarray, chunk: int, out: str | Path,
              sets: tuple[str, ...] = (), fast: bool | None = None) -> dict:
    """The job list (JSON-ready; layout in docs/reference/outputs.md). `sets`: the --set
    arguments as given, repeated in every job; `fast`: --kernels/RIGC_FAST, else the size
    of the whole bake decides."""
    spec, out = Path(spec).resolve(), Path(out).resolve()
    kernels = kernel_name(kernel_choice(program, len(frames), fast))
    common = [str(spec)] + [a for s in sets for a in ("--set", s)] + ["--kernels", kernels]
    jobs = []
    for part in chunks(frames, chunk):
        argv = ["rigc", "bake"] + common + ["--frames", _range(part), "--part-of", str(out),
                                            "--quiet"]
        path = part_path(parts_folder(out), part)
        jobs.append({"id": path.stem, "kind": "part", "frames": _range(part),
                     "count": int(len(part)), "output": str(path), "argv": argv,
                     "command": shlex.join(argv), "after": []})
    argv = ["rigc", "bake"] + common + ["--frames", _range(frames), "--chunk", str(chunk),
                                        "-o", str(out), "--assemble", "--quiet"]
    jobs.append({"id": "assemble", "kind": "assemble", "frames": _range(frames),
                 "count": int(len(frames)), "output": str(out), "argv": argv,
                 "command": shlex.join(argv), "after": [j["id"] for j in jobs]})
    return {"format": FORMAT, "version": FORMAT_VERSION, "rigc": __version__,
            "spec": str(spec), "spec_hash": program.spec_hash, "output": str(out),
            "frames": _range(frames), "count": int(len(frames)), "chunk": int(chunk),
            "kernels": kernels, "set": list(sets), "jobs": jobs}


def check_parts(program, frames: np.ndarray, chunk: int, out: Path,
                overrides: dict[str, float] | None, kernels: bool) -> None:
    """Refuse to assemble `out` unless every chunk of `frames` (by `chunk`) has its part,
    made from this spec, with these settings, by this rigc: one SpecError (exit 2) naming
    every missing or foreign part and why."""
    folder = parts_folder(out)
    expected = {part_path(folder, part).name: part for part in chunks(frames, chunk)}
    want = settings_of(program, overrides, kernels)
    problems, missing = [], []
    for name, part in expected.items():
        path = folder / name
        if not path.exists():
            missing.append(f"{name} (frames {_range(part)})")
            continue
        meta = read_part_meta(path)
        if meta is None:
            problems.append(f"{name} is damaged or not a rigc part")
            continue
        why = _foreign(meta, want, part)
        if why:
            problems.append(f"{name} was made {why}")
    others = sorted(p.name for p in folder.glob("part_*.npz") if p.name not in expected) \
        if folder.is_dir() else []
    if others:
        problems.append(f"{', '.join(others)}: not chunks of --frames {_range(frames)} "
                        f"--chunk {chunk} (made with other --frames or --chunk)")
    if missing:
        problems.insert(0, f"{len(missing)} of {len(expected)} parts missing: "
                        + ", ".join(missing))
    if problems:
        raise SpecError(f"cannot assemble {out}: " + "; ".join(problems), Mark("--assemble"))


def _foreign(meta: dict, want: dict, frames: np.ndarray) -> str:
    """Why a part's metadata does not belong to this assembly ('' if it does)."""
    have = meta.get("settings") or {}
    if meta.get("rigc") != __version__:
        return f"by rigc {meta.get('rigc')} (this is rigc {__version__})"
    if have.get("code") != code_hash():
        return "by another build of rigc (its source differs)"
    if meta.get("spec_hash") != want["spec_hash"]:
        return "from another spec (or other files it reads)"
    for field, option in (("kernels", "--kernels"), ("set", "--set values"),
                          ("units", "units"), ("fps", "fps")):
        if have.get(field) != want[field]:
            return f"with other {option} ({have.get(field)!r}, not {want[field]!r})"
    if not np.array_equal(meta["frames"], frames):
        return f"for other frames than {_range(frames)}"
    return ""
