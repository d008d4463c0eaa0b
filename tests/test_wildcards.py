"""Wildcards in influence and joint lists: fnmatch patterns, expanded in spec order."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from rigc.api import load
from rigc.commands.weights import skin_weights
from rigc.errors import SpecError

JOINTS = [{"name": "root"},
          {"name": "arm_2", "parent": "root", "translate": [2, 0, 0]},
          {"name": "arm_1", "parent": "arm_2", "translate": [2, 0, 0]},
          {"name": "twist_a", "parent": "arm_1", "translate": [2, 0, 0]},
          {"name": "twist_bb", "parent": "twist_a", "translate": [2, 0, 0]},
          {"name": "Arm_3", "parent": "twist_bb", "translate": [2, 0, 0]}]


def build(tmp_path: Path, influences, along=None, tube=None):
    skin = {"type": "skinCluster", "mesh": "m", "influences": influences}
    if along is not None:
        skin["weights"] = {"along": along}
    spec = {"rigc": 1, "name": "wild", "joints": JOINTS,
            "meshes": [{"name": "m", "tube": {"along": tube or ["root", "arm_2", "arm_1"],
                                              "ringsPerSegment": 2, "sides": 4}}],
            "deformers": [skin]}
    path = tmp_path / "wild.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return load(path)


def test_patterns_expand_in_spec_order_case_sensitive(tmp_path):
    program = build(tmp_path, ["arm_*", "twist_?"])
    # spec order (arm_2 is declared before arm_1); twist_? is one character; Arm_3 differs
    # in case
    assert skin_weights(program, "m_skinCluster").influences == ("arm_2", "arm_1", "twist_a")


def test_plain_names_win_and_overlapping_patterns_add_each_node_once(tmp_path):
    program = build(tmp_path, ["arm_1", "*_*", "arm_[12]", "root"])
    assert skin_weights(program, "m_skinCluster").influences == (
        "arm_1", "arm_2", "twist_a", "twist_bb", "Arm_3", "root")


def test_along_lists_expand_too(tmp_path):
    explicit = build(tmp_path, ["root", "arm_2", "arm_1"], along=["root", "arm_2", "arm_1"],
                     tube=["root", "arm_2", "arm_1"])
    wild = build(tmp_path, ["root", "arm_?"], along=["root", "arm_[0-9]"],
                 tube=["root", "arm_*"])
    a, b = (p.evaluate(np.array([1.0])).meshes["m"] for p in (explicit, wild))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(skin_weights(explicit, "m_skinCluster").weights,
                                  skin_weights(wild, "m_skinCluster").weights)


def test_a_pattern_matching_nothing_is_a_located_error(tmp_path):
    with pytest.raises(SpecError) as info:
        build(tmp_path, ["root", "leg_*"])
    assert info.value.message == "pattern 'leg_*' matches no influence (names are case-sensitive)"
    assert info.value.mark.line > 0 and info.value.mark.file.endswith("wild.yaml")


def test_a_pattern_with_other_characters_is_refused(tmp_path):
    with pytest.raises(SpecError, match="is not a valid name pattern"):
        build(tmp_path, ["arm.*"])


def test_top_level_foreach_and_a_pattern_over_what_it_made(tmp_path):
    """forEach works in a plain spec's lists (no component needed); twist_* then lists its
    joints in loop order, 1 ... 12 (spec order, not text order: twist_10 after twist_9)."""
    path = tmp_path / "loop.yaml"
    path.write_text(textwrap.dedent("""\
        rigc: 1
        name: loop
        joints:
          - {name: twist_0}
          - forEach: k
            range: [1, 12]
            item: {name: "twist_${k}", parent: "twist_${k - 1}", translate: [1, 0, 0]}
        meshes:
          - {name: m, tube: {along: ["twist_*"], sides: 4, ringsPerSegment: 1}}
        deformers:
          - {type: skinCluster, mesh: m, influences: ["twist_*"]}
        """))
    program = load(path)
    assert skin_weights(program, "m_skinCluster").influences == tuple(
        f"twist_{k}" for k in range(13))
    xs = program.evaluate(np.array([1.0])).meshes["m"][0][:, 0]
    np.testing.assert_allclose(np.unique(np.round(xs, 9)), np.arange(13.0), atol=1e-9)
