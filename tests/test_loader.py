"""rigc.spec.loader: plain data, a mark for every key and value, YAML 1.1 scalars.

Marks below are counted by hand from the texts (1-based line, column).
"""

from __future__ import annotations

import gc

import pytest

from rigc.errors import Mark, SpecError
from rigc.spec.loader import MarkTable, load_yaml_text

SPEC = """\
rigc: 1
name: arm
joints:
  - {name: a, translate: [1, 2.5, 0x10]}
  - name: "b"
    parent: a
expr: |
  x = 1;
"""


def at(line: int, col: int) -> Mark:
    return Mark("s.yaml", line, col)


def test_data_and_marks():
    doc = load_yaml_text(SPEC, "s.yaml")
    assert doc.data == {"rigc": 1, "name": "arm",
                        "joints": [{"name": "a", "translate": [1, 2.5, 16]},
                                   {"name": "b", "parent": "a"}],
                        "expr": "x = 1;\n"}
    assert doc.mark(()) == at(1, 1)
    assert doc.mark(("rigc",)) == at(1, 7)
    assert doc.mark(("rigc",), key=True) == at(1, 1)
    assert doc.mark(("joints",)) == at(4, 3)  # a block sequence starts at its first '-'
    assert doc.mark(("joints", 0)) == at(4, 5)
    assert doc.mark(("joints", 0, "name")) == at(4, 12)
    assert doc.mark(("joints", 0, "translate"), key=True) == at(4, 15)
    assert doc.mark(("joints", 0, "translate", 2)) == at(4, 35)
    assert doc.mark(("joints", 1)) == at(5, 5)
    assert doc.mark(("joints", 1, "name")) == at(5, 11)
    assert doc.mark(("joints", 1, "parent"), key=True) == at(6, 5)
    assert doc.mark(("joints", 1, "parent")) == at(6, 13)
    assert doc.mark(("joints", 1, "nothing", 3)) == at(5, 5)  # nearest recorded ancestor


def test_repeated_keys_and_values_keep_their_own_marks():
    """Plain scalars are cached by text; their marks must still be per occurrence."""
    doc = load_yaml_text("- {k: 1}\n- {k: 1}\n", "s.yaml")
    assert doc.data == [{"k": 1}, {"k": 1}]
    assert doc.mark((0, "k"), key=True) == at(1, 4)
    assert doc.mark((1, "k"), key=True) == at(2, 4)
    assert doc.mark((1, "k")) == at(2, 7)


def test_source_maps_of_quoted_and_block_strings():
    doc = load_yaml_text(SPEC, "s.yaml")
    assert doc.source_map(("joints", 1, "name"))(1, 1) == at(5, 12)  # after the quote
    assert doc.source_map(("expr",))(1, 3) == at(8, 5)  # below '|', 2 spaces in
    assert doc.source_map(("name",))(1, 2) == at(2, 8)


@pytest.mark.parametrize("text,value", [
    ("1e5", "1e5"), ("1.0e5", "1.0e5"), ("1.0e+5", 100000.0), ("-2.5E-1", -0.25),
    ("017", 15), ("0b101", 5), ("0x1F", 31), ("1:30", 90), ("1_000", 1000), ("-0", 0),
    ("yes", True), ("Off", False), ("~", None), ("", None), ("2001-12-14", "2001-12-14"),
    ("'5'", "5"), ("!!str 5", "5"), ("!!float 1", 1.0), ("1.0e+12", 1e12),
])
def test_yaml_1_1_scalars(text, value):
    """YAML 1.1 as PyYAML resolves it: an exponent needs a dot and a sign to be a number."""
    got = load_yaml_text(f"v: {text}\nw: {text}\n", "s.yaml").data  # twice: cached the 2nd time
    assert got == {"v": value, "w": value}
    assert type(got["v"]) is type(value) and type(got["w"]) is type(value)


@pytest.mark.parametrize("text,message,mark", [
    ("a: 1\nb: 2\na: 3\n", "duplicate key 'a' (first given at line 1)", (3, 1)),
    ("- {a: 1}\n- {<<: {b: 1}}\n", "YAML merge keys ('<<') are not allowed in specs", (2, 4)),
    ("a: 1\n? [x]\n: 2\n", "mapping keys must be plain names", (2, 3)),
    ("a: !!binary aGk=\n", "YAML tag 'tag:yaml.org,2002:binary' is not allowed", (1, 4)),
    ("a: [1, 1.0e+13]\n", "number '1.0e+13' is too large", (1, 8)),
    ("a: .inf\n", "non-finite number '.inf'", (1, 4)),
    ('a: "x\\x01"\n', "strings in specs may not contain control characters", (1, 4)),
    ("a: &x 1\n", "YAML anchors and aliases are not allowed", (1, 4)),
])
def test_located_errors(text, message, mark):
    with pytest.raises(SpecError) as err:
        load_yaml_text(text, "s.yaml")
    assert type(err.value) is SpecError
    assert message in err.value.message
    assert (err.value.mark.line, err.value.mark.col) == mark


@pytest.mark.parametrize("tail,message,mark", [
    ("b: [\n", "YAML syntax error", (4, 1)),
    ("b: &x 3\n", "anchors and aliases", (3, 4)),
    ("b: " + "[" * 66 + "]" * 66 + "\n", "nesting deeper than 64 levels", (3, 68)),
    ("---\nb: 1\n", "holds one YAML document", (4, 1)),
])
def test_structure_errors_anywhere_come_before_value_errors(tail, message, mark):
    """A duplicate key on line 2 is reported only if the whole text parses."""
    with pytest.raises(SpecError) as err:
        load_yaml_text("a: 1\na: 2\n" + tail, "s.yaml")
    assert message in err.value.message
    assert (err.value.mark.line, err.value.mark.col) == mark


def test_collection_key_too_deep_is_a_nesting_error():
    text = "? " + "[" * 66 + "]" * 66 + "\n: 1\n"
    with pytest.raises(SpecError, match="nesting deeper than 64 levels"):
        load_yaml_text(text, "s.yaml")


def test_mark_table_is_a_mapping_of_marks():
    table = MarkTable("f.yaml")

    class ParserMark:  # what libyaml gives: 0-based line and column
        line, column = 2, 4

    table.raw[("a",)] = ParserMark()
    table[("b",)] = Mark("other.yaml", 9, 9)
    assert table[("a",)] == Mark("f.yaml", 3, 5)
    assert table.get(("b",)) == Mark("other.yaml", 9, 9)
    assert table.get(("c",), "none") == "none"
    assert ("a",) in table and ("c",) not in table
    assert sorted(table) == [("a",), ("b",)] and len(table) == 2
    del table[("a",)]
    assert list(table) == [("b",)]


def test_loading_leaves_the_collector_alone():
    assert gc.isenabled()
    load_yaml_text(SPEC, "s.yaml")
    assert gc.isenabled()
