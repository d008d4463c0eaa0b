"""`rigc weights export`: a skin cluster's weights to Maya's deformerWeights XML or an npz.

The weights written are the ones skinning uses: the spec's rule (auto,
along, a file, inline) reduced to maxInfluences per vertex and normalised.
An .npz holds `weights` (V, J) in influence order, which `weights: {file:}`
reads back, and `influences` (J,) naming the columns; an .xml is sparse, for
`deformerWeights -import` in Maya or `weights: {file: skin.xml}` here.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import click
import numpy as np

from rigc import slots
from rigc.commands.guard import guard
from rigc.errors import Mark, SpecError


@click.group("weights")
def weights() -> None:
    """Skin weights in and out of rigc (Maya deformerWeights XML, npz)."""


@weights.command("export")
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--deformer", required=True, help="The skin cluster's name (default "
              "<mesh>_skinCluster).")
@click.option("-o", "--output", required=True, help="File: .xml (deformerWeights) or .npz.")
@guard
def export_weights(spec: str, deformer: str, output: str) -> None:
    """Write the weights SPEC's skin cluster DEFORMER skins with."""
    from rigc.api import load
    from rigc.io.atomic import atomic_save_npz, atomic_write_bytes
    from rigc.io.deformer_weights import to_xml

    out = Path(output)
    suffix = out.suffix.lower()
    if suffix not in (".xml", ".npz"):
        raise SpecError(f"cannot tell the format of '{out}': use .xml or .npz", Mark("-o"))
    data = skin_weights(load(spec), deformer)
    if suffix == ".npz":
        atomic_save_npz(out, {"weights": data.weights,
                              "influences": np.array(data.influences, dtype=str)})
    else:
        atomic_write_bytes(out, to_xml(data, out.name))
    v, j = data.weights.shape
    click.echo(f"wrote {out} ({v} vertices, {j} influences of {deformer})")


def skin_weights(program, deformer: str):
    """The named skin cluster's weights as a DeformerWeights (points: the mesh as built)."""
    from rigc.io.deformer_weights import DeformerWeights

    skins = {d.name: (m.name, program.ops[d.op]) for m in program.rig.meshes
             for d in m.deformers if d.kind == "skinCluster"}
    if deformer not in skins:
        close = difflib.get_close_matches(deformer, list(skins), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else \
            f" (it has {', '.join(sorted(skins)) or 'none'})"
        raise SpecError(f"the spec has no skin cluster '{deformer}'{hint}", Mark("--deformer"))
    mesh, op = skins[deformer]
    node_of = {slot: name for name, slot in program.transforms.items()}
    rest = slots.points(mesh, 0)  # the mesh as built, before any deformer
    points = None
    if any(rest in o.outputs for o in program.ops):
        frame = np.array([program.frame_range[0]])
        points = np.asarray(program.evaluate_slots(frame, [rest], {})[rest]).reshape(-1, 3)
    return DeformerWeights(deformer=deformer, shape=mesh,
                           influences=tuple(node_of[s] for s in op.influence_slots()),
                           weights=op.dense_weights(), points=points)
