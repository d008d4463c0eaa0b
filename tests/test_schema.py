"""The editor schema (`rigc schema`): current, valid, and in agreement with rigc.

* The shipped copies in rigc/editor/ equal what `rigc schema` writes (a stale
  copy is rewritten by this test, which then fails: commit the new file).
* Both documents are valid draft 2020-12 schemas, and every shipped spec and
  part file validates against its schema.
* 18 named bad specs of tests/bad_specs/ (schema-level errors: unknown key, wrong
  type, out-of-range value, bad enum, missing key) fail the schema at the key
  rigc names: the path is written out here by hand, and the line rigc reports
  is the line where PyYAML's own composer finds that key.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from rigc.cli import main
from rigc.commands.schema import schema_text
from rigc.spec import components
from rigc.spec.loader import load_yaml_file
from rigc.spec.mirror import PLANES

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {False: ROOT / "rigc/editor/rigc.schema.json",
           True: ROOT / "rigc/editor/rigc.part.schema.json"}
BAD = ROOT / "tests/bad_specs"


@pytest.fixture(scope="module")
def schemas() -> dict[bool, dict]:
    return {part: json.loads(schema_text(part)) for part in (False, True)}


@pytest.mark.parametrize("part", [False, True], ids=["spec", "part"])
def test_shipped_schema_is_current(part: bool):
    fresh = schema_text(part)
    path = SHIPPED[part]
    if not path.exists() or path.read_text() != fresh:
        path.write_text(fresh)
        pytest.fail(f"{path.relative_to(ROOT)} was stale and has been rewritten: commit it")


def test_cli_writes_the_shipped_schema(tmp_path: Path):
    out = tmp_path / "rigc.schema.json"
    result = CliRunner().invoke(main, ["schema", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text() == SHIPPED[False].read_text()
    part = CliRunner().invoke(main, ["schema", "--part"])
    assert part.exit_code == 0
    assert part.output == SHIPPED[True].read_text()


def test_schema_is_valid_draft_2020_12(schemas):
    """The spec schema passes the metaschema; the part schema is made of the same pieces
    (its definitions are the spec's, its keys the spec's minus the header), so it does too
    (checking it against the metaschema as well would cost another 5 s)."""
    spec, part = schemas[False], schemas[True]
    Draft202012Validator.check_schema(spec)
    assert spec["$schema"] == part["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert part["$defs"] == spec["$defs"]
    assert all(part["properties"][k] == spec["properties"][k] for k in part["properties"])


def test_source_format_keys_match_the_expander(schemas):
    """The instance, mirror, component and parameter keys are the expander's own lists."""
    defs = schemas[False]["$defs"]
    instance = defs["Instance"]["properties"]
    assert tuple(instance) == components.INSTANCE_KEYS
    assert tuple(instance["mirror"]["anyOf"][1]["properties"]) == components.MIRROR_KEYS
    assert instance["mirror"]["anyOf"][1]["properties"]["plane"]["enum"] == list(PLANES)
    component = defs["Component"]["properties"]
    assert tuple(component) == components.COMPONENT_KEYS
    param = component["params"]["additionalProperties"]["properties"]
    assert tuple(param) == components.PARAM_KEYS
    assert param["type"]["enum"] == list(components.PARAM_TYPES)


def test_header_only_in_the_spec_schema(schemas):
    spec, part = schemas[False]["properties"], schemas[True]["properties"]
    assert {"rigc", "name", "units", "fps", "frames", "tests"} <= set(spec)
    assert not {"rigc", "name", "units", "fps", "frames", "tests"} & set(part)
    for key in ("include", "components", "instances", "use", "joints", "deformers"):
        assert key in spec and key in part


def test_enums_and_descriptions_come_through(schemas):
    joint = schemas[False]["$defs"]["JointSpec"]["properties"]
    assert joint["rotateOrder"]["else"]["enum"] == ["xyz", "yzx", "zxy", "xzy", "yxz", "zyx"]
    assert "degrees" in joint["jointOrient"]["description"]
    kinds = schemas[False]["properties"]["deformers"]["items"]["else"]["properties"]["type"]
    assert "then" in schemas[False]["properties"]["deformers"]["items"]  # or a forEach loop
    assert set(kinds["enum"]) == {"skinCluster", "jiggle", "blendShape", "corrective",
                                  "humanToBeast", "skinSliding"}


SPECS = sorted((ROOT / "specs").glob("*.yaml"))
PARTS = sorted((ROOT / "specs/parts").glob("*.yaml"))


@pytest.mark.parametrize("path", SPECS + PARTS, ids=[p.stem for p in SPECS]
                         + [f"parts/{p.stem}" for p in PARTS])
def test_shipped_files_validate(schemas, path: Path):
    part = path.parent.name == "parts"
    errors = list(Draft202012Validator(schemas[part]).iter_errors(load_yaml_file(path).data))
    assert not errors, best_match(errors).message


def test_templates_and_loops_validate(schemas):
    """`${...}` in place of numbers, lists and enums, and forEach items, are the source format."""
    text = """
rigc: 1
name: looped
joints:
  - {name: root, rotateOrder: "${order}", translate: "${offset}"}
  - forEach: i
    range: [1, "${n}"]
    item: {name: "j_${i}", parent: root, translate: ["${10 * i}", 0, 0]}
animation:
  "j_${n}.rotateX": {keys: [[1, 0], [24, "${angle}"]]}
"""
    validator = Draft202012Validator(schemas[False])
    assert not list(validator.iter_errors(yaml.safe_load(text)))
    wrong = yaml.safe_load(text.replace("range: [1,", "range: [one,"))
    assert [list(e.absolute_path) for e in validator.iter_errors(wrong)] == [
        ["joints", 1, "range", 0]]


# stem in tests/bad_specs -> (the path of the key rigc names, the kind of schema failure)
BAD_AT = {
    "unknown_key": (["joints", 0, "tranlate"], "additionalProperties"),
    "unknown_top_key": (["joint"], "additionalProperties"),
    "bad_rotate_order": (["joints", 0, "rotateOrder"], "enum"),
    "bad_deformer_type": (["deformers", 0, "type"], "enum"),
    "fps_zero": (["fps"], "minimum"),
    "max_influences_zero": (["deformers", 0, "maxInfluences"], "minimum"),
    "rings_too_many": (["meshes", 0, "tube", "ringsPerSegment"], "maximum"),
    "wrong_type": (["joints", 0, "translate", 1], "type"),
    "wrong_type_vector": (["joints", 0, "translate"], "type"),
    "bool_as_number": (["joints", 0, "translate", 0], "type"),
    "bad_name": (["joints", 0, "name"], "pattern"),
    "wrong_version": (["rigc"], "const"),
    "version_as_string": (["rigc"], "const"),
    "missing_field": (["joints", 0, "name"], "required"),
    # the source format: instances, mirror, component parameters, loops
    "source_instance_unknown_key": (["instances", 0, "sufix"], "additionalProperties"),
    "source_mirror_bad_plane": (["instances", 0, "mirror", "plane"], "enum"),
    "source_param_bad_type": (["components", "arm", "params", "twists", "type"], "enum"),
    "source_foreach_unknown_key": (["joints", 0, "rnage"], "additionalProperties"),
}


def _schema_error(schema: dict, data) -> tuple[list, str]:
    """(path of the offending key, validator) of the schema's most relevant error."""
    errors = list(Draft202012Validator(schema).iter_errors(data))
    assert errors, "the schema accepted a bad spec"
    err = best_match(errors)
    path = list(err.absolute_path)
    if err.validator == "additionalProperties":
        allowed = set(err.schema.get("properties", {}))
        path += sorted(set(err.instance) - allowed)
    elif err.validator == "required":
        path += [k for k in err.validator_value if k not in err.instance]
    return path, err.validator


def _yaml_line(text: str, path: list, key: bool) -> int:
    """1-based line of the node at `path` (the key's line for `key`), by PyYAML's composer."""
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    for i, comp in enumerate(path):
        last = i == len(path) - 1
        if isinstance(node, yaml.SequenceNode):
            node = node.value[comp]
            continue
        for k, v in node.value:
            if k.value == comp:
                node = k if (last and key) else v
                break
        else:  # a missing key: rigc points at the mapping that lacks it
            break
    return node.start_mark.line + 1


@pytest.mark.parametrize("stem", sorted(BAD_AT))
def test_bad_spec_fails_the_schema_where_rigc_says(schemas, stem: str, tmp_path: Path):
    path = BAD / f"{stem}.yaml"
    text = path.read_text()
    expected, kind = BAD_AT[stem]
    got, validator = _schema_error(schemas[False], load_yaml_file(path).data)
    assert (got, validator) == (expected, kind)

    result = CliRunner().invoke(main, ["build", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    first = result.stderr.splitlines()[0]
    m = re.match(rf"^{re.escape(str(path))}(?::(\d+):\d+)?: error: (.*)$", first)
    assert m, first
    message = re.sub(r" \([^)]*\)", "", m.group(2))  # 'joints[0] (a).x' -> 'joints[0].x'
    keyed = kind in ("additionalProperties", "required")
    where = _rigc_style(expected[:-1] if keyed else expected)
    named = message.split(": ")[0] if ": " in message else ""
    if re.fullmatch(r"[\w.\[\]]*", named):  # rigc's path: 'joints[0].translate[1]'
        assert where.startswith(named), (where, first)
    else:  # the expander names the key in words: "mirror plane must be one of ..."
        assert re.search(rf"\b{re.escape(str(expected[-1]))}\b", message), first
    if keyed:
        assert f"'{expected[-1]}'" in message, first
    if m.group(1):  # the line rigc reports is the line of the key the schema names
        assert int(m.group(1)) == _yaml_line(text, expected, kind == "additionalProperties")


def _rigc_style(path: list) -> str:
    """['joints', 0, 'translate', 1] -> 'joints[0].translate[1]' (rigc's way of naming it)."""
    out = ""
    for comp in path:
        out += f"[{comp}]" if isinstance(comp, int) else ("." if out else "") + comp
    return out


def test_cli_refuses_a_folder_as_output(tmp_path: Path):
    result = CliRunner().invoke(main, ["schema", "-o", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr.startswith(f"-o: error: '{tmp_path}' is a folder")
    assert list(tmp_path.iterdir()) == []
