"""docs/reference/spec.md's tables (generated at docs build time) name every key.

The generator (rigc.editor.reference) reads the Spec model's JSON schema; these
tests check its output against the models' own field lists and against limits
written out by hand from the header's definition.
"""

from __future__ import annotations

import re

import pytest

from rigc.editor.reference import spec_reference_markdown
from rigc.compile.spec_model import spec_model
from rigc.spec.schema import Header


@pytest.fixture(scope="module")
def page():
    model, kinds, _ = spec_model()
    return spec_reference_markdown(model, tuple(Header.model_fields), kinds), kinds


def _section(text: str, heading: str) -> str:
    start = text.index(heading + "\n")
    nxt = re.search(r"^#{2,3} ", text[start + len(heading):], re.M)
    return text[start:start + len(heading) + (nxt.start() if nxt else len(text))]


def test_header_keys_and_limits(page):
    text, _ = page
    header = _section(text, "## Header")
    assert "| `rigc` | `1` | **required** |" in header
    assert "| `fps` | number | `24.0` | ≥ 0.01, ≤ 10000 |" in header
    assert "| `units` | `cm` \\| `m` | `\"cm\"` |" in header


def test_every_kind_lists_every_field(page):
    text, kinds = page
    for k in kinds:
        title = (f"### `{k.section}` item, `type: {k.type}`" if k.type
                 else f"### `{k.section}` item")
        table = _section(text, title)
        for field in k.model.model_fields:
            assert f"| `{field}` |" in table, (title, field)


def test_nested_objects_are_linked(page):
    text, _ = page
    for anchor in re.findall(r"\]\(#(obj-[\w-]+)\)", text):
        assert f"{{#{anchor}}}" in text, anchor
    assert "| `ringsPerSegment` | integer | `8` | ≥ 1, ≤ 256 |" in text  # the tube's limit
