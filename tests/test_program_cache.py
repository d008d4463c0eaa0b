"""Compiled programs cached per spec: reused while every file the compile read is unchanged."""

import shutil

import numpy as np
import pytest

from helpers import ROOT, rigc
from rigc.api import load
from rigc.io import program_cache


@pytest.fixture
def corrective(tmp_path, monkeypatch):
    """elbow_corrective.yaml and its sculpt (a data file) in a folder of their own."""
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))
    for name in ("elbow_corrective.yaml", "elbow_corrective_sculpt.obj"):
        shutil.copy(ROOT / "specs" / name, tmp_path / name)
    return tmp_path / "elbow_corrective.yaml"


def test_a_cached_program_is_reused_and_evaluates_the_same(corrective):
    assert program_cache.lookup(corrective) is None
    compiled = load(corrective, cached=True)
    assert {p.name for p in compiled_sources(compiled)} == {"elbow_corrective.yaml",
                                                             "elbow_corrective_sculpt.obj"}
    again = program_cache.lookup(corrective)
    assert again is not None and again.spec_hash == compiled.spec_hash
    frames = np.array([1.0, 20.5, 36.0])
    np.testing.assert_array_equal(again.evaluate(frames).meshes["arm_skin"],
                                  compiled.evaluate(frames).meshes["arm_skin"])


def compiled_sources(program):
    from pathlib import Path

    return [Path(s) for s in program.sources]


def test_an_edited_data_file_or_spec_invalidates_the_entry(corrective):
    load(corrective, cached=True)
    sculpt = corrective.parent / "elbow_corrective_sculpt.obj"
    sculpt.write_text(sculpt.read_text().replace("v ", "v  ", 1))  # same geometry, new bytes
    assert program_cache.lookup(corrective) is None
    load(corrective, cached=True)
    assert program_cache.lookup(corrective) is not None
    corrective.write_text(corrective.read_text() + "\n# a comment\n")
    assert program_cache.lookup(corrective) is None


def test_a_damaged_entry_is_ignored_and_rewritten(corrective):
    load(corrective, cached=True)
    (entry,) = (corrective.parent / "cache" / "programs").glob("*.rigc")
    entry.write_bytes(b"not a zip")
    assert program_cache.lookup(corrective) is None
    assert load(corrective, cached=True).name == "elbow_corrective"
    assert program_cache.lookup(corrective) is not None


def test_an_empty_cache_dir_disables_caching(corrective, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    load(corrective, cached=True)
    assert program_cache.lookup(corrective) is None
    assert not (corrective.parent / "cache").exists()


def test_pose_from_the_command_line_fills_and_uses_the_cache(corrective, tmp_path):
    out = tmp_path / "p.obj"
    for _ in range(2):
        rigc("pose", corrective, "--frame", "30", "-o", out, check=True)
    assert len(list((tmp_path / "cache" / "programs").glob("*.json"))) == 1
    first = out.read_text()
    rigc("pose", corrective, "--frame", "30", "-o", out, check=True)
    assert out.read_text() == first
