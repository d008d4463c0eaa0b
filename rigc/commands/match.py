"""`rigc match`: the animation layer that makes an IK/FK or space switch seamless.

The layer is written in the `--anim` format (rigc.io.match_layer), then checked on the
rig with it applied (rigc.io.match for chains, rigc.io.space_match for spaces): the
command prints the residual and exits 1 (the layer is still written) when it is above
the match's tolerance.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from rigc.bounds import frames_option
from rigc.commands.guard import guard
from rigc.errors import Mark, RigcError, SpecError


def _frames(frame: float | None, frame_range: str | None, program) -> np.ndarray:
    """The matched frames: --frame N or every whole frame of --frames A:B, inside the
    spec's frame range."""
    if (frame is None) == (frame_range is None):
        raise SpecError("give one of --frame N or --frames A:B", Mark("--frame"))
    if frame is not None:
        frames, option = np.array([float(frame)]), "--frame"
    else:
        frames, option = frames_option(frame_range, program.frame_range), "--frames"
    program.check_frames(frames, Mark(option))
    lo, hi = program.frame_range
    outside = frames[(frames < lo) | (frames > hi)]
    if outside.size:
        raise SpecError(f"frame {outside[0]:g} is outside the spec's frame range {lo:g}:{hi:g}",
                        Mark(option))
    return frames


@click.command()
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--frame", type=float, default=None, help="The frame to match at.")
@click.option("--frames", "frame_range", default=None, metavar="A:B",
              help="Match every whole frame of A:B instead (e.g. bake IK to FK).")
@click.option("--chain", default=None, metavar="HANDLE",
              help="The IK handle whose ikBlend switch to match.")
@click.option("--space", default=None, metavar="NODE", help="The space-switched node.")
@click.option("--to", "to", required=True, metavar="fk|ik|SPACE",
              help="With --chain: the side to key (fk: FK joints take the IK pose; ik: the "
                   "handle, pole and twist take the FK pose). With --space: the space to "
                   "switch to.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The animation layer to write (.yaml; use it as --anim).")
@click.option("--anim", default=None, type=click.Path(dir_okay=False),
              help="The animation layer (.yaml) to match on; its curves are carried into "
                   "the output, which replaces it.")
@guard
def match(spec, frame, frame_range, chain, space, to, output, anim) -> None:
    """Write the keys that make an IK/FK switch (--chain) or a space switch (--space) of
    SPEC seamless at --frame N (or at every frame of --frames A:B), as an animation layer
    to use with --anim.

    The layer is then checked on the rig with it applied and the residual printed: exit 1
    (the layer is still written) when it is above the match's tolerance, 1e-6 x the chain
    length for IK/FK (1e-3 for --to ik of longer and spline chains, which cannot reproduce
    every FK pose), 1e-9 (relative) for a space switch."""
    from rigc.api import animation_layer, load
    from rigc.io.clobber import refuse_program_clobbering
    from rigc.io.match_layer import refuse_quaternion_keys, rig_curves, write_layer

    if (chain is None) == (space is None):
        raise SpecError("give one of --chain HANDLE or --space NODE", Mark("--chain"))
    if Path(spec).suffix not in (".yaml", ".yml"):
        raise SpecError(f"rigc match keys a spec's animation: '{spec}' is not a spec (.yaml)",
                        Mark(spec))
    if Path(output).suffix not in (".yaml", ".yml"):
        raise SpecError(f"the layer '{output}' must end in .yaml", Mark("-o"))
    layer = animation_layer(anim) if anim is not None else None
    program = load(spec, anim=layer)
    refuse_program_clobbering(spec, program, [("-o", output)], anim)
    frames = _frames(frame, frame_range, program)
    curves, layered, quaternion = rig_curves(spec, program, anim)
    at = f"frame {frames[0]:g}" if len(frames) == 1 else f"frames {frames[0]:g}:{frames[-1]:g}"
    if chain is not None:
        done, check = _chain(program, chain, to, frames, curves)
        what = f"{chain} to {to.upper()} at {at}"
    else:
        done, check = _space(program, space, to, frames, curves)
        what = f"{space} to space {to} at {at}"
    refuse_quaternion_keys(done.addresses, quaternion, Mark("--chain" if chain else "--space"))
    kept = layered | set(done.addresses)  # the spec's other curves stay the spec's
    write_layer(output, {a: c for a, c in curves.items() if a in kept}, f"rigc match: {what}")
    keys = len(done.addresses)
    click.echo(f"wrote {output}: {what}, {keys} attribute{'s' * (keys != 1)} keyed")
    if done.note:
        click.echo(f"note: {done.note}")
    residual, tolerance, message = check(load(spec, anim=animation_layer(output)))
    click.echo(message)
    if not residual <= tolerance:
        raise RigcError(f"the match is off by {residual:.3g}, above its tolerance "
                        f"{tolerance:.3g} (the layer is written)", Mark("--to"))


def _chain(program, handle, to, frames, curves):
    from rigc.io import match as m

    op = m.handle_op(program, handle)
    if to not in ("fk", "ik"):
        raise SpecError(f"--to with --chain is fk or ik, not '{to}'", Mark("--to"))
    done = (m.to_fk if to == "fk" else m.to_ik)(program, op, frames, curves)

    def check(after):
        residual = m.flip_residual(after, handle, frames, done.length)
        return residual, done.tolerance, (
            f"flipping {handle}.ikBlend changes a world matrix by {residual:.3g} "
            f"(tolerance {done.tolerance:.3g}: {done.tolerance / done.length:g} x the chain "
            f"length {done.length:.4g})")
    return done, check


def _space(program, node, to, frames, curves):
    from rigc.io import space_match as s

    op = s.switch_op(program, node)
    done, jump = s.to_space(program, op, to, frames, curves)

    def check(after):
        residual = s.switch_residual(after, program, node, frames)
        return residual, done.tolerance, (
            f"switching without these keys would move {node} by {jump:.3g}; with them its "
            f"world matrix changes by {residual:.3g} (relative; tolerance {done.tolerance:g})")
    return done, check
