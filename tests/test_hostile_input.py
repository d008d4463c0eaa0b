"""Hostile inputs that are generated rather than kept in tests/bad_specs/.

Oversized files, nesting deep enough to overflow a recursive parser's C stack,
symlinks and directories (git cannot hold them) and the alias bomb's cost.
Each fails with exit code 2 and a located message, quickly and in bounded memory.
"""

from __future__ import annotations

import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers import rigc
from rigc.compile.compiler import compile_file
from rigc.errors import RigcError, SpecError
from rigc.spec import loader as loader_module
from rigc.spec.loader import MAX_FILE_BYTES, load_yaml_file, load_yaml_text

HEADER = "rigc: 1\nname: bad\n"
TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _nested(levels: int) -> list:
    """`levels` empty lists, each inside the next: what `[` * levels + `]` * levels is."""
    value: list = []
    for _ in range(levels - 1):
        value = [value]
    return value


def fails(spec: Path, fragment: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = rigc("build", spec, "-o", out)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"{spec}"), proc.stderr
    assert fragment in proc.stderr, proc.stderr
    assert not out.exists()


def refused(spec: Path, fragment: str) -> None:
    """In-process (the CLI's formatting of a SpecError is the corpus' business)."""
    with pytest.raises(SpecError) as err:
        compile_file(spec)
    assert fragment in err.value.format()


def billion_laughs(levels: int) -> str:
    """`levels` lists of 9 aliases of the one before: 9**levels strings once expanded."""
    lines = ["l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return HEADER + "\n".join(lines) + "\n"


def test_alias_bomb_fails_fast_in_bounded_memory():
    text = billion_laughs(12)  # 9**12 ≈ 2.8e11 strings if anything expanded it
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(SpecError, match="anchors and aliases are not allowed") as err:
        load_yaml_text(text, "bomb.yaml")
    elapsed = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert elapsed < 0.25, elapsed
    assert peak < 2 * 1024 * 1024, peak
    assert (err.value.mark.line, err.value.mark.col) == (3, 5)  # the first anchor


@pytest.mark.parametrize("style,text", [
    ("flow_sequence", "description: " + "[" * 100_000 + "]" * 100_000 + "\n"),
    ("flow_mapping", "description: " + "{a: " * 100_000 + "1" + "}" * 100_000 + "\n"),
    ("block_sequence", "description:\n  " + "- " * 100_000 + "x\n"),
    ("block_mapping", "description:\n" + "".join(" " * (i + 1) + f"k{i}:\n" for i in range(2000))
     + " " * 2001 + "x\n"),
], ids=["flow_sequence", "flow_mapping", "block_sequence", "block_mapping"])
def test_very_deep_nesting_fails_without_crashing(style, text, tmp_path):
    """libyaml's own composer recurses on the C stack: 100 000 levels killed the process."""
    spec = tmp_path / f"deep_{style}.yaml"
    spec.write_text(HEADER + text)
    fails(spec, "error: nesting deeper than 64 levels", tmp_path)


LOADERS = {"libyaml": yaml.CSafeLoader, "pure_python": yaml.SafeLoader}


@pytest.fixture(params=sorted(LOADERS))
def yaml_loader(request, monkeypatch):
    """Each loader-level test runs with libyaml and with PyYAML's pure-Python parser: which
    one pip's PyYAML brings must not change what rigc says."""
    monkeypatch.setattr(loader_module, "_Loader", LOADERS[request.param])
    return request.param


@pytest.mark.parametrize("text,mark", [
    # (line, column) of the opener at level 65, counted by hand from the text
    pytest.param("d: " + "[" * 100_000 + "]" * 100_000, (1, 4 + 64), id="flow_sequence"),
    pytest.param("d: " + "{a: " * 100_000 + "1" + "}" * 100_000, (1, 4 + 4 * 64),
                 id="flow_mapping"),
    pytest.param("d: " + "[{a: " * 50_000 + "1" + "}]" * 50_000, (1, 4 + 5 * 32), id="mixed"),
    pytest.param("d: " + "[ " * 100 + "]" * 100, (1, 4 + 2 * 64), id="spaced"),
    pytest.param("d:\n" + " [\n" * 100 + " " + "]" * 100, (66, 2), id="one_per_line"),
    pytest.param('{"d":' * 100 + "1" + "}" * 100, (1, 1 + 5 * 64), id="json"),
    pytest.param("d: ['" + "]" * 70 + "', \"\\\"" + "]" * 70 + "\", " + "[" * 64,
                 (1, 5 + 72 + 2 + 74 + 2 + 63), id="after_quoted_closers"),
    pytest.param("# " + "]" * 70 + "\nd: [ # " + "}" * 70 + "\n" + "[" * 64, (3, 64),
                 id="after_comment_closers"),
    pytest.param("e: |\n  " + "]" * 70 + "\nd: [" + "[" * 64, (3, 5 + 63),
                 id="after_block_scalar"),
])
def test_flow_nesting_limit_is_rigcs_own(text, mark, yaml_loader):
    """rigc counts flow depth on the raw text, before either parser sees it."""
    with pytest.raises(SpecError) as err:
        load_yaml_text(text + "\n", "s.yaml")
    assert err.value.message == "nesting deeper than 64 levels"
    assert (err.value.mark.line, err.value.mark.col) == mark


@pytest.mark.parametrize("text,data", [
    ("d: '" + "[" * 100 + " it''s'\n", {"d": "[" * 100 + " it's"}),
    ('d: "' + "{" * 100 + '\\" [["\n', {"d": "{" * 100 + '" [['}),
    ("d: [it's, '" + "[" * 100 + "']\n", {"d": ["it's", "[" * 100]}),
    ("d: 1  # " + "[" * 100 + "\n# " + "{" * 100 + "\n", {"d": 1}),
    ("d: [1,  # " + "[" * 100 + "\n  2]\n", {"d": [1, 2]}),
    ("d: x#" + "[" * 100 + "\n", {"d": "x#" + "[" * 100}),
    ("d: x" + "[" * 100 + "\n", {"d": "x" + "[" * 100}),
    ("d: x, " + "[, " * 100 + "\n", {"d": "x, " + "[, " * 99 + "[,"}),
    ("d: |\n  " + "[" * 100 + "\n  {{{\ne: 1\n", {"d": "[" * 100 + "\n{{{\n", "e": 1}),
    ("l:\n  - k: >-\n      " + "{" * 100 + "\n    j: 1\n",
     {"l": [{"k": "{" * 100, "j": 1}]}),
    ("d: " + "[" * 64 + "]" * 64 + "\n", {"d": _nested(64)}),
], ids=["single_quoted", "double_quoted", "quoted_in_flow", "comments", "comment_in_flow",
        "hash_in_plain", "plain_scalar", "plain_commas", "literal_block", "folded_in_list",
        "64_levels"])
def test_brackets_that_are_text_do_not_count(text, data, yaml_loader):
    assert load_yaml_text(text, "s.yaml").data == data


def test_oversized_file_is_refused_before_parsing(tmp_path):
    spec = tmp_path / "huge.yaml"
    with spec.open("w") as fh:
        fh.write(HEADER + "description: |\n")
        line = "  " + "x" * 1021 + "\n"
        for _ in range(MAX_FILE_BYTES // len(line) + 1):
            fh.write(line)
    assert spec.stat().st_size > MAX_FILE_BYTES
    start = time.perf_counter()
    with pytest.raises(SpecError, match=f"specs are limited to {MAX_FILE_BYTES} bytes"):
        load_yaml_file(spec)
    assert time.perf_counter() - start < 1.0
    fails(spec, f"specs are limited to {MAX_FILE_BYTES} bytes", tmp_path)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_spec_that_is_an_endless_device_is_refused_before_reading(tmp_path):
    """A device reports size 0 to stat and never ends: regular files only, so nothing of it
    is read (the cap on reads stays for files that grow while read)."""
    spec = tmp_path / "zero.yaml"
    spec.symlink_to("/dev/zero")
    with pytest.raises(SpecError, match="it is a character device, not a regular file"):
        load_yaml_file(spec)


def test_spec_that_is_a_directory(tmp_path):
    spec = tmp_path / "folder.yaml"
    spec.mkdir()
    with pytest.raises(SpecError, match="cannot read"):
        load_yaml_file(spec)
    proc = rigc("build", spec, "-o", tmp_path / "out")  # the CLI's own option check
    assert proc.returncode == 2 and "is a directory" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def rig_folder(tmp_path: Path, mesh_file: str) -> Path:
    folder = tmp_path / "rig"
    folder.mkdir()
    spec = folder / "rig.yaml"
    spec.write_text(HEADER + f"meshes:\n  - {{name: m, file: {mesh_file}}}\n")
    return spec


def test_symlinked_file_pointing_outside_the_folder(tmp_path):
    (tmp_path / "outside.obj").write_text(TRIANGLE)
    spec = rig_folder(tmp_path, "link.obj")
    (spec.parent / "link.obj").symlink_to(tmp_path / "outside.obj")
    refused(spec, "error: file reference 'link.obj' escapes the spec's folder")


def test_symlinked_folder_pointing_outside_the_folder(tmp_path):
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "m.obj").write_text(TRIANGLE)
    spec = rig_folder(tmp_path, "sub/m.obj")
    (spec.parent / "sub").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    refused(spec, "error: file reference 'sub/m.obj' escapes the spec's folder")


def test_symlink_inside_the_folder_is_fine(tmp_path):
    """The control case: the escape check follows links, it does not forbid them."""
    spec = rig_folder(tmp_path, "link.obj")
    (spec.parent / "real.obj").write_text(TRIANGLE)
    (spec.parent / "link.obj").symlink_to(spec.parent / "real.obj")
    assert compile_file(spec).summary["vertices"] == 3


def test_mesh_file_that_is_a_directory(tmp_path):
    spec = rig_folder(tmp_path, "m.obj")
    (spec.parent / "m.obj").mkdir()
    refused(spec, "error: 'm.obj' is not a readable mesh")


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_mesh_reference_to_a_device_outside_is_refused(tmp_path):
    spec = rig_folder(tmp_path, "zero.obj")
    (spec.parent / "zero.obj").symlink_to("/dev/zero")
    refused(spec, "error: file reference 'zero.obj' escapes the spec's folder")


# -- crashes found by fuzzing in modules this file does not own ----------------------------
# Each is an internal error today (exit code 3, or a warning and a silent success); the
# marker is strict, so a fix makes the test fail until the marker is removed.

ARM = ("joints:\n  - {name: a}\n  - {name: b, parent: a, translate: [10, 0, 0]}\n"
       "meshes:\n  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}\n")


def weights_spec(folder: Path, name: str) -> Path:
    spec = folder / "rig.yaml"
    spec.write_text(HEADER + ARM + "deformers:\n  - {type: skinCluster, mesh: m, "
                    f"influences: [a, b], weights: {{file: {name}}}}}\n")
    return spec


def refused_or_failed(spec: Path) -> None:
    """Only a RigcError, at compile time or evaluating one frame."""
    with pytest.raises(RigcError):
        compile_file(spec).evaluate([1])


def _garbage_zip(folder: Path) -> Path:
    (folder / "w.npz").write_bytes(b"PK\x03\x04 not really a zip")
    return weights_spec(folder, "w.npz")


def _structured(folder: Path) -> Path:
    np.savez(folder / "w.npz", weights=np.zeros(6, dtype=[("x", "f8"), ("y", "f8")]))
    return weights_spec(folder, "w.npz")


def _npy(folder: Path) -> Path:
    np.save(folder / "w.npy", np.ones((6, 2)))
    return weights_spec(folder, "w.npy")


def _complex(folder: Path) -> Path:
    np.savez(folder / "w.npz", weights=np.ones((6, 2)) * (1 + 1j))
    return weights_spec(folder, "w.npz")


def _shape_garbage_zip(folder: Path) -> Path:
    (folder / "d.npz").write_bytes(b"PK\x03\x04 not really a zip")
    spec = folder / "rig.yaml"
    spec.write_text(HEADER + ARM + "deformers:\n  - type: blendShape\n    mesh: m\n"
                    "    targets: [{name: t, deltas: {file: d.npz}}]\n")
    return spec


def _ply_list_coordinate(folder: Path) -> Path:
    (folder / "m.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\n"
                                  "property list uchar float x\nproperty float y\n"
                                  "property float z\nend_header\n2 0 0 0 0\n")
    spec = folder / "rig.yaml"
    spec.write_text(HEADER + "meshes:\n  - {name: m, file: m.ply}\n")
    return spec


def _long_file_name(folder: Path) -> Path:
    spec = folder / "rig.yaml"
    spec.write_text(HEADER + f"meshes:\n  - {{name: m, file: {'a' * 300}.obj}}\n")
    return spec


def _jiggle_tiny_fps(folder: Path) -> Path:
    spec = folder / "rig.yaml"
    spec.write_text(HEADER.replace("name: bad\n", "name: bad\nfps: 1.0e-300\n") + ARM
                    + "deformers:\n  - {type: skinCluster, mesh: m, influences: [a, b]}\n"
                    "  - {type: jiggle, mesh: m, weights: 1.0, preserveVolume: false}\n")
    return spec


FIXED = [  # crashes this corpus found, each now a located SpecError
    ("weights_not_a_zip", _garbage_zip),
    ("weights_structured_dtype", _structured),
    ("weights_npy_file", _npy),
    ("weights_complex", _complex),
    ("shape_deltas_not_a_zip", _shape_garbage_zip),
    ("ply_list_coordinate", _ply_list_coordinate),
    ("file_name_too_long", _long_file_name),
    ("jiggle_tiny_fps", _jiggle_tiny_fps),
]


@pytest.mark.parametrize("make", [pytest.param(m, id=name) for name, m in FIXED])
def test_found_crashes_are_clean_errors(make, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning on the terminal is a failure too
        refused_or_failed(make(tmp_path))
