"""Pictures: the op graph (DOT, and SVG/PNG through Graphviz), contact sheets,
and the heat-map a failing golden check leaves next to its report."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from helpers import ROOT
from tools import needs_tool
from rigc.api import load
from rigc.errors import SpecError
from rigc.io import golden
from rigc.io.graph import program_dot, write_graph
from rigc.io.render import camera_axes, contact_sheet

ARM = ROOT / "specs" / "arm_fk.yaml"


def _png(path, min_bytes=5000) -> np.ndarray:
    from matplotlib.image import imread

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > min_bytes
    return imread(path)


def _not_blank(img: np.ndarray, min_fraction=0.01) -> None:
    rgb = img[..., :3]
    coloured = np.abs(rgb - rgb.mean(axis=2, keepdims=True)).max(axis=2) > 0.05
    assert coloured.mean() > min_fraction  # shaded meshes, not just white and black


def test_dot_has_every_op_and_edge_coloured_by_kind():
    program = load(ARM)
    text = program_dot(program)
    assert text.startswith('digraph "arm_fk" {')
    for op in program.ops:
        assert op.label in text
    kinds = {op.OPCODE for op in program.ops}
    fills = {line.split('fillcolor="')[1][:7] for line in text.splitlines() if "legend_" in line}
    assert len(fills) == len(kinds)
    reads = sum(1 for i, op in enumerate(program.ops) for s in set(op.inputs))
    op_edges = [line for line in text.splitlines() if line.startswith("  op") and " -> op" in line]
    assert 0 < len(op_edges) <= reads


def test_dot_draws_the_skeleton_from_the_rig_description():
    """arm_fk: shoulder -> elbow -> wrist -> hand, each fed by the op writing its world matrix."""
    program = load(ARM)
    text = program_dot(program)
    names = {line.split("[label=")[1].split("\\n")[0].strip('"'): line.split()[0]
             for line in text.splitlines() if line.startswith("    n") and "ellipse" in line}
    assert set(names) == {"shoulder", "elbow", "wrist", "hand"}
    for parent, child in (("shoulder", "elbow"), ("elbow", "wrist"), ("wrist", "hand")):
        assert f"    {names[parent]} -> {names[child]};" in text
    assert text.count("[style=dotted]") == 4


@needs_tool("dot", "render the op graph as SVG and PNG")
def test_graph_svg_and_png_through_graphviz(tmp_path):
    program = load(ROOT / "specs" / "walk_cycle.yaml")
    write_graph(program, tmp_path / "g.svg")
    assert "<svg" in (tmp_path / "g.svg").read_text()
    assert write_graph(program, tmp_path / "g.png") == [tmp_path / "g.png"]
    _not_blank(_png(tmp_path / "g.png"))


def test_graph_without_graphviz_writes_dot_and_says_so(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(SpecError, match="Graphviz 'dot' is not installed"):
        write_graph(load(ARM), tmp_path / "g.png")
    assert (tmp_path / "g.dot").read_text().startswith("digraph")
    assert not (tmp_path / "g.png").exists()


def test_camera_axes_are_a_right_handed_frame():
    for az, el in ((0, 0), (35, 20), (90, 0), (-120, 60)):
        m = camera_axes(az, el)
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(m) == pytest.approx(1.0)
    np.testing.assert_allclose(camera_axes(0, 0), np.eye(3), atol=1e-12)  # front: look down -Z


def test_contact_sheet_png(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    out = tmp_path / "sheet.png"
    res = CliRunner().invoke(main, ["render", str(ROOT / "specs" / "walk_cycle.yaml"),
                                    "--frames", "1,7,13", "-o", str(out)])
    assert res.exit_code == 0, res.output
    img = _png(out)
    assert img.shape[1] > 2 * img.shape[0]  # three panels side by side
    _not_blank(img)
    with pytest.raises(SpecError, match="camera"):
        contact_sheet(load(ARM), [1], tmp_path / "x.png", camera="fisheye")


def test_failing_golden_check_leaves_a_heatmap_beside_its_report(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    program = load(ARM)
    folder = golden.update(program, str(ARM), tmp_path / "golden")
    with np.load(folder / "meshes.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["arm_skin"][4, :40] += 0.5  # a broken vertex block at the 5th test frame
    np.savez(folder / "meshes.npz", **arrays)
    report = tmp_path / "reports" / "golden.json"
    res = CliRunner().invoke(main, ["golden", "check", str(ARM), "--golden-dir",
                                    str(tmp_path / "golden"), "--report", str(report)])
    assert res.exit_code == 1
    picture = tmp_path / "reports" / "arm_fk.arm_skin.heatmap.png"
    assert str(picture) in res.output
    _not_blank(_png(picture))
    ok = golden.check(program, str(ARM), tmp_path / "golden")
    assert ok.meshes[0].heatmap is None  # no picture unless asked for


def test_dot_links_every_skeleton_node_to_its_op_fused_batches_included():
    program = load(ROOT / "specs" / "creature.yaml")
    batches = [op for op in program.ops if op.OPCODE == "transformBatch"]
    assert batches  # the creature's transforms are fused
    text = program_dot(program)
    assert text.count("[style=dotted]") == len(program.rig.skeleton)
    at = next(i for i, op in enumerate(program.ops) if op is batches[0])
    first = program.rig.skeleton.world_slots.index(batches[0].outputs[0])
    assert f"  op{at} -> n{first} [style=dotted];" in text
