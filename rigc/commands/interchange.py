"""`rigc export | import | graph | render`: interchange formats and pictures.

Thin click commands over rigc.io; every heavy dependency (pygltflib,
usd-core, bvhio, matplotlib) is imported only by the command that needs it.
"""

from __future__ import annotations

from pathlib import Path

import click

from rigc.bounds import frames_option
from rigc.commands.guard import guard
from rigc.errors import Mark, SpecError
from rigc.io.clobber import refuse_program_clobbering

EXPORT_FORMATS = {".glb": "gltf", ".gltf": "gltf", ".usda": "usd", ".usdc": "usd", ".usd": "usd",
                  ".mdd": "mdd", ".obj": "obj", ".ply": "ply"}


def _frames(text: str | None, program):
    """'A:B' (both ends, step 1), 'f1,f2,...', or the spec's range."""
    import numpy as np

    if text is None or ":" in text:
        return frames_option(text, program.frame_range)
    try:
        values = np.array([float(x) for x in text.split(",") if x.strip()])
    except ValueError as exc:
        raise SpecError(str(exc), Mark("--frames")) from None
    if values.size == 0 or not np.isfinite(values).all():
        raise SpecError(f"--frames '{text}' names no finite frame", Mark("--frames"))
    return values


def _load(spec: str):
    from rigc.api import load

    return load(spec)


@click.command("export")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True,
              help="File: .glb/.gltf, .usda/.usdc/.usd, .mdd (+ rest .obj), .obj/.ply sequence.")
@click.option("--format", "fmt", type=click.Choice(sorted(set(EXPORT_FORMATS.values()))),
              default=None, help="Format (default: from the output's extension).")
@click.option("--frames", "frame_range", default=None, metavar="A:B",
              help="Frames to export (default: the spec's range).")
@click.option("--bake-deformers", is_flag=True,
              help="glTF/USD: bake what a linear skin cannot carry into per-frame morph targets.")
@guard
def export(spec: str, output: str, fmt: str | None, frame_range: str | None,
           bake_deformers: bool) -> None:
    """Export SPEC's evaluated animation to glTF, USD, MDD or a mesh sequence."""
    out = Path(output)
    fmt = fmt or EXPORT_FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise SpecError(f"cannot tell the format of '{out}': use an extension of "
                        f"{', '.join(EXPORT_FORMATS)} or --format", Mark("-o"))
    program = _load(spec)
    frames = _frames(frame_range, program)
    out = _export_path(out, fmt)
    refuse_program_clobbering(spec, program, _export_files(program, frames, out, fmt))
    program.check_frames(frames, Mark("--frames"))
    written: list[Path]
    lossy: list[str] = []
    if fmt in ("gltf", "usd"):
        from rigc.io.rigview import rig_export

        rig = rig_export(program, frames, bake_deformers=bake_deformers)
        if fmt == "gltf":
            from rigc.io.gltf_export import export_gltf

            export_gltf(rig, out)
        else:
            from rigc.io.usd_export import export_usd

            export_usd(rig, out)
        written, lossy = [out], rig.lossy
    elif fmt == "mdd":
        from rigc.io.mdd import export_mdd

        written = export_mdd(program, frames, out)
    else:
        from rigc.io.sequence import export_sequence

        written = export_sequence(program, frames, out)
    if lossy:
        click.echo("lossy export:", err=True)
        for line in lossy:
            click.echo(f"  - {line}", err=True)
    shown = ", ".join(str(w) for w in written[:4]) + (
        f" ... ({len(written)} files)" if len(written) > 4 else "")
    click.echo(f"wrote {shown} ({len(frames)} frames)")


def _export_path(out: Path, fmt: str) -> Path:
    """The output as the exporter names it: a glTF/USD output keeps an extension of its
    format (else .glb/.usdc), an MDD or mesh sequence takes the format's."""
    keep = {"gltf": (".glb", ".gltf"), "usd": (".usda", ".usdc", ".usd")}.get(fmt, ())
    if out.suffix.lower() in keep:
        return out
    return out.with_suffix({"gltf": ".glb", "usd": ".usdc"}.get(fmt, "." + fmt))


def _export_files(program, frames, out: Path, fmt: str) -> list[tuple[str, Path]]:
    """Every file `export` writes, with the option that named it: one glTF/USD file, an .mdd
    and its rest .obj per mesh, or one mesh file per mesh and frame."""
    if fmt == "mdd":
        from rigc.io.mdd import mdd_paths

        return [x for mdd, obj in mdd_paths(program, out)
                for x in (("-o", mdd), ("-o (rest mesh)", obj))]
    if fmt in ("obj", "ply"):
        from rigc.io.sequence import sequence_paths

        return [("-o", p) for paths in sequence_paths(program, frames, out) for p in paths]
    return [("-o", out)]


@click.command("import")
@click.argument("source", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, help="Spec to write (.yaml); mesh and weights "
              "files go beside it.")
@click.option("--clip", default=None, help="glTF: the animation to import by name (default: "
              "the first).")
@click.option("--fps", type=float, default=None,
              help="Frames per second: a key at t seconds lands on frame t * fps (default: 24 "
              "for glTF; for USD the stage's timeCodesPerSecond, so frames are time codes).")
@click.option("--resample", is_flag=True,
              help="glTF: key every whole frame and key time (sampled as glTF does), rotations "
              "as Euler curves, for tools that want Euler channels. Without it each "
              "animated rotation is one quaternion curve (rotateInterpolation: quaternion), "
              "exact at any time.")
@click.option("--allow-outside", is_flag=True,
              help="Read buffers (glTF) or layers (USD) named by absolute paths or outside the "
              "file's folder.")
@click.option("--anim-file/--inline-anim", "anim_file", default=None,
              help="Put the clip's keys in a curve file beside the spec (<stem>.anim.npz) or "
              "inline in it (default: inline up to 20,000 keys, else the file).")
@guard
def import_(source: str, output: str, clip: str | None, fps: float | None, resample: bool,
            allow_outside: bool, anim_file: bool | None) -> None:
    """Turn a skinned, animated glTF (.gltf/.glb) or UsdSkel scene (.usda/.usdc/.usd) into a
    rigc spec."""
    suffix = Path(source).suffix.lower()
    anim_keys = {None: "auto", True: "file", False: "inline"}[anim_file]
    if suffix in (".usda", ".usdc", ".usd"):
        from rigc.io.usd_import import import_usd

        for flag, given in (("--clip", clip is not None), ("--resample", resample)):
            if given:
                raise SpecError(f"{flag} is for glTF files; a USD stage has one animation, "
                                "keyed at its time samples", Mark(flag))
        report = import_usd(source, output, fps=fps, allow_outside=allow_outside,
                            anim_keys=anim_keys)
    elif suffix in (".gltf", ".glb"):
        from rigc.io.gltf_import import import_gltf

        report = import_gltf(source, output, clip=clip, fps=24.0 if fps is None else fps,
                             resample=resample, allow_outside=allow_outside,
                             anim_keys=anim_keys)
    else:
        raise SpecError(f"'{source}': rigc imports glTF (.gltf, .glb) and USD (.usda, .usdc, "
                        ".usd); for BVH motion use '--anim FILE.bvh' on pose/bake", Mark(source))
    for note in report.notes:
        click.echo(f"note: {note}", err=True)
    click.echo("wrote " + ", ".join(str(f) for f in report.files))


@click.command("graph")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("-o", "--output", default=None, help=".dot, .svg or .png (default out/<stem>.dot).")
@guard
def graph(spec: str, output: str | None) -> None:
    """Draw SPEC's evaluation DAG (ops coloured by kind)."""
    from rigc.io.graph import graph_files, write_graph

    program = _load(spec)
    out = Path(output or Path("out") / (Path(spec).stem + ".dot"))
    refuse_program_clobbering(spec, program, [("-o", f) for f in graph_files(out)])
    written = write_graph(program, out)
    click.echo(f"wrote {', '.join(str(w) for w in written)} ({len(program.ops)} ops)")


@click.command("render")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--frames", "frame_list", default=None, metavar="F1,F2,...|A:B",
              help="Frames to show (default: first, middle and last of the spec's range).")
@click.option("--camera", default="three-quarter", show_default=True,
              help="front, side, top, three-quarter, or AZIMUTH,ELEVATION in degrees.")
@click.option("-o", "--output", default=None, help="PNG (default out/<stem>.sheet.png).")
@click.option("--hide", multiple=True, metavar="MESH",
              help="Leave out the meshes this name or pattern (body_*) matches; repeatable.")
@click.option("--size", default=None, metavar="W,H", help="Picture size in pixels.")
@click.option("--skeleton", is_flag=True, help="Draw each node's bone to its parent over the "
              "meshes.")
@click.option("--handles", is_flag=True, help="Draw each IK handle (a green square) and its pole "
              "(a magenta diamond, with a line to the chain's mid joint) over the meshes.")
@guard
def render(spec: str, frame_list: str | None, camera: str, output: str | None,
           hide: tuple[str, ...], size: str | None, skeleton: bool, handles: bool) -> None:
    """A contact sheet (PNG) of SPEC's meshes posed at several frames."""
    import numpy as np

    from rigc.io.render import contact_sheet

    pixels = _size(size)
    program = _load(spec)
    if frame_list is None:
        a, b = program.frame_range
        frames = np.unique([a, float(np.floor((a + b) / 2)), b])
    else:
        frames = _frames(frame_list, program)
    if len(frames) > 64:
        raise SpecError(f"{len(frames)} frames is too many panels for one sheet (at most 64)",
                        Mark("--frames"))
    out = Path(output or Path("out") / (Path(spec).stem + ".sheet.png"))
    refuse_program_clobbering(spec, program, [("-o", out)])
    contact_sheet(program, frames, out, camera=camera, hide=hide, size=pixels,
                  skeleton=skeleton, handles=handles)
    click.echo(f"wrote {out} ({len(frames)} frames)")


def _size(text: str | None) -> tuple[int, int] | None:
    """--size 'W,H': whole pixels, each 64 to 8192."""
    if text is None:
        return None
    try:
        w, h = (int(x) for x in text.split(","))
    except ValueError:
        raise SpecError(f"--size '{text}' is not W,H in whole pixels (e.g. 1600,900)",
                        Mark("--size")) from None
    if not (64 <= w <= 8192 and 64 <= h <= 8192):
        raise SpecError(f"--size {w},{h}: each side must be 64 to 8192 pixels", Mark("--size"))
    return w, h


COMMANDS = (export, import_, graph, render)
