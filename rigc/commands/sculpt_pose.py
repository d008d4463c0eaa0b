"""`rigc pose SPEC --at-pose DEFORMER.TARGET`: the mesh a corrective target is sculpted on.

The corrective workflow is pose -> sculpt -> corrective -> check: this writes the
first step's mesh. It is the rig evaluated with the target's `pose:` applied, every
animated attribute at its static (rest) value and the corrective's envelope at 0, at
the first frame of the spec's range (the pose the compiler inverts the sculpt at,
rigc.nodes.corrective). A spec is compiled with draft sculpts, so the target's sculpt
file need not exist yet (a missing sculpt is a located warning, its target has no
deltas); the values come from the compiled program's summary, so a .rigc works too.
"""

from __future__ import annotations

from pathlib import Path

import click

from rigc.errors import Mark, SpecError


def sculpt_pose(spec: str, address: str, anim: str | None, frame: float | None,
                overrides: dict[str, float]) -> tuple[object, dict[str, float], float]:
    """(program, {node.attr: value} overrides, frame) for `--at-pose ADDRESS`; the compile's
    warnings (a sculpt not made yet) go to stderr. `overrides` (--set) apply on top."""
    from rigc.compile.compiler import compile_file, program_from_path

    mark = Mark("--at-pose")
    if anim is not None:
        raise SpecError("--at-pose holds every animated attribute at rest, so --anim would "
                        "change nothing", Mark("--anim"))
    name, sep, target = address.partition(".")
    if not sep or not name or not target:
        raise SpecError(f"--at-pose expects DEFORMER.TARGET (a corrective and one of its "
                        f"targets), got '{address}'", mark)
    path = Path(spec)
    program = compile_file(path, draft_sculpts=True) if path.suffix in (".yaml", ".yml") \
        else program_from_path(path)
    correctives = program.summary.get("sculpt_poses", {})
    if name not in correctives:
        import difflib

        close = difflib.get_close_matches(name, correctives, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else \
            (f"; its correctives: {', '.join(correctives)}" if correctives else
             "; it has no corrective deformers")
        raise SpecError(f"--at-pose: '{name}' is not a corrective of this rig{hint}", mark)
    poses = correctives[name]
    if target not in poses:
        raise SpecError(f"--at-pose: corrective '{name}' has no target '{target}' (its targets: "
                        f"{', '.join(poses)})", mark)
    for line in program.summary.get("warnings", []):
        click.echo(line, err=True)
    values = {**poses[target], f"{name}.envelope": 0.0, **overrides}
    return program, values, program.frame_range[0] if frame is None else frame
