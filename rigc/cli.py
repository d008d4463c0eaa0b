"""The `rigc` command: a thin click layer over rigc.api.

Exit codes: 0 success; 1 a check failed (golden mismatch) or evaluation
produced unusable values; 2 invalid input (spec, option or file), reported
as `file:line:col: error: message`; 3 an internal error (a bug in rigc).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click

from rigc.bounds import frames_option, whole_frames
from rigc.commands.guard import guard as _guard
from rigc.errors import SpecError, Mark
from rigc.commands.options import parse_sets as _overrides
from rigc.io.clobber import refuse_program_clobbering


def _load(spec: str, anim: str | None = None, cached: bool = False):
    """`cached` (pose, bake): reuse the program compiled from an unchanged spec; build and
    golden always compile."""
    from rigc.api import animation_layer, load

    if anim is None:
        return load(spec, cached=cached)
    layer = animation_layer(anim)
    program = load(spec, anim=layer)
    for note in layer.notes:
        click.echo(f"note: {note}", err=True)
    return program


def _fast_option() -> bool | None:
    """RIGC_FAST, the documented override of the compiled skinning kernels: 1 (or any
    value but 0/false/no/off) uses them, 0 never, unset lets rigc decide by size. Read
    here, once per command, and passed to the evaluation: nothing below the CLI reads it."""
    value = os.environ.get("RIGC_FAST", "").strip().lower()
    return None if value == "" else value not in ("0", "false", "no", "off")


def _warn_reach(program, frames, overrides: dict[str, float], err: bool = True,
                fast: bool | None = None) -> None:
    """One warning per IK handle out of reach at `frames` (build: in its summary, on
    stdout; pose and bake: on stderr); `fast`: a bake's kernel path (reach_warnings)."""
    from rigc.evaluate.reach import reach_warnings

    for line in reach_warnings(program, frames, overrides, fast):
        click.echo(line, err=err)


# options shared by pose and bake (one definition, the same help text)
SET_OPTION = click.option("--set", "sets", multiple=True, metavar="NODE.ATTR=VALUE",
                          help="Override an attribute's base value (repeatable).")
ANIM_OPTION = click.option(
    "--anim", default=None, type=click.Path(dir_okay=False),
    help="Layer an animation file (.yaml curves, .bvh, .gltf/.glb clip) over the spec's.")


@click.group()
@click.version_option(package_name="rigc")
def main() -> None:
    """rigc: compile YAML character rigs into evaluated, tested meshes."""


@main.command()
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out_dir", default="out", show_default=True,
              help="Folder for the compiled program <stem>.rigc.")
@click.option("--expand", is_flag=True,
              help="Print the spec with includes, components and loops expanded (YAML); "
                   "compile and write nothing.")
@click.option("--print", "print_program", is_flag=True,
              help="Print the compiled program as text (the rig, then one line per op with "
                   "its inputs and outputs) instead of the summary; write nothing.")
@_guard
def build(spec: str, out_dir: str, expand: bool, print_program: bool) -> None:
    """Validate and compile SPEC; print a summary and write the compiled program."""
    if expand:
        from rigc.nodes.mirroring import kind_mirror
        from rigc.spec.components import expanded_yaml

        if Path(spec).suffix not in (".yaml", ".yml"):
            raise SpecError(f"--expand needs a spec (.yaml), not '{spec}'", Mark("--expand"))
        click.echo(expanded_yaml(spec, kind_mirror()), nl=False)
        return
    program = _load(spec)
    if print_program:
        from rigc.evaluate.printer import program_text

        click.echo(program_text(program), nl=False)
        return
    s = program.summary
    a, b = program.frame_range
    kinds = ", ".join(f"{n} {k}" for k, n in s["kinds"].items())
    click.echo(f"{program.name}: {s['nodes']} nodes ({kinds}), {s['joints']} joints, "
               f"{s['meshes']} meshes, {s['vertices']} vertices, {s['deformers']} deformers, "
               f"{s['ops']} ops; frames {a:g}:{b:g} at {program.fps:g} fps")
    _warn_reach(program, whole_frames(*program.frame_range), {}, err=False)
    for line in s.get("warnings", []):
        click.echo(line)
    target = Path(out_dir) / (Path(spec).stem + ".rigc")
    if Path(spec).suffix != ".rigc":
        refuse_program_clobbering(spec, program, [("-o", target)])
        from rigc.spec.loader import collector_paused

        with collector_paused():  # compiling left a huge heap; saving frees next to nothing
            program.save(target)
        click.echo(f"wrote {target}")


@main.command()
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--frame", type=float, default=None,
              help="Frame to evaluate (fractional ok); required unless --at-pose.")
@click.option("--at-pose", "at_pose", default=None, metavar="DEFORMER.TARGET",
              help="Write the mesh to sculpt a corrective target on: its pose applied, every "
                   "other attribute at rest, that corrective off (at the first frame unless "
                   "--frame); its sculpt file need not exist yet.")
@SET_OPTION
@click.option("-o", "--output", default=None,
              help="Mesh file: .obj, .ply or .npz (default out/<stem>.obj).")
@click.option("--joints", "joints_out", default=None, type=click.Path(dir_okay=False),
              help="Write every transform's world matrix (4x4, column vectors) as JSON, "
                   "parents before children.")
@ANIM_OPTION
@_guard
def pose(spec: str, frame: float | None, at_pose: str | None, sets, output, joints_out,
         anim) -> None:
    """Evaluate one frame of SPEC and write its meshes."""
    import numpy as np

    from rigc.io.atomic import atomic_save_npz, atomic_write_text

    overrides = _overrides(sets)
    if at_pose is None:
        if frame is None:
            raise SpecError("pose needs --frame (or --at-pose)", Mark("--frame"))
        program = _load(spec, anim, cached=True)
    else:
        from rigc.commands.sculpt_pose import sculpt_pose

        program, overrides, frame = sculpt_pose(spec, at_pose, anim, frame, overrides)
    out = Path(output or Path("out") / (Path(spec).stem + ".obj"))
    targets = _pose_targets(program, out)
    refuse_program_clobbering(spec, program,
                              [("-o", t) for t in targets] + [("--joints", joints_out)], anim)
    program.check_frames([frame], Mark("--frame"))
    result = program.evaluate([frame], overrides, fast=_fast_option())
    _warn_reach(program, [frame], overrides)
    if out.suffix == ".npz":
        arrays = {n: np.asarray(p, dtype=np.float32) for n, p in result.meshes.items()}
        arrays["frames"] = result.frames
        atomic_save_npz(out, arrays)
    else:
        from rigc.io.meshio import write_mesh

        for m, target in zip(program.meshes, targets):
            write_mesh(target, result.meshes[m.name][0], m.faces, m.uvs)
    written = list(targets)
    if joints_out:
        data = {n: result.matrices[n][0].tolist() for n in program.rig.skeleton.names}
        atomic_write_text(joints_out, json.dumps(data, indent=1) + "\n")
        written.append(Path(joints_out))
    click.echo("wrote " + ", ".join(str(w) for w in written))


def _pose_targets(program, out: Path) -> list[Path]:
    """The files `pose -o out` writes: one .npz, or one .obj/.ply per mesh
    (`out.<mesh>.obj` when there are several)."""
    if out.suffix == ".npz":
        return [out]
    if out.suffix not in (".obj", ".ply"):
        raise SpecError(f"output '{out}' must end in .obj, .ply or .npz", Mark("-o"))
    if len(program.meshes) == 1:
        return [out]
    return [out.with_name(f"{out.stem}.{m.name}{out.suffix}") for m in program.meshes]


@main.command()
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--frames", "frame_range", default=None, metavar="A:B",
              help="Frames to bake, both ends included (default: the spec's range).")
@SET_OPTION
@click.option("-o", "--output", default=None, help="npz file (default out/<stem>.npz).")
@click.option("--chunk", type=click.IntRange(min=1), default=None,
              help="Frames per part and per pass of the rig (default: up to 1000, as memory "
                   "allows; meshes are evaluated in ~64 MB sub-chunks).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Bake parts in N local processes: this one and N-1 workers started "
                   "from it (forked, warm), each with its share of the cores.")
@click.option("--dask-local", type=click.IntRange(min=1), default=None,
              help="Bake parts on an in-process Dask LocalCluster of N workers.")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Bake parts on a Dask distributed scheduler.")
@click.option("--connect-timeout", type=click.FloatRange(min=0, min_open=True), default=10.0,
              show_default=True, metavar="SECONDS",
              help="Seconds to reach the --scheduler before failing (exit 2).")
@click.option("--part-of", "part_of", default=None, type=click.Path(dir_okay=False),
              help="Farm job: write only the part for --frames into PART_OF.parts/.")
@click.option("--kernels", type=click.Choice(["compiled", "reference"]), default=None,
              help="Evaluation path of the whole bake, taken by every part (default: "
                   "whichever is faster end to end, numba's start-up included, judged on "
                   "the whole bake; a --part-of job judges on the spec's frame range). "
                   "Give every farm job the same one.")
@click.option("--assemble", is_flag=True,
              help="Farm assembly: only stream the parts the --part-of jobs wrote (the "
                   "chunks of --frames by --chunk) into the output; refuse (exit 2, naming "
                   "them) missing parts and parts of another spec, other settings or "
                   "another rigc. `rigc farm plan` writes this job.")
@ANIM_OPTION
@click.option("-q", "--quiet", is_flag=True,
              help="No progress bar (as when piped); the summary line still ends on stderr.")
@_guard
def bake(spec: str, frame_range, sets, output, chunk, workers, dask_local, scheduler,
         connect_timeout, part_of, kernels, assemble, anim, quiet) -> None:
    """Evaluate a frame range of SPEC in parts and write an npz of meshes.

    On a terminal a progress bar shows the frames done of the total, frames/s, the time
    left and, for parallel bakes, the parts done; piped or with --quiet there is no bar.
    Either way a one-line summary (frames, seconds, frames/s) ends on stderr."""
    from rigc.io.bake import bake_summary, kernel_name

    if anim is not None and (workers or dask_local or scheduler or part_of):
        raise SpecError("--anim works in-process only (workers reload the spec by path)",
                        Mark("--anim"))
    if sum(x is not None for x in (workers, dask_local, scheduler)) > 1:
        raise SpecError("choose one of --workers, --dask-local, --scheduler", Mark("bake"))
    if assemble and (part_of or workers or dask_local or scheduler or chunk is None):
        raise SpecError("--assemble takes the plan's --chunk, and no --part-of, --workers, "
                        "--dask-local or --scheduler", Mark("--assemble"))
    executor = None
    if workers or dask_local or scheduler:  # a one-process bake never imports the farm's
        from rigc.io import farm  # pools (multiprocessing, sockets: ~10 ms of its start-up)
    if workers:
        executor = farm.ProcessPoolExecutor(spec, workers)
        executor.start()  # the workers load the rig while this process plans
    elif dask_local or scheduler:
        from importlib.util import find_spec

        if find_spec("distributed") is None:  # found, not imported: --dask-local imports it
            # in a thread while the bake loads its kernels (rigc.io.farm.DaskExecutor.launch)
            raise SpecError("Dask is not installed: pip install 'rigc[dask]'", Mark("bake"))
        executor = farm.DaskExecutor(spec, scheduler=scheduler, local_workers=dask_local,
                                     connect_timeout=connect_timeout)
    try:
        done, frames, out, seconds = _run_bake(spec, frame_range, sets, output, chunk,
                                               executor, part_of, kernels, anim, quiet,
                                               assemble)
    finally:
        if executor is not None:
            executor.close()
    if done.other_path:
        other = kernel_name(not done.kernels)
        click.echo(f"note: {len(done.other_path)} parts made with the {other} kernels were "
                   f"recomputed with the {kernel_name(done.kernels)} ones (one bake, one "
                   "path: give every farm job the same --kernels)", err=True)
    if part_of:
        click.echo(f"wrote part {frames[0]:g}:{frames[-1]:g} of {out}")
    else:
        reused = done.resumed
        note = f", {reused} resumed from finished parts" if reused else ""
        click.echo(f"wrote {out} ({len(frames)} frames{note})")
    click.echo(bake_summary(len(frames), done.resumed, seconds), err=True)


def _run_bake(spec, frame_range, sets, output, chunk, executor, part_of, kernels, anim,
              quiet: bool, assemble: bool = False):
    """Load, check and bake (the bake command's body): (plan, frames, output, seconds)."""
    import time

    from rigc.io.bake import bake as run_bake
    from rigc.io.bake import kernel_choice, requested_kernels

    start = time.monotonic()
    program = _load(spec, anim, cached=True)
    frames = frames_option(frame_range, program.frame_range)
    program.check_frames(frames, Mark("--frames"))
    out = Path(part_of or output or Path("out") / (Path(spec).stem + ".npz"))
    if out.suffix != ".npz":
        raise SpecError(f"bake output '{out}' must end in .npz", Mark("-o"))
    _refuse_bake_clobbering(spec, program, anim, out, frames, part_of is not None)
    fast = _fast_option() if kernels is None else requested_kernels(kernels)
    path = kernel_choice(program, len(frames), fast)
    if assemble:
        from rigc.io.farm_plan import check_parts

        check_parts(program, frames, chunk, out, _overrides(sets), path)
    _warn_reach(program, frames, _overrides(sets), fast=path)
    done = run_bake(program, frames, out, _overrides(sets), chunk=chunk, executor=executor,
                    part_of=part_of is not None, progress=False if quiet else None, fast=fast)
    return done, frames, out, time.monotonic() - start


def _refuse_bake_clobbering(spec: str, program, anim, out: Path, frames, part_of: bool) -> None:
    """A bake writes OUT.npz and works in OUT.npz.parts/ (removed when it ends); a farm job
    writes only its part there."""
    from rigc.io.bake import part_path, parts_folder

    folder = parts_folder(out)
    if part_of:
        refuse_program_clobbering(spec, program, [("--part-of", part_path(folder, frames))], anim)
    else:
        refuse_program_clobbering(spec, program, [("-o", out)], anim, folders=[("-o", folder)])


@main.group()
def farm() -> None:
    """Farm bakes run by any scheduler (OpenCue, Deadline, Tractor, a shell loop)."""


@farm.command("plan")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--frames", "frame_range", default=None, metavar="A:B",
              help="Frames to bake, both ends included (default: the spec's range).")
@click.option("--chunk", type=click.IntRange(min=1), required=True,
              help="Frames per job (each writes one part).")
@SET_OPTION
@click.option("--kernels", type=click.Choice(["compiled", "reference"]), default=None,
              help="Evaluation path of every job (default: decided once for the whole "
                   "range, as a bake does, and written into every job).")
@click.option("--bake-output", "bake_output", default=None, type=click.Path(dir_okay=False),
              help="The bake's npz (default out/<stem>.npz); parts go to BAKE_OUTPUT.parts/.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The job list (.json).")
@_guard
def farm_plan(spec, frame_range, chunk, sets, kernels, bake_output, output) -> None:
    """Write the job list of a farm bake of SPEC: one idempotent `rigc bake ... --part-of`
    job per chunk and the assembly job after all of them, each with its full command line
    (absolute paths, the same --kernels). Layout: docs/reference/outputs.md."""
    from rigc.io.atomic import atomic_write_text
    from rigc.io.bake import requested_kernels
    from rigc.io.farm_plan import make_plan

    program = _load(spec, cached=True)
    frames = frames_option(frame_range, program.frame_range)
    program.check_frames(frames, Mark("--frames"))
    out = Path(bake_output or Path("out") / (Path(spec).stem + ".npz"))
    if out.suffix != ".npz":
        raise SpecError(f"bake output '{out}' must end in .npz", Mark("--bake-output"))
    if Path(output).suffix != ".json":
        raise SpecError(f"job list '{output}' must end in .json", Mark("-o"))
    program.resolve_overrides(_overrides(sets))  # an unknown --set fails here, not in a job
    refuse_program_clobbering(spec, program, [("-o", Path(output))])
    plan = make_plan(program, spec, frames, chunk, out, sets,
                     _fast_option() if kernels is None else requested_kernels(kernels))
    atomic_write_text(output, json.dumps(plan, indent=1) + "\n")
    click.echo(f"wrote {output} ({len(plan['jobs']) - 1} part jobs + assembly, "
               f"{plan['kernels']} kernels)")


@main.group()
def golden() -> None:
    """Golden-mesh regression files: update and check."""


def _specs(specs: tuple[str, ...]) -> list[str]:
    if specs:
        return list(specs)
    found = sorted(str(p) for p in Path("specs").glob("*.yaml"))
    if not found:
        raise SpecError("no specs given and none found under specs/", Mark("specs"))
    return found


def _refuse_golden_clobbering(specs, programs, outputs, goldens=()) -> None:
    """Golden commands compile every spec before writing anything: no output may be a file
    any of them reads, nor a golden a check compares with (heat-maps: every one a failing
    mesh could write)."""
    from rigc.io.clobber import program_inputs, refuse_clobbering

    inputs = [i for spec, program in zip(specs, programs) for i in program_inputs(spec, program)]
    refuse_clobbering(outputs, inputs + [("the golden it compares with", g) for g in goldens])


@golden.command("update")
@click.argument("specs", nargs=-1, required=True)
@click.option("--golden-dir", default="golden", show_default=True)
@_guard
def golden_update(specs, golden_dir) -> None:
    """Write golden meshes for each SPEC's test frames (only when a change is intended)."""
    from rigc.io import golden as store

    programs = [_load(spec) for spec in specs]
    _refuse_golden_clobbering(specs, programs, [
        (f"--golden-dir (for {spec})", f)
        for spec in specs for f in store.golden_files(spec, Path(golden_dir))])
    for spec, program in zip(specs, programs):
        folder = store.update(program, spec, Path(golden_dir))
        click.echo(f"updated {folder}")


@golden.command("check")
@click.argument("specs", nargs=-1)
@click.option("--golden-dir", default="golden", show_default=True)
@click.option("--report", default="out/golden_report.json", show_default=True,
              help="Machine-readable report (JSON).")
@_guard
def golden_check(specs, golden_dir, report) -> None:
    """Compare each SPEC (default: all of specs/) with its golden meshes."""
    from rigc.io import golden as store

    specs = _specs(specs)
    programs = [_load(spec) for spec in specs]
    _refuse_golden_clobbering(specs, programs, [("--report", report)] + [
        ("--report (heat-map)", store.heatmap_path(Path(report).parent, spec, m.name))
        for spec, program in zip(specs, programs) for m in program.meshes],
        goldens=[f for spec in specs for f in store.golden_files(spec, Path(golden_dir))])
    checks = []
    for spec, program in zip(specs, programs):
        result = store.check(program, spec, Path(golden_dir), heatmap_dir=Path(report).parent)
        checks.append(result)
        status = "ok" if result.ok else "FAIL"
        notes = "; ".join(n for n in (result.message, result.spec_changed) if n)
        click.echo(f"{status:4} {spec}" + (f": {notes}" if notes else ""))
        for m in result.meshes:
            click.echo(f"     {m.mesh}: {m.message}"
                       + (f"; heat-map: {m.heatmap}" if m.heatmap else ""))
    store.write_report(Path(report), checks)
    failed = [c for c in checks if not c.ok]
    click.echo(f"{len(checks) - len(failed)} passed, {len(failed)} failed; report: {report}")
    if failed:
        sys.exit(1)


from rigc.commands.interchange import COMMANDS  # noqa: E402  (export, import, graph, render)

for _command in COMMANDS:
    main.add_command(_command)

from rigc.commands.schema import schema  # noqa: E402
from rigc.commands.weights import weights  # noqa: E402
from rigc.commands.match import match  # noqa: E402

from rigc.commands.view import view  # noqa: E402

main.add_command(schema)
main.add_command(weights)
main.add_command(match)
main.add_command(view)

if __name__ == "__main__":
    main()
