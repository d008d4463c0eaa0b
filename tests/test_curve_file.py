"""Curve files: a long imported clip's keys beside the spec (rigc.io.curve_file).

The big import is checked against tests/gltf_reference.py (an independent glTF
evaluator); the file form against the inline form of the same clip, bit for bit.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from gltf_reference import Gltf
from rigc.compile.compiler import compile_file as compile_spec
from rigc.errors import SpecError
from rigc.io.curve_file import save_curves
from rigc.io.gltf_import import import_gltf
from rigc.spec.loader import MAX_FILE_BYTES

ASSETS = Path(__file__).parent / "data" / "gltf"  # the Khronos samples
FPS = 32.0  # key times k/32 s are exact in float32, so keys land on whole frames


def _quat(axis, angle):
    """(K, 4) xyzw unit quaternions about a fixed axis."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.column_stack([np.outer(np.sin(angle / 2), axis), np.cos(angle / 2)])


def write_long_clip(path: Path, frames: int, joints: int) -> None:
    """A GLB: a chain of `joints` joints, 6 skinned vertices, one LINEAR clip keyed on every
    one of `frames` frames (at FPS): every joint rotates, the root also translates.
    Four rotation tracks are shared by the joints, so the file stays under 1 MB."""
    rng = np.random.default_rng(7)
    times = (np.arange(frames) / FPS).astype(np.float32)
    t = times.astype(np.float64)
    tracks = [_quat(rng.normal(size=3), 0.2 * np.sin(2 * np.pi * t / (3 + k) + k))
              for k in range(4)]
    root_move = np.column_stack([np.sin(t), 0.1 * t, np.cos(t) - 1.0])
    rest_q = [_quat(rng.normal(size=3), np.array([0.3]))[0] for _ in range(joints)]
    offset = np.array([0.0, 0.05, 0.01])
    # rest world matrices, for the inverse bind matrices
    from scipy.spatial.transform import Rotation
    world = []
    for j in range(joints):
        local = np.eye(4)
        local[:3, :3] = Rotation.from_quat(rest_q[j]).as_matrix()
        local[:3, 3] = offset if j else 0.0
        world.append(local if j == 0 else world[-1] @ local)
    ibm = np.array([np.linalg.inv(m).T.reshape(-1) for m in world], dtype=np.float32)
    positions = rng.normal(size=(6, 3)).astype(np.float32)
    faces = np.array([0, 1, 2, 3, 4, 5], dtype=np.uint16)
    influences = np.array([[0, 50, 120, joints - 1], [10, 60, 130, 190], [20, 70, 140, 180],
                           [30, 80, 150, 170], [40, 90, 160, 5], [1, 2, 3, 4]], dtype=np.uint16)
    weights = rng.uniform(0.1, 1.0, size=(6, 4))
    weights = (weights / weights.sum(axis=1, keepdims=True)).astype(np.float32)

    blob, views, accessors = bytearray(), [], []

    def add(array, kind, component, target=None):
        while len(blob) % 4:
            blob.append(0)
        data = np.ascontiguousarray(array).tobytes()
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data),
                                          target=target))
        blob.extend(data)
        extra = {}
        if kind == "SCALAR" and component == pygltflib.FLOAT:
            extra = {"min": [float(array.min())], "max": [float(array.max())]}
        if kind == "VEC3" and target == pygltflib.ARRAY_BUFFER:
            extra = {"min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()}
        accessors.append(pygltflib.Accessor(bufferView=len(views) - 1, componentType=component,
                                            count=len(array), type=kind, **extra))
        return len(accessors) - 1

    pos = add(positions, "VEC3", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER)
    idx = add(faces, "SCALAR", pygltflib.UNSIGNED_SHORT, pygltflib.ELEMENT_ARRAY_BUFFER)
    jnt = add(influences, "VEC4", pygltflib.UNSIGNED_SHORT, pygltflib.ARRAY_BUFFER)
    wgt = add(weights, "VEC4", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER)
    inv = add(ibm, "MAT4", pygltflib.FLOAT)
    time_acc = add(times, "SCALAR", pygltflib.FLOAT)
    rot_acc = [add(q.astype(np.float32), "VEC4", pygltflib.FLOAT) for q in tracks]
    move_acc = add(root_move.astype(np.float32), "VEC3", pygltflib.FLOAT)

    nodes = [pygltflib.Node(name=f"bone{j}", rotation=rest_q[j].tolist(),
                            translation=(offset if j else np.zeros(3)).tolist(),
                            children=[j + 1] if j + 1 < joints else [])
             for j in range(joints)]
    nodes.append(pygltflib.Node(name="skin", mesh=0, skin=0))
    samplers = [pygltflib.AnimationSampler(input=time_acc, output=a) for a in rot_acc]
    samplers.append(pygltflib.AnimationSampler(input=time_acc, output=move_acc))
    channels = [pygltflib.AnimationChannel(sampler=j % 4, target=pygltflib.AnimationChannelTarget(
        node=j, path="rotation")) for j in range(joints)]
    channels.append(pygltflib.AnimationChannel(sampler=4, target=pygltflib.AnimationChannelTarget(
        node=0, path="translation")))
    prim = pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=pos, JOINTS_0=jnt,
                                                               WEIGHTS_0=wgt), indices=idx)
    doc = pygltflib.GLTF2(
        scene=0, scenes=[pygltflib.Scene(nodes=[0, joints])], nodes=nodes,
        meshes=[pygltflib.Mesh(primitives=[prim])],
        skins=[pygltflib.Skin(joints=list(range(joints)), inverseBindMatrices=inv)],
        animations=[pygltflib.Animation(name="long", samplers=samplers, channels=channels)],
        accessors=accessors, bufferViews=views, buffers=[pygltflib.Buffer(byteLength=len(blob))])
    doc.set_binary_blob(bytes(blob))
    doc.save(str(path))


def rigc(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rigc.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("long")
    glb = folder / "long.glb"
    write_long_clip(glb, frames=10_000, joints=200)
    return glb


@pytest.mark.slow  # about 18 s: the import, the bake and the reference at 2,000,000 keys
def test_a_10000_frame_200_joint_import_bakes_as_the_gltf_moves(long_clip):
    folder = long_clip.parent
    res = rigc("import", long_clip, "-o", folder / "long.yaml", "--fps", FPS, cwd=folder)
    assert res.returncode == 0, res.stderr
    spec = folder / "long.yaml"
    assert (folder / "long.anim.npz").is_file()  # 200 quaternion curves + 3 translations
    assert spec.stat().st_size < MAX_FILE_BYTES // 16
    text = spec.read_text()
    assert ("bone0.rotate: {file: long.anim.npz, quaternionCurve: bone0.rotate, "
            "interpolation: linear}") in text
    with np.load(folder / "long.anim.npz") as npz:
        assert len(npz.files) == 200 + 3
        assert npz["bone7.rotate"].shape == (10_000, 5)  # frame, x, y, z, w
    res = rigc("bake", spec, "--frames", "0:9999", "-o", folder / "long.npz", cwd=folder)
    assert res.returncode == 0, res.stderr
    ref = Gltf(long_clip)
    with np.load(folder / "long.npz") as baked:
        assert np.array_equal(baked["frames"], np.arange(10_000.0))
        for frame in (0, 1, 4321, 9999):
            expect = ref.skinned_points(200, frame / FPS, 0)[0]
            assert np.abs(baked["skin"][frame] - expect).max() < 2e-5 * max(1, np.abs(expect).max())
    program = compile_spec(spec)
    exact = program.evaluate(np.array([0.0, 4321.0, 9999.0])).meshes["skin"]
    for k, frame in enumerate((0, 4321, 9999)):
        expect = ref.skinned_points(200, frame / FPS, 0)[0]
        assert np.abs(exact[k] - expect).max() < 1e-6  # float32 keys through 200 joints


@pytest.mark.slow  # about 6 s: converting the 2,000,000 keys before refusing
def test_forcing_a_too_long_clip_inline_is_refused_before_anything_is_written(long_clip,
                                                                               tmp_path):
    res = rigc("import", long_clip, "-o", tmp_path / "big.yaml", "--fps", FPS, "--inline-anim",
               cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert "more than the 16777216 bytes rigc reads" in res.stderr
    assert "without --inline-anim" in res.stderr and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []


def _spec_pair(tmp_path: Path, name: str):
    src = ASSETS / f"{name}.gltf"
    inline = import_gltf(src, tmp_path / "inline" / "a.yaml", anim_keys="inline").spec
    in_file = import_gltf(src, tmp_path / "file" / "a.yaml", anim_keys="file").spec
    return inline, in_file


@pytest.mark.parametrize("name", ["RiggedSimple", "RiggedFigure"])
def test_the_file_form_bakes_bit_for_bit_as_the_inline_form(tmp_path, name):
    (tmp_path / "inline").mkdir()
    (tmp_path / "file").mkdir()
    inline, in_file = _spec_pair(tmp_path, name)
    assert "keys:" in inline.read_text() and "keys:" not in in_file.read_text()
    assert "file: a.anim.npz" in in_file.read_text()
    assert not (tmp_path / "inline" / "a.anim.npz").exists()
    a, b = compile_spec(inline), compile_spec(in_file)
    lo, hi = a.frame_range
    frames = np.linspace(lo - 5, hi + 5, 301)  # between keys and beyond both ends too
    ra, rb = a.evaluate(frames), b.evaluate(frames)
    assert ra.meshes.keys() == rb.meshes.keys()
    for mesh in ra.meshes:
        assert np.array_equal(ra.meshes[mesh], rb.meshes[mesh])
    assert str(in_file.parent / "a.anim.npz") in b.sources


def test_a_small_clip_goes_inline_by_default_and_a_long_one_to_a_file(tmp_path):
    report = import_gltf(ASSETS / "RiggedSimple.gltf", tmp_path / "s.yaml")
    assert [p.name for p in report.files] == ["s.yaml", "s.Cylinder.obj",
                                              "s.Cylinder.weights.npz"]
    assert "keys:" in (tmp_path / "s.yaml").read_text()


@pytest.mark.parametrize("limit, in_file", [(350, False), (349, True)])
def test_the_inline_limit_counts_the_clips_keys(tmp_path, monkeypatch, limit, in_file):
    import rigc.io.gltf_import as gi

    # RiggedSimple: 7 curves (its rotation is one quaternion curve) of 50 keys each
    monkeypatch.setattr(gi, "INLINE_MAX_KEYS", limit)
    import_gltf(ASSETS / "RiggedSimple.gltf", tmp_path / "s.yaml")
    assert (tmp_path / "s.anim.npz").exists() == in_file
    assert ("keys:" in (tmp_path / "s.yaml").read_text()) != in_file


# -- errors, located in the spec -----------------------------------------------------------

SPEC = """rigc: 1
name: t
joints:
  - {name: a}
animation:
  a.rotateX: {file: %s, curve: %s, tangents: linear}
"""


def _write(tmp_path: Path, file: str = "t.anim.npz", curve: str = "a.rotateX",
           keys=((0.0, 0.0), (10.0, 30.0))) -> Path:
    spec = tmp_path / "t.yaml"
    spec.write_text(SPEC % (file, curve))
    if keys is not None:
        np.savez(tmp_path / "t.anim.npz", **{"a.rotateX": np.array(keys, dtype=float)})
    return spec


def _error(spec: Path) -> str:
    res = rigc("build", spec, "-o", spec.parent / "out", cwd=spec.parent)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    return res.stderr


def test_a_file_curve_evaluates_its_keys_with_the_entry_rules(tmp_path):
    spec = tmp_path / "t.yaml"
    spec.write_text(SPEC.replace("tangents: linear", "tangents: linear, infinity: linear")
                    % ("t.anim.npz", "a.rotateX"))
    save_curves(tmp_path / "t.anim.npz", {"a.rotateX": np.array([[0.0, 0.0], [10.0, 30.0]])})
    program = compile_spec(spec)
    # linear through (0, 0) and (10, 30) and linear beyond: 3 degrees a frame about x
    frames = np.array([-2.0, 5.0, 20.0])
    world = program.evaluate(frames).matrices["a"]
    angle = np.radians(3.0 * frames)
    assert np.allclose(world[:, 1, 1], np.cos(angle)) and np.allclose(world[:, 2, 1],
                                                                      np.sin(angle))
    assert str(tmp_path / "t.anim.npz") in program.sources
    before = program.spec_hash
    save_curves(tmp_path / "t.anim.npz", {"a.rotateX": np.array([[0.0, 0.0], [10.0, 31.0]])})
    assert compile_spec(spec).spec_hash != before  # the file's content is part of the hash


@pytest.mark.parametrize("setup, message, column_of", [
    (dict(file="gone.anim.npz", keys=None), "file 'gone.anim.npz' not found", "file"),
    (dict(curve="a.rotateY"), "curve file 't.anim.npz' has no curve 'a.rotateY'", "curve"),
    (dict(keys=(0.0, 1.0, 2.0)), "curve 'a.rotateX' in 't.anim.npz' has shape (3,)", "curve"),
    (dict(keys=((0.0, 1.0, 2.0), (1.0, 2.0, 3.0))), "has shape (2, 3); a curve is (keys, 2)",
     "curve"),
    (dict(keys=((5.0, 1.0), (2.0, 2.0))), "curve 'a.rotateX' in 't.anim.npz': key times must be strictly "
     "increasing (key 1 at frame 2 after frame 5)", "curve"),
    (dict(file="../t.anim.npz"), "file reference '../t.anim.npz' escapes the spec's folder",
     "file"),
])
def test_curve_file_errors_are_located_at_the_entry(tmp_path, setup, message, column_of):
    spec = _write(tmp_path, **setup)
    err = _error(spec)
    lines = spec.read_text().splitlines()
    line = next(k for k, text in enumerate(lines, 1) if "a.rotateX:" in text)
    col = lines[line - 1].index(f"{column_of}:") + len(column_of) + 3  # 1-based, at the value
    assert f"t.yaml:{line}:{col}: error:" in err, err
    assert message in err, err


def test_an_import_larger_than_rigc_reads_is_refused_with_nothing_written(tmp_path,
                                                                          monkeypatch):
    import rigc.io.gltf_import as gi

    monkeypatch.setattr(gi, "MAX_FILE_BYTES", 1500)  # RiggedSimple's spec is ~2 KB even so
    with pytest.raises(SpecError, match="the imported spec would be [0-9]+ bytes, more than "
                       "the 1500 bytes rigc reads even with the animation in a curve file"):
        import_gltf(ASSETS / "RiggedSimple.gltf", tmp_path / "s.yaml", anim_keys="file")
    assert list(tmp_path.iterdir()) == []


def test_a_forced_inline_clip_too_large_to_read_back_is_refused(tmp_path, monkeypatch):
    import rigc.io.gltf_import as gi

    monkeypatch.setattr(gi, "MAX_FILE_BYTES", 10_000)  # its 450 keys inline are ~18 KB
    with pytest.raises(SpecError, match="the imported spec would be [0-9]+ bytes, more than "
                       "the 10000 bytes rigc reads; import without --inline-anim"):
        import_gltf(ASSETS / "RiggedSimple.gltf", tmp_path / "s.yaml", anim_keys="inline")
    assert list(tmp_path.iterdir()) == []
    import_gltf(ASSETS / "RiggedSimple.gltf", tmp_path / "s.yaml", anim_keys="file")
    assert len((tmp_path / "s.yaml").read_bytes()) <= 10_000


@pytest.mark.parametrize("order", ["xyz", "yzx", "zxy", "xzy", "zyx", "yxz"])
def test_euler_keys_in_one_pass_equal_the_keys_solved_one_by_one(order):
    from scipy.spatial.transform import Rotation

    from rigc.io.rotation_keys import _euler_keys_one_by_one, euler_keys

    rng = np.random.default_rng(3)
    rough = Rotation.random(400, random_state=rng).as_matrix()  # both solutions get taken
    spin = np.linspace(0, 30 * np.pi, 400)  # many whole turns to unwrap
    turning = Rotation.from_euler("xyz", np.column_stack([spin, 0.4 * np.sin(spin),
                                                          0.5 * spin])).as_matrix()
    for mats in (rough, turning):
        assert np.array_equal(euler_keys(mats, order), _euler_keys_one_by_one(mats, order))
    assert np.abs(np.diff(euler_keys(turning, order), axis=0)).max() < 90.0  # unwrapped
