"""Bounded reading: rigc never blocks on an input and never reads (or inflates) without limit.

FIFOs and devices are refused as specs, meshes, sculpts, weights and animation files;
claims a file makes about its own size (a BVH's frame count, an npz member's shape or
inflated size, procedural meshes' vertex counts) are checked before memory is spent on
them, in a child process capped at 1 GiB of address space (a normal small run needs
under 512 MiB, measured); glTF buffers and images stay inside the glTF's folder; the
on-disk caches stay under RIGC_CACHE_MAX.
"""

from __future__ import annotations

import base64
import json
import os
import resource
import shutil
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from numpy.lib import format as npy

from helpers import ROOT, npy_with_header, rigc_in_process, rigc_within
from rigc.errors import SpecError

HEADER = "rigc: 1\nname: bounded\n"
ARM = ("joints:\n  - {name: a}\n  - {name: b, parent: a, translate: [10, 0, 0]}\n"
       "meshes:\n  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}\n")
GIB = 1 << 30


def one_gib() -> None:
    """preexec_fn: the child may map at most 1 GiB."""
    resource.setrlimit(resource.RLIMIT_AS, (GIB, GIB))


def refused(proc, *fragments: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    for fragment in fragments:
        assert fragment in proc.stderr, proc.stderr


def folder_with(tmp_path: Path, body: str) -> Path:
    folder = tmp_path / "rig"
    folder.mkdir()
    spec = folder / "rig.yaml"
    spec.write_text(HEADER + body)
    return spec


def weights_spec(tmp_path: Path, name: str) -> Path:
    return folder_with(tmp_path, ARM + "deformers:\n  - {type: skinCluster, mesh: m, "
                       f"influences: [a, b], weights: {{file: {name}}}}}\n")


# -- FIFOs and devices -----------------------------------------------------------------------

FIFO = "it is a FIFO (named pipe), not a regular file; rigc reads only regular files"


@pytest.mark.parametrize("suffix", [".yaml", ".rigc"])
def test_a_spec_or_program_that_is_a_fifo_is_refused_without_blocking(tmp_path, suffix):
    spec = tmp_path / f"pipe{suffix}"
    os.mkfifo(spec)
    refused(rigc_within(30, "pose", spec, "--frame", 1, "-o", tmp_path / "out" / "a.obj"),
            f"{spec}: error: cannot read '{spec}': " + FIFO)
    assert not (tmp_path / "out").exists()


def test_an_include_that_is_a_fifo_is_refused(tmp_path):
    spec = folder_with(tmp_path, "include: [parts.yaml]\n")
    os.mkfifo(spec.parent / "parts.yaml")
    refused(rigc_within(30, "build", spec, "-o", tmp_path / "out"),
            "cannot read", "parts.yaml': " + FIFO)


def test_a_mesh_file_that_is_a_fifo_is_refused(tmp_path):
    spec = folder_with(tmp_path, "meshes:\n  - {name: m, file: pipe.obj}\n")
    os.mkfifo(spec.parent / "pipe.obj")
    refused(rigc_within(30, "build", spec, "-o", tmp_path / "out"),
            f"{spec}:", "'pipe.obj' is not a readable mesh: " + FIFO)


def test_a_weights_file_that_is_a_fifo_is_refused(tmp_path):
    spec = weights_spec(tmp_path, "w.npz")
    os.mkfifo(spec.parent / "w.npz")
    refused(rigc_within(30, "build", spec, "-o", tmp_path / "out"),
            "'w.npz' is not a readable npz file (" + FIFO)


def test_a_sculpt_that_is_a_fifo_is_refused(tmp_path):
    spec = folder_with(tmp_path, ARM + "deformers:\n  - {type: blendShape, mesh: m, "
                       "targets: [{name: up, file: sculpt.obj}]}\n")
    os.mkfifo(spec.parent / "sculpt.obj")
    refused(rigc_within(30, "build", spec, "-o", tmp_path / "out"), FIFO)


@pytest.mark.parametrize("suffix", [".yaml", ".bvh"])
def test_an_animation_file_that_is_a_fifo_is_refused(tmp_path, suffix):
    anim = tmp_path / f"pipe{suffix}"
    os.mkfifo(anim)
    refused(rigc_within(30, "pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                        "--anim", anim, "-o", tmp_path / "a.obj"), FIFO)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_a_bvh_that_is_an_endless_device_is_refused(tmp_path):
    (tmp_path / "zero.bvh").symlink_to("/dev/zero")
    refused(rigc_within(30, "pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                        "--anim", tmp_path / "zero.bvh", "-o", tmp_path / "a.obj",
                        preexec_fn=one_gib),
            "it is a character device, not a regular file")


# -- claims about size -----------------------------------------------------------------------

BVH = """HIERARCHY
ROOT shoulder
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 1 0 0
  }
}
MOTION
Frames: %d
Frame Time: 0.0416667
0 0 0 0 0 0
0 0 0 10 0 0
"""


def test_a_bvh_claiming_a_billion_frames_fails_fast(tmp_path):
    (tmp_path / "huge.bvh").write_text(BVH % 10**9)
    refused(rigc_within(30, "pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                        "--anim", tmp_path / "huge.bvh", "-o", tmp_path / "a.obj",
                        preexec_fn=one_gib),
            "claims 1000000000 frames; rigc reads at most 1000000")


def test_a_bvh_claiming_more_frames_than_it_holds_fails(tmp_path):
    (tmp_path / "short.bvh").write_text(BVH % 3)
    refused(rigc_within(30, "pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                        "--anim", tmp_path / "short.bvh", "-o", tmp_path / "a.obj"),
            "claims 3 frames but holds 2 lines of motion")
    (tmp_path / "exact.bvh").write_text(BVH % 2)  # the control: the same file, honest
    code, err = rigc_in_process("pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                                "--anim", tmp_path / "exact.bvh", "-o", tmp_path / "a.obj")
    assert code == 0, err


@pytest.mark.parametrize("cut, message", [
    (lambda t: t[:t.index("End Site")], "its HIERARCHY does not close before a MOTION section"),
    (lambda t: t[:t.index("MOTION") + 7], "its MOTION section must begin with a 'Frames:' and "
                                          "a 'Frame Time:' line"),
    (lambda t: t[:t.index("Frame Time")], "its MOTION section must begin with a 'Frames:'"),
    (lambda t: t.replace("}\nMOTION", "}\n}\nMOTION"), "a '}' closes nothing in its HIERARCHY"),
])
def test_a_bvh_cut_short_is_refused_instead_of_hanging(tmp_path, cut, message):
    """bvhio waits forever at the end of a file whose hierarchy does not close or whose
    MOTION header is missing (found by fuzzing: a truncated file hung `rigc pose`)."""
    (tmp_path / "cut.bvh").write_text(cut(BVH % 2))
    refused(rigc_within(30, "pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                        "--anim", tmp_path / "cut.bvh", "-o", tmp_path / "a.obj"), message)
    assert not (tmp_path / "a.obj").exists()


def test_a_bvh_channel_that_is_no_axis_is_refused(tmp_path):
    (tmp_path / "odd.bvh").write_text((BVH % 2).replace("Xrotation", "Qrotation"))
    code, err = rigc_in_process("pose", ROOT / "specs" / "arm_fk.yaml", "--frame", 1,
                                "--anim", tmp_path / "odd.bvh", "-o", tmp_path / "a.obj")
    assert code == 2 and "joint 'shoulder' has a channel 'qrotation' that is not" in err, err


def npy_bytes(shape: tuple[int, ...], payload: bytes) -> bytes:
    """An .npy member: a float64 header claiming `shape`, then `payload`."""
    import io

    buf = io.BytesIO()
    npy.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buf.getvalue() + payload


def test_an_npz_whose_header_claims_a_huge_shape_fails_fast(tmp_path):
    spec = weights_spec(tmp_path, "w.npz")
    with zipfile.ZipFile(spec.parent / "w.npz", "w") as zf:
        zf.writestr("weights.npy", npy_bytes((10**12, 2), bytes(96)))
    refused(rigc_within(60, "build", spec, "-o", tmp_path / "out", preexec_fn=one_gib),
            "array 'weights' claims shape (1000000000000, 2) (16000000000000 bytes) but its "
            "file member holds 96 bytes")


@pytest.mark.parametrize("header", [b"{'descr': '<f8', 'fortran_order': False, 'shape': (2,",
                                    b"{'descr': '<f8', 'fortran_order': False, 'shape': (2,)} ]"])
def test_a_weights_npz_with_an_unparseable_header_is_exit_2(tmp_path, header):
    """numpy's header parser raises SyntaxError or TokenError (not only ValueError) for a
    header it did not write; rigc says which array of which file, exit 2."""
    spec = weights_spec(tmp_path, "w.npz")
    with zipfile.ZipFile(spec.parent / "w.npz", "w") as zf:
        zf.writestr("weights.npy", npy_with_header(header, bytes(32)))
    refused(rigc_within(60, "build", spec, "-o", tmp_path / "out"), "w.npz",
            "array 'weights': its .npy header is unreadable")


def deflated_zeros_npz(path: Path, chunk: int, repeats: int, crc: bool) -> int:
    """An npz whose member `weights.npy` inflates to a header plus chunk * repeats zero bytes,
    written by hand: one compressed chunk (zlib full flush: it depends on nothing before it)
    repeated, so a 2.5 GiB member takes a few MB and a tenth of a second to make. Without
    `crc` the CRC field is 0 (a reader that refuses the member never gets to it). Returns
    the member's inflated size."""
    count = chunk * repeats // 8
    header = npy_bytes((count,), b"")
    c = zlib.compressobj(1, zlib.DEFLATED, -15)
    head = c.compress(header) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(bytes(chunk)) + c.flush(zlib.Z_FULL_FLUSH)
    data = head + block * repeats + c.flush(zlib.Z_FINISH)
    size = len(header) + chunk * repeats
    check = 0
    if crc:
        check = zlib.crc32(header)
        for _ in range(repeats):
            check = zlib.crc32(bytes(chunk), check)
    name = b"weights.npy"
    local = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, check, len(data), size,
                        len(name), 0) + name
    central = struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x21, check,
                          len(data), size, len(name), 0, 0, 0, 0, 0, 0) + name
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 1, 1, len(central),
                      len(local) + len(data), 0)
    path.write_bytes(local + data + central + end)
    return size


def test_the_hand_made_deflate_member_is_a_real_zip(tmp_path):
    """The control for the bomb below: the same construction, small and with its CRC,
    inflates (zipfile checks the CRC) to exactly the zeros it claims."""
    from rigc.errors import Mark
    from rigc.io.npzdata import read_npz

    size = deflated_zeros_npz(tmp_path / "small.npz", 1 << 16, 5, crc=True)
    with zipfile.ZipFile(tmp_path / "small.npz") as zf:
        assert zf.testzip() is None and zf.getinfo("weights.npy").file_size == size
    weights = read_npz(tmp_path / "small.npz", "small.npz", ("weights",), Mark("t"))["weights"]
    assert weights.shape == (5 * (1 << 16) // 8,) and not weights.any()


def test_an_npz_zip_bomb_fails_fast_in_bounded_memory(tmp_path):
    spec = weights_spec(tmp_path, "bomb.npz")
    size = deflated_zeros_npz(spec.parent / "bomb.npz", 16 << 20, 160, crc=False)
    assert size > 2.5 * GIB and (spec.parent / "bomb.npz").stat().st_size < 16 << 20
    refused(rigc_within(60, "build", spec, "-o", tmp_path / "out", preexec_fn=one_gib),
            f"'bomb.npz': its arrays weights inflate to {size} bytes; rigc reads at most "
            f"{2 * GIB} bytes of arrays from one file")


def test_procedural_meshes_past_the_total_budget_fail_before_any_is_built(tmp_path):
    """Each 3000 x 3000 grid (9.0 M vertices) is legal alone; two pass 4097^2 = 16785409."""
    spec = folder_with(tmp_path, "meshes:\n  - {name: g1, grid: {divisions: [3000, 3000]}}\n"
                                 "  - {name: g2, grid: {divisions: [3000, 3000]}}\n")
    refused(rigc_within(60, "build", spec, "-o", tmp_path / "out", preexec_fn=one_gib),
            f"{spec}:5:", "mesh 'g2' brings the procedural meshes to 18012002 vertices; "
            "together they are limited to 16785409")


def test_the_vertex_budget_counts_grids_tubes_and_capsules_exactly(tmp_path, monkeypatch):
    """Counts by hand: a 3 x 5 grid has 4 * 6 = 24 vertices; a 2-segment tube of 3 rings per
    segment and 5 sides with caps (2 * 3 + 1) * 5 + 2 = 37; a capsule of 4 rings, 7 sides and
    rigc's 4 cap rings (4 + 1 + 2 * 3) * 7 + 2 = 79: 140 together."""
    from rigc.compile.compiler import compile_file
    from rigc.nodes import meshes

    body = ("joints:\n  - {name: a}\n  - {name: b, parent: a, translate: [10, 0, 0]}\n"
            "  - {name: c, parent: b, translate: [10, 5, 0]}\n"
            "meshes:\n  - {name: g, grid: {divisions: [3, 5]}}\n"
            "  - {name: t, tube: {along: [a, b, c], ringsPerSegment: 3, sides: 5, caps: true}}\n"
            "  - {name: k, capsule: {radius: 1, length: 2, rings: 4, sides: 7}}\n")
    spec = folder_with(tmp_path, body)
    monkeypatch.setattr(meshes, "MAX_PROCEDURAL_VERTICES", 140)
    assert compile_file(spec).summary["vertices"] == 140
    monkeypatch.setattr(meshes, "MAX_PROCEDURAL_VERTICES", 139)
    with pytest.raises(SpecError, match="mesh 'k' brings the procedural meshes to 140 "
                                        "vertices; together they are limited to 139"):
        compile_file(spec)


# -- glTF containment ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def exported_gltf(tmp_path_factory) -> dict:
    """arm_fk exported by rigc as .gltf (its one buffer a data: URI), as JSON."""
    out = tmp_path_factory.mktemp("gltf") / "arm.gltf"
    proc = rigc_within(120, "export", ROOT / "specs" / "arm_fk.yaml", "--frames", "1:3",
                       "-o", out)
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text())


def gltf_with_buffer(folder: Path, doc: dict, uri: str, data_path: Path | None,
                     extra: bytes = b"") -> Path:
    """The glTF with its buffer moved to `data_path` (written unless None), named by `uri`."""
    doc = json.loads(json.dumps(doc))
    data = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    assert len(data) == doc["buffers"][0]["byteLength"]
    if data_path is not None:
        data_path.parent.mkdir(parents=True, exist_ok=True)
        data_path.write_bytes(data + extra)
    doc["buffers"][0]["uri"] = uri
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "arm.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_a_gltf_buffer_naming_dev_zero_is_refused(tmp_path, exported_gltf):
    src = gltf_with_buffer(tmp_path / "in", exported_gltf, "/dev/zero", None)
    refused(rigc_within(60, "import", src, "-o", tmp_path / "out" / "a.yaml",
                        preexec_fn=one_gib),
            "buffer URI '/dev/zero' is absolute; a glTF's files must be beside it")
    refused(rigc_within(60, "import", src, "-o", tmp_path / "out" / "a.yaml", "--allow-outside",
                        preexec_fn=one_gib),
            "cannot read buffer file '/dev/zero': it is a character device, not a regular file")
    assert not (tmp_path / "out").exists()


def test_a_gltf_buffer_outside_its_folder_needs_allow_outside(tmp_path, exported_gltf):
    src = gltf_with_buffer(tmp_path / "in", exported_gltf, "../elsewhere/arm.bin",
                           tmp_path / "elsewhere" / "arm.bin")
    out = tmp_path / "out" / "a.yaml"
    code, err = rigc_in_process("import", src, "-o", out)
    assert code == 2 and "buffer URI '../elsewhere/arm.bin' escapes the glTF's folder" in err, err
    assert not out.exists()
    code, err = rigc_in_process("import", src, "-o", out, "--allow-outside")
    assert code == 0, err
    assert out.exists()


def test_a_gltf_image_outside_its_folder_is_refused(tmp_path, exported_gltf):
    doc = dict(exported_gltf, images=[{"uri": "../../etc/passwd"}])
    src = tmp_path / "in" / "arm.gltf"
    src.parent.mkdir()
    src.write_text(json.dumps(doc))
    code, err = rigc_in_process("import", src, "-o", tmp_path / "a.yaml")
    assert code == 2 and "image URI '../../etc/passwd' escapes the glTF's folder" in err, err


def test_a_gltf_buffer_is_read_up_to_its_byte_length(tmp_path, exported_gltf):
    from rigc.io.gltf_import import GltfFile

    length = exported_gltf["buffers"][0]["byteLength"]
    src = gltf_with_buffer(tmp_path / "in", exported_gltf, "arm.bin", tmp_path / "in" / "arm.bin",
                           extra=bytes(1 << 20))
    assert len(GltfFile(src).buffers[0]) == length
    (tmp_path / "in" / "arm.bin").write_bytes(bytes(length - 1))
    code, err = rigc_in_process("import", src, "-o", tmp_path / "a.yaml")
    assert code == 2, err
    assert f"buffer file 'arm.bin' holds {length - 1} bytes, fewer than its byteLength " \
        f"{length}" in err, err


def test_a_gltf_that_is_a_fifo_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.gltf")
    refused(rigc_within(30, "import", tmp_path / "pipe.gltf", "-o", tmp_path / "a.yaml"), FIFO)


# -- cache size cap --------------------------------------------------------------------------

def test_cache_max_reads_bytes_and_binary_suffixes(monkeypatch):
    from rigc.cache_prune import cache_max

    for text, value in [("1048576", 1 << 20), ("500M", 500 << 20), ("2G", 2 << 30),
                        ("1.5k", 1536), ("3 GiB", 3 << 30), ("", 2 << 30)]:
        monkeypatch.setenv("RIGC_CACHE_MAX", text)
        assert cache_max() == value, text
    monkeypatch.delenv("RIGC_CACHE_MAX")
    assert cache_max() == 2 << 30
    monkeypatch.setenv("RIGC_CACHE_MAX", "lots")
    with pytest.raises(SpecError, match="RIGC_CACHE_MAX='lots' is not a size"):
        cache_max()


def program_entries(cache: Path) -> set[str]:
    return {p.stem for p in (cache / "programs").glob("*.rigc")}


def test_the_program_cache_drops_the_least_recently_used_entry(tmp_path, monkeypatch):
    from rigc.api import load
    from rigc.io import program_cache

    cache = tmp_path / "cache"
    monkeypatch.setenv("RIGC_CACHE_DIR", str(cache))
    specs = []
    for name in "abc":
        specs.append(tmp_path / f"{name}.yaml")
        shutil.copy(ROOT / "specs" / "arm_fk.yaml", specs[-1])
    load(specs[0], cached=True)
    one = sum(p.stat().st_size for p in (cache / "programs").iterdir())
    monkeypatch.setenv("RIGC_CACHE_MAX", str(int(2.5 * one)))  # room for two entries
    load(specs[1], cached=True)
    keys = [program_cache._entry(s).name for s in specs]
    assert program_entries(cache) == set(keys[:2])
    for path in (cache / "programs").iterdir():  # a older than b, by a clear margin
        stamp = 1_000_000 if path.stem == keys[0] else 2_000_000
        os.utime(path, (stamp, stamp))
    assert program_cache.lookup(specs[0]) is not None  # a used again: now the newest
    load(specs[2], cached=True)  # three entries do not fit: b, least recently used, goes
    assert program_entries(cache) == {keys[0], keys[2]}
    assert program_cache.lookup(specs[1]) is None
    assert program_cache.lookup(specs[0]) is not None
    assert sum(p.stat().st_size for p in (cache / "programs").iterdir()) <= 2.5 * one


def test_a_simulation_over_the_cap_keeps_nothing_on_disk_and_stays_right(tmp_path, monkeypatch):
    """RIGC_CACHE_MAX=1: no entry fits, so the checkpoints are removed and no longer written;
    the evaluation is still the golden one (golden/belly_jiggle, frame 31, atol 1e-4)."""
    from helpers import forget_simulations
    from rigc.api import load

    cache = tmp_path / "cache"
    monkeypatch.setenv("RIGC_CACHE_DIR", str(cache))
    monkeypatch.setenv("RIGC_CACHE_MAX", "1")
    program = load(ROOT / "specs" / "belly_jiggle.yaml")
    torso = program.evaluate([31.0]).meshes["torso"][0]
    with np.load(ROOT / "golden" / "belly_jiggle" / "meshes.npz") as gold:
        frame = int(np.flatnonzero(gold["frames"] == 31.0)[0])
        np.testing.assert_allclose(torso, gold["torso"][frame], atol=1e-4)
    assert not any(p.is_file() for p in (cache / "sim").rglob("*")), list(cache.rglob("*"))
    monkeypatch.setenv("RIGC_CACHE_MAX", "2G")  # the control: with room, checkpoints stay
    forget_simulations(program)  # its simulation runs again (from nothing on disk)
    program.evaluate([31.0])
    assert len(list((cache / "sim").rglob("chunk*.npz"))) == 1
