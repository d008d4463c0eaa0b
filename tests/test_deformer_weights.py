"""Maya deformerWeights XML in (weights: {file: skin.xml}) and out (rigc weights export).

The fixture is written by hand with sparse points and a default value, so the
dense weights it means are known without rigc: column a is 0.25 everywhere but
vertex 0 (1.0) and vertex 5 (0.0); column b is 0 but vertices 1-4 (0.75) and 5 (1.0).
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from rigc.api import load
from rigc.cli import main
from rigc.commands.weights import skin_weights
from rigc.errors import Mark, SpecError
from rigc.io.deformer_weights import read_xml

EXPECTED = np.array([[1.0, 0.0], [0.25, 0.75], [0.25, 0.75], [0.25, 0.75], [0.25, 0.75],
                     [0.0, 1.0]])

SPEC = """\
rigc: 1
name: wfile
joints:
  - {{name: a}}
  - {{name: b, parent: a, translate: [1, 0, 0]}}
  - {{name: c, parent: b, translate: [1, 0, 0]}}
meshes:
  - {{name: sheet, grid: {{size: [2, 1], divisions: [2, 1], plane: xy}}}}
deformers:
  - {{type: skinCluster, mesh: sheet, influences: [a, b, c], weights: {weights},
     maxInfluences: {max_influences}}}
"""


def fixture(shape_size=6, extra="", second_layer="0", source_b="b", shape=True):
    shape_xml = (f'  <shape name="sheetShape" group="3" stride="3" size="{shape_size}" '
                 f'max="{shape_size}">\n  </shape>\n') if shape else ""
    return textwrap.dedent("""\
        <?xml version="1.0"?>
        <deformerWeight>
          <headerInfo fileName="skin.xml" worldMatrix="1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"/>
        """) + shape_xml + textwrap.dedent(f"""\
          <weights deformer="skinCluster1" source="a" shape="sheetShape" layer="0" defaultValue="0.250" size="2" max="5">
            <point index="0" value="1.000"/>
            <point index="5" value="0"/>
          </weights>
          <weights deformer="skinCluster1" source="{source_b}" shape="sheetShape" layer="{second_layer}" defaultValue="0.000" size="5" max="5">
            <point index="1" value="0.75"/>
            <point index="2" value="0.75"/>
            <point index="3" value="0.75"/>
            <point index="4" value="0.75"/>
            <point index="5" value="1"/><!--extra-->
          </weights>
        </deformerWeight>
        """).replace("<!--extra-->", extra)


def write_rig(tmp_path: Path, xml: str, weights="{file: skin.xml}", max_influences=4) -> Path:
    (tmp_path / "skin.xml").write_text(xml)
    spec = tmp_path / "rig.yaml"
    spec.write_text(SPEC.format(weights=weights, max_influences=max_influences))
    return spec


def build_error(spec: Path) -> str:
    result = CliRunner().invoke(main, ["build", str(spec), "-o", str(spec.parent / "out")])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.stderr
    assert not (spec.parent / "out").exists()
    return result.stderr.splitlines()[0]


def test_hand_written_file_reads_as_the_weights_it_means(tmp_path):
    path = tmp_path / "skin.xml"
    path.write_text(fixture())
    data = read_xml(path, "skin.xml", Mark("skin.xml"))
    assert data.influences == ("a", "b") and data.deformer == "skinCluster1"
    np.testing.assert_array_equal(data.weights, EXPECTED)


def test_spec_skins_with_the_file_and_c_gets_nothing(tmp_path):
    program = load(write_rig(tmp_path, fixture()))
    assert len(program.meshes[0].faces) and program.meshes[0].vertex_count == 6
    dense = skin_weights(program, "sheet_skinCluster").weights
    np.testing.assert_allclose(dense, np.column_stack([EXPECTED, np.zeros(6)]), atol=1e-15)


def test_two_layers_are_refused_at_the_second(tmp_path):
    first = build_error(write_rig(tmp_path, fixture(second_layer="1")))
    # the second <weights> element is on line 10 of the fixture, column 3
    assert first.startswith(f"{tmp_path / 'skin.xml'}:10:3: error: ")
    assert "holds 2 layers ('0' and '1'): rigc reads one layer" in first


def test_vertex_count_from_the_shape_must_match(tmp_path):
    first = build_error(write_rig(tmp_path, fixture(shape_size=7)))
    assert re.match(rf"^{re.escape(str(tmp_path / 'skin.xml'))}:4:3: error: ", first), first
    assert "holds weights for 7 vertices; mesh 'sheet' of skin cluster " \
           "'sheet_skinCluster' has 6" in first


def test_vertex_count_from_the_largest_index_without_a_shape(tmp_path):
    extra = '\n    <point index="9" value="0.5"/>'
    first = build_error(write_rig(tmp_path, fixture(shape=False, extra=extra)))
    assert "holds weights for 10 vertices" in first
    assert first.startswith(f"{tmp_path / 'skin.xml'}:8:3: error: ")  # b's <weights>


def test_a_source_that_is_not_an_influence_gets_a_suggestion(tmp_path):
    first = build_error(write_rig(tmp_path, fixture(source_b="bb")))
    assert first.startswith(f"{tmp_path / 'skin.xml'}:10:3: error: ")
    assert "weights 'bb', which is not an influence of skin cluster 'sheet_skinCluster' " \
           "(did you mean 'b'?)" in first


@pytest.mark.parametrize("text, fragment", [
    ('<?xml version="1.0"?>\n<!DOCTYPE d [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;">]>\n'
     '<deformerWeight>&b;</deformerWeight>', "declares a DTD or entities"),
    ('<deformerWeight>\n  <weights source="a">\n', "is not well-formed XML"),
    ('<skin/>', "has a <deformerWeight> root, not <skin>"),
    ('<deformerWeight><weights source="a"><point index="0" value="-0.5"/></weights>'
     '</deformerWeight>', "skin weight value -0.5 is negative"),
    ('<deformerWeight><weights source="a"><point index="0" value="nan"/></weights>'
     '</deformerWeight>', "value 'nan' is not a finite number"),
    ('<deformerWeight><weights source="a"><point index="1" value="1"/>'
     '<point index="1" value="1"/></weights></deformerWeight>', "point index 1 appears twice"),
])
def test_bad_files_are_located_errors(tmp_path, text, fragment):
    first = build_error(write_rig(tmp_path, text))
    assert first.startswith(str(tmp_path / "skin.xml")) and fragment in first, first


def test_xml_round_trip_through_the_spec(tmp_path):
    """Normalised, at most maxInfluences per vertex: XML -> spec -> XML gives them back."""
    spec = write_rig(tmp_path, fixture())
    out = tmp_path / "again.xml"
    result = CliRunner().invoke(main, ["weights", "export", str(spec), "--deformer",
                                       "sheet_skinCluster", "-o", str(out)])
    assert result.exit_code == 0, result.output
    again = read_xml(out, "again.xml", Mark("again.xml"))
    assert again.influences == ("a", "b", "c")
    np.testing.assert_allclose(again.weights[:, :2], EXPECTED, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(again.weights[:, 2], 0.0)
    # the rest points are written too: the 2 x 1 grid in the xy plane, 3 x 2 vertices
    xs, ys = np.sort(np.unique(again.points[:, 0])), np.sort(np.unique(again.points[:, 1]))
    np.testing.assert_allclose(xs, [-1, 0, 1]), np.testing.assert_allclose(ys, [-0.5, 0.5])
    # and the file reads back into a spec as the same weights
    (tmp_path / "skin.xml").write_text(out.read_text())
    np.testing.assert_allclose(skin_weights(load(spec), "sheet_skinCluster").weights[:, :2],
                               EXPECTED, atol=1e-15)


def test_weights_beyond_max_influences_and_unnormalised_rows(tmp_path):
    """Documented: a vertex keeps its maxInfluences largest weights, renormalised to sum 1."""
    spec = write_rig(tmp_path, fixture(), max_influences=1)
    dense = skin_weights(load(spec), "sheet_skinCluster").weights
    np.testing.assert_array_equal(dense[:, :2], [[1, 0], [0, 1], [0, 1], [0, 1], [0, 1], [0, 1]])
    doubled = fixture().replace('value="0.75"', 'value="1.5"').replace('"0.250"', '"0.5"')
    doubled = doubled.replace('<point index="0" value="1.000"/>', '<point index="0" value="2"/>')
    doubled = doubled.replace('<point index="5" value="1"/>', '<point index="5" value="2"/>')
    spec = write_rig(tmp_path, doubled)
    dense = skin_weights(load(spec), "sheet_skinCluster").weights
    np.testing.assert_allclose(dense[:, :2], EXPECTED, atol=1e-15)  # twice the weights, same rig


def test_npz_and_xml_exports_are_equal_and_the_npz_reads_back(tmp_path):
    root = Path(__file__).parents[1]
    runner = CliRunner()
    for suffix in ("xml", "npz"):
        result = runner.invoke(main, ["weights", "export", str(root / "specs/walk_cycle.yaml"),
                                      "--deformer", "leg_L_skinCluster", "-o",
                                      str(tmp_path / f"leg.{suffix}")])
        assert result.exit_code == 0, result.output
    xml = read_xml(tmp_path / "leg.xml", "leg.xml", Mark("leg.xml"))
    with np.load(tmp_path / "leg.npz") as npz:
        weights, influences = npz["weights"], tuple(npz["influences"])
    assert xml.influences == influences == ("hip_L", "knee_L", "ankle_L")
    np.testing.assert_array_equal(xml.weights, weights)
    assert weights.shape == (130, 3)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=0, atol=1e-12)


def test_export_errors(tmp_path):
    root = Path(__file__).parents[1]
    runner = CliRunner()
    bad = runner.invoke(main, ["weights", "export", str(root / "specs/walk_cycle.yaml"),
                               "--deformer", "leg_skinCluster", "-o", str(tmp_path / "w.xml")])
    assert bad.exit_code == 2 and "--deformer: error: the spec has no skin cluster " \
        "'leg_skinCluster' (did you mean" in bad.stderr
    bad = runner.invoke(main, ["weights", "export", str(root / "specs/walk_cycle.yaml"),
                               "--deformer", "leg_L_skinCluster", "-o", str(tmp_path / "w.txt")])
    assert bad.exit_code == 2 and "use .xml or .npz" in bad.stderr
    assert not list(tmp_path.iterdir())


def test_read_xml_missing_file_is_located():
    with pytest.raises(SpecError, match="file 'nope.xml' not found"):
        read_xml(Path("/nonexistent/nope.xml"), "nope.xml", Mark("rig.yaml", 3, 4))
