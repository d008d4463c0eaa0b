"""Outputs never overwrite inputs: the one check every writing command makes first.

Why: an atomic write protects a file from a half-written replacement, not from
the wrong replacement. `rigc pose arm.yaml --joints arm.yaml` would replace the
spec with JSON, `pose -o elbow_corrective_sculpt.obj` the sculpt the spec reads.
So before a command writes anything it lists every file it will (or may) write,
each with the option that named it, and every file it reads, each with its
role, and `refuse_clobbering` raises a SpecError (exit 2) when two of them are
one file: an output that is an input, or two outputs of the same command.

"One file" means: the same absolute path as written, the same real path
(symlinks and `./x` resolved), or, when both exist, the same inode
(`os.path.samefile`, which catches hard links). A folder that a command
empties (a bake's `OUT.npz.parts/`, removed when the bake ends) must not hold
an input either.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from rigc.errors import Mark, SpecError

Named = tuple[str, "str | os.PathLike[str]"]  # (role or option, path)


def program_inputs(spec: str | os.PathLike[str], program, anim: str | None = None) -> list[Named]:
    """Every file a command that evaluates `program` reads, with its role for messages.

    `spec` is what the user named (a spec or a compiled .rigc); `program.sources`
    lists every file the compile read (the spec, includes, meshes, sculpts,
    weights, the --anim file), as absolute paths.
    """
    spec = Path(spec)
    compiled = spec.suffix == ".rigc"
    found: list[Named] = [("the compiled program it reads" if compiled else "the spec it reads",
                           spec)]
    if anim is not None:
        found.append(("the animation file it reads (--anim)", Path(anim)))
    what = "a file its spec reads" if compiled else "a file the spec reads"
    found += [(f"{what} ({_shown(Path(s))})", Path(s)) for s in program.sources]
    return found


def refuse_clobbering(outputs: Sequence[Named], inputs: Iterable[Named] = (),
                      folders: Sequence[Named] = ()) -> None:
    """Raise a SpecError naming both roles if an output would replace an input or another
    output, or an emptied folder holds an input.

    outputs: (option, path), e.g. ("--joints", "arm.yaml"); the error is located
    at `--joints arm.yaml`. inputs: (role, path), e.g. ("the spec it reads", ...).
    folders: (option, folder) that the command removes when it is done.
    """
    inputs = list(inputs)
    owners: dict[object, str] = {}  # identity of a file -> what it is, for the message
    for role, path in inputs:
        for key in _identities(Path(path)):
            owners.setdefault(key, role)
    for option, path in outputs:
        named = f"{option} {os.fspath(path)}"  # as the user spelt it
        keys = _identities(Path(path))
        hit = next((owners[k] for k in keys if k in owners), None)
        if hit is not None:
            raise SpecError(f"output would replace {hit}", Mark(named))
        for key in keys:
            owners[key] = f"another output of this command ({named})"
    for option, folder in folders:
        roots = {os.path.abspath(folder), os.path.realpath(folder)}
        for role, path in inputs:
            names = {os.path.abspath(path), os.path.realpath(path)}
            if any(n.startswith(r + os.sep) for n in names for r in roots):
                raise SpecError(f"the working folder {os.fspath(folder)} is removed when the "
                                f"command ends, and it holds {role}",
                                Mark(f"{option} {os.fspath(folder)}"))


def refuse_program_clobbering(spec, program, outputs, anim: str | None = None,
                              folders: Sequence[Named] = ()) -> None:
    """refuse_clobbering for a command that evaluates `program`: its inputs are the spec,
    every file the compile read and `anim`; `outputs` are (option, path) pairs, None paths
    (an option not given) skipped."""
    refuse_clobbering([(o, p) for o, p in outputs if p is not None],
                      program_inputs(spec, program, anim), folders)


def _identities(path: Path) -> set[object]:
    """The names under which `path` is one file: absolute, real, and (dev, inode) if it exists."""
    keys: set[object] = {os.path.abspath(path), os.path.realpath(path)}
    try:
        st = os.stat(path)
    except OSError:
        return keys
    keys.add((st.st_dev, st.st_ino))
    return keys


def _shown(path: Path) -> str:
    """A path as the user would write it: relative to the working folder when inside it."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)
