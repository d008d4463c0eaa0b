"""Drawings of the evaluation DAG: one box per op, an edge per slot read; beside it the
rig's skeleton from the program's rig description (one ellipse per node with its
kind, an edge from parent to child, and a dotted edge from the op computing the
node's world matrix, fused batches included).

DOT text is always written (no dependency); SVG and PNG are rendered by
Graphviz's `dot` (Debian package graphviz) when it is on PATH. Boxes are
coloured by op kind, with a legend.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from rigc.errors import Mark, SpecError
from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_write_bytes, atomic_write_text

PALETTE = ("#8dd3c7", "#ffffb3", "#bebada", "#fb8072", "#80b1d3", "#fdb462", "#b3de69",
           "#fccde5", "#d9d9d9", "#bc80bd", "#ccebc5", "#ffed6f")
FORMATS = (".dot", ".gv", ".svg", ".png")


def kind_colours(program: Program) -> dict[str, str]:
    """Op kind -> fill colour, in order of first appearance (stable for a program)."""
    kinds: list[str] = []
    for op in program.ops:
        if op.OPCODE not in kinds:
            kinds.append(op.OPCODE)
    return {k: PALETTE[i % len(PALETTE)] for i, k in enumerate(kinds)}


def program_dot(program: Program) -> str:
    """The op DAG as Graphviz DOT text."""
    colours = kind_colours(program)
    producer = {s: i for i, op in enumerate(program.ops) for s in op.outputs}
    lines = [f"digraph {json.dumps(program.name)} {{", "  rankdir=LR;",
             '  node [shape=box, style="rounded,filled", fontname="Helvetica", fontsize=10];',
             '  edge [color="#777777", arrowsize=0.6];']
    for i, op in enumerate(program.ops):
        label = json.dumps(f"{op.label}\n[{op.OPCODE}]")
        lines.append(f'  op{i} [label={label}, fillcolor="{colours[op.OPCODE]}"];')
    edges = sorted({(producer[s], i) for i, op in enumerate(program.ops) for s in op.inputs
                    if s in producer})
    lines += [f"  op{a} -> op{b};" for a, b in edges]
    lines += _skeleton_dot(program, producer)
    lines.append('  subgraph cluster_legend { label="op kinds"; fontname="Helvetica";')
    for k, c in colours.items():
        lines.append(f'    legend_{k} [label={json.dumps(k)}, fillcolor="{c}"];')
    lines += ["  }", "}"]
    return "\n".join(lines) + "\n"


def graph_files(path: str | Path) -> list[Path]:
    """Every file write_graph(path) may write: path, and for .svg/.png without Graphviz the
    DOT text beside it."""
    path = Path(path)
    if path.suffix.lower() in (".svg", ".png") and shutil.which("dot") is None:
        return [path, path.with_suffix(".dot")]
    return [path]


def _skeleton_dot(program: Program, producer: dict[str, int]) -> list[str]:
    """The skeleton cluster: node n<i> per transform, parent -> child, op -> node."""
    sk = program.rig.skeleton
    if not len(sk):
        return []
    lines = ['  subgraph cluster_skeleton { label="skeleton"; fontname="Helvetica";']
    for i, name in enumerate(sk.names):
        label = json.dumps(f"{name}\n({sk.kinds[i]})")
        lines.append(f'    n{i} [label={label}, shape=ellipse, fillcolor="#ffffff"];')
    lines += [f"    n{p} -> n{i};" for i, p in enumerate(sk.parents) if p >= 0]
    lines.append("  }")
    lines += [f"  op{producer[slot]} -> n{i} [style=dotted];"
              for i, slot in enumerate(sk.world_slots) if slot in producer]
    return lines


def write_graph(program: Program, path: str | Path) -> list[Path]:
    """Write the DAG to path (.dot/.gv, or .svg/.png through Graphviz). Returns files written.

    For .svg/.png without Graphviz the DOT text is written beside the target
    (same name, .dot) and a SpecError says how to get the picture.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise SpecError(f"graph output '{path}' must end in .dot, .svg or .png", Mark("-o"))
    text = program_dot(program)
    if suffix in (".dot", ".gv"):
        atomic_write_text(path, text)
        return [path]
    dot = shutil.which("dot")
    if dot is None:
        fallback = path.with_suffix(".dot")
        atomic_write_text(fallback, text)
        raise SpecError(f"Graphviz 'dot' is not installed, so no {suffix[1:].upper()} was drawn; "
                        f"wrote {fallback} instead (install Graphviz, e.g. 'apt-get install "
                        "graphviz', or ask for a .dot file)", Mark("-o"))
    proc = subprocess.run([dot, f"-T{suffix[1:]}"], input=text.encode(), capture_output=True,
                          timeout=300)
    if proc.returncode != 0 or not proc.stdout:
        raise SpecError(f"Graphviz 'dot' failed: {proc.stderr.decode(errors='replace').strip()}",
                        Mark("-o"))
    atomic_write_bytes(path, proc.stdout)
    return [path]
