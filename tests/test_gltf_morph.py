"""glTF morph targets import as a blendShape before the skin cluster, with weight curves.

The fixture is built here with pygltflib: two joints skinning a strip, three morph
targets (one dense, one sparse with no bufferView, one sparse over a dense base), default
mesh weights, a weights channel of each interpolation (STEP, LINEAR, CUBICSPLINE), joint
translation and scale keys. rigc's bake is checked against tests/gltf_reference.py (the
glTF spec's morph-then-skin equations, written independently).
"""

from __future__ import annotations

import numpy as np
import pygltflib as g
import pytest
from click.testing import CliRunner

from gltf_reference import SparseGltf
from rigc.api import load
from rigc.io.gltf_import import import_gltf

FPS = 24.0
KEY_TIMES = np.array([0.0, 0.3, 0.55, 1.0])  # fractional frames 7.2 and 13.2
NAMES = ["smile", "brow.L", "jaw"]


class Blob:
    """One buffer; add() appends an array (4-byte aligned) and returns its accessor."""

    def __init__(self, doc: g.GLTF2):
        self.doc, self.data = doc, bytearray()

    def view(self, array: np.ndarray) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        self.doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(self.data),
                                                 byteLength=array.nbytes))
        self.data += array.tobytes()
        return len(self.doc.bufferViews) - 1

    def add(self, array: np.ndarray, kind: str, ctype: int = g.FLOAT, sparse=None,
            base: bool = True) -> int:
        array = np.ascontiguousarray(array)
        count = len(array) if array.ndim else 1
        acc = g.Accessor(bufferView=self.view(array) if base else None, componentType=ctype,
                         count=count, type=kind)
        if kind == "SCALAR" and ctype == g.FLOAT:
            acc.min, acc.max = [float(array.min())], [float(array.max())]
        if sparse is not None:
            rows, values = sparse
            acc.sparse = g.Sparse(count=len(rows), indices=g.AccessorSparseIndices(
                bufferView=self.view(rows.astype(np.uint16)), componentType=g.UNSIGNED_SHORT),
                values=g.AccessorSparseValues(bufferView=self.view(values.astype(np.float32))))
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1


def strip(n: int = 6):
    """(V, 3) points of a 2 x n strip along x, (F, 3) triangles."""
    xs = np.linspace(0.0, 2.0, n)
    pts = np.array([[x, y, 0.0] for x in xs for y in (0.0, 0.5)], dtype=np.float32)
    faces = [[2 * i, 2 * i + 2, 2 * i + 1] for i in range(n - 1)] + \
        [[2 * i + 1, 2 * i + 2, 2 * i + 3] for i in range(n - 1)]
    return pts, np.array(faces, dtype=np.uint16)


def morph_fixture(path, interpolation: str, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    doc = g.GLTF2(asset=g.Asset(version="2.0"), scene=0, scenes=[g.Scene(nodes=[0, 2])])
    blob = Blob(doc)
    pts, faces = strip()
    v = len(pts)
    w1 = np.clip(pts[:, 0] / 2.0, 0.0, 1.0)
    joints = np.zeros((v, 4), np.uint16)
    joints[:, 1] = 1
    weights = np.zeros((v, 4), np.float32)
    weights[:, 0], weights[:, 1] = 1.0 - w1, w1
    dense = rng.normal(0, 0.1, (v, 3)).astype(np.float32)
    rows = np.array([1, 4, 9])
    base = rng.normal(0, 0.05, (v, 3)).astype(np.float32)
    attrs = g.Attributes(POSITION=blob.add(pts, "VEC3"), JOINTS_0=blob.add(joints, "VEC4",
                                                                            g.UNSIGNED_SHORT),
                         WEIGHTS_0=blob.add(weights, "VEC4"))
    targets = [{"POSITION": blob.add(dense, "VEC3")},
               {"POSITION": blob.add(np.zeros((v, 3), np.float32), "VEC3", base=False,
                                     sparse=(rows, rng.normal(0, 0.2, (3, 3))))},
               {"POSITION": blob.add(base, "VEC3", sparse=(rows[:2], rng.normal(0, 0.2, (2, 3))))}]
    prim = g.Primitive(attributes=attrs, indices=blob.add(faces.reshape(-1), "SCALAR",
                                                          g.UNSIGNED_SHORT), targets=targets)
    doc.meshes.append(g.Mesh(primitives=[prim], weights=[0.25, 0.0, -0.5],
                             extras={"targetNames": NAMES}))
    rest = [np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])]
    doc.nodes += [g.Node(name="root", children=[1], translation=rest[0].tolist(),
                         rotation=[0.0, 0.0, 0.38268343, 0.92387953]),
                  g.Node(name="tip", translation=rest[1].tolist()),
                  g.Node(name="body", mesh=0, skin=0)]
    root_world = np.eye(4)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    root_world[:2, :2] = [[c, -s], [s, c]]
    tip_world = root_world.copy()
    tip_world[:3, 3] = root_world[:3, :3] @ rest[1]
    ibm = np.stack([np.linalg.inv(root_world), np.linalg.inv(tip_world)])
    doc.skins.append(g.Skin(joints=[0, 1], inverseBindMatrices=blob.add(
        ibm.transpose(0, 2, 1).reshape(-1, 16).astype(np.float32), "MAT4")))
    k = len(KEY_TIMES)
    times = blob.add(KEY_TIMES.astype(np.float32), "SCALAR")
    count = 3 * k if interpolation == "CUBICSPLINE" else k
    morph_w = rng.uniform(-0.5, 1.5, (count, 3)).astype(np.float32)
    tip_t = (rest[1] + rng.normal(0, 0.3, (k, 3))).astype(np.float32)
    root_s = rng.uniform(0.8, 1.2, (k, 3)).astype(np.float32)
    doc.animations.append(g.Animation(name="clip", samplers=[
        g.AnimationSampler(input=times, output=blob.add(morph_w.reshape(-1), "SCALAR"),
                           interpolation=interpolation),
        g.AnimationSampler(input=times, output=blob.add(tip_t, "VEC3")),
        g.AnimationSampler(input=times, output=blob.add(root_s, "VEC3"))], channels=[
        g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=2, path="weights")),
        g.AnimationChannel(sampler=1, target=g.AnimationChannelTarget(node=1, path="translation")),
        g.AnimationChannel(sampler=2, target=g.AnimationChannelTarget(node=0, path="scale"))]))
    doc.buffers.append(g.Buffer(byteLength=len(blob.data)))
    doc.set_binary_blob(bytes(blob.data))
    doc.save_binary(str(path))


def worst(program, ref: SparseGltf, times: np.ndarray) -> float:
    got = program.evaluate(times * FPS).meshes["body"]
    return max(float(np.abs(ref.skinned_points(2, t, 0)[0] - got[k]).max())
               for k, t in enumerate(times))


@pytest.mark.parametrize("interpolation", ["STEP", "LINEAR", "CUBICSPLINE"])
def test_morph_targets_and_weight_curves_match_the_gltf_equations(interpolation, tmp_path):
    src = tmp_path / "morph.glb"
    morph_fixture(src, interpolation)
    report = import_gltf(src, tmp_path / "morph.yaml")
    assert not any("not imported" in n and "morph" in n for n in report.notes), report.notes
    program = load(report.spec)
    ref = SparseGltf(src)
    pts = ref.accessor(ref.doc.meshes[0].primitives[0].attributes.POSITION)
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    # exact anywhere (CUBICSPLINE through keys with glTF's slopes): key times, midpoints,
    # fractional frames
    mids = (KEY_TIMES[:-1] + KEY_TIMES[1:]) / 2
    times = np.concatenate([KEY_TIMES, mids, [0.123, 0.77]])
    assert worst(program, ref, times) <= 1e-5 * size
    # the morphs matter: the same skin without them is far off
    unmorphed = max(float(np.abs(ref.skinned_points(2, t, 0, morphs=False)[0]
                                 - ref.skinned_points(2, t, 0)[0]).max()) for t in times)
    assert unmorphed > 100 * 1e-5 * size


def test_blendshape_comes_before_the_skin_with_named_targets_and_default_weights(tmp_path):
    import yaml

    src = tmp_path / "morph.glb"
    morph_fixture(src, "LINEAR")
    report = import_gltf(src, tmp_path / "morph.yaml")
    spec = yaml.safe_load(report.spec.read_text())
    assert [d["type"] for d in spec["deformers"]] == ["blendShape", "skinCluster"]
    shape = spec["deformers"][0]
    assert [t["name"] for t in shape["targets"]] == ["smile", "brow_L", "jaw"]
    assert [t.get("weight", 0.0) for t in shape["targets"]] == [0.25, 0.0, -0.5]
    # the sparse target with no base holds exactly its three listed rows
    assert [d[0] for d in shape["targets"][1]["deltas"]] == [1, 4, 9]
    assert "body_blendShape.jaw" in spec["animation"]


def test_many_delta_rows_go_to_npz_files_beside_the_spec(tmp_path, monkeypatch):
    from rigc.io import shape_entries

    src = tmp_path / "morph.glb"
    morph_fixture(src, "LINEAR")
    inline = load(import_gltf(src, tmp_path / "inline.yaml").spec)
    monkeypatch.setattr(shape_entries, "INLINE_DELTA_ROWS", 0)
    report = import_gltf(src, tmp_path / "files.yaml")
    assert {f.name for f in report.files if f.name.endswith(".delta.npz")} == {
        f"files.body.{t}.delta.npz" for t in ("smile", "brow_L", "jaw")}
    frames = KEY_TIMES * FPS
    np.testing.assert_array_equal(load(report.spec).evaluate(frames).meshes["body"],
                                  inline.evaluate(frames).meshes["body"])


RIG = """rigc: 1
name: morphed
units: m
fps: 24
frames: "0:12"
joints:
  - {name: a, translate: [0, 0, 0]}
  - {name: b, parent: a, translate: [1, 0, 0]}
  - {name: c, parent: b, translate: [1, 0, 0]}
meshes:
  - {name: bar, tube: {along: [a, b, c], radius: 0.2, ringsPerSegment: 2, sides: 4}}
deformers:
  - type: blendShape
    name: face
    mesh: bar
    targets:
      - {name: up, deltas: [[0, 0, 0.3, 0], [5, 0, 0.2, 0.1]]}
      - {name: out, weight: 0.5, deltas: [[2, 0.1, 0, 0]]}
  - {type: skinCluster, mesh: bar, influences: [a, b, c]}
animation:
  face.up: {keys: [[0, 0], [12, 1]], tangents: linear}
  b.translateY: {keys: [[0, 0], [12, 0.5]], tangents: linear}
"""


def test_a_rigc_glb_with_morph_targets_imports_the_same_targets(tmp_path):
    from rigc.io.gltf_export import export_gltf
    from rigc.io.rigview import rig_export

    (tmp_path / "rig.yaml").write_text(RIG)
    program = load(tmp_path / "rig.yaml")
    frames = np.arange(0.0, 13.0)
    export_gltf(rig_export(program, frames), tmp_path / "rig.glb")
    back = load(import_gltf(tmp_path / "rig.glb", tmp_path / "back.yaml").spec)
    (op,) = [o for o in back.ops if o.OPCODE == "blendShape"]
    (orig,) = [o for o in program.ops if o.OPCODE == "blendShape"]
    assert op.target_names == orig.target_names == ["up", "out"]
    np.testing.assert_array_equal(op.index, orig.index)
    np.testing.assert_allclose(op.delta, orig.delta, atol=1e-7)  # float32 in the file
    size = 2.0
    np.testing.assert_allclose(back.evaluate(frames).meshes["bar"],
                               program.evaluate(frames).meshes["bar"], atol=1e-5 * size)


def test_a_clip_layer_says_it_leaves_morph_weights_out(tmp_path):
    from rigc.api import animation_layer

    src = tmp_path / "morph.glb"
    morph_fixture(src, "LINEAR")
    report = import_gltf(src, tmp_path / "morph.yaml")
    layer = animation_layer(src)
    load(report.spec, anim=layer)
    assert any("weight animation of 'body' not layered" in n for n in layer.notes)


def test_a_target_with_the_wrong_vertex_count_is_a_clear_error(tmp_path):
    from rigc.cli import main

    src = tmp_path / "morph.gltf"
    morph_fixture(tmp_path / "morph.glb", "LINEAR")
    doc = g.GLTF2().load(str(tmp_path / "morph.glb"))
    doc.accessors[doc.meshes[0].primitives[0].targets[0]["POSITION"]].count = 5
    doc.convert_buffers(g.BufferFormat.DATAURI)
    doc.save(str(src))
    res = CliRunner().invoke(main, ["import", str(src), "-o", str(tmp_path / "x.yaml")])
    assert res.exit_code == 2
    assert "mesh 'body' morph target 0 has 5 positions; the mesh has 12 vertices" in res.output
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.parametrize("damage, message", [
    ("count", "mesh 'body': 29 triangle indices do not make whole triangles"),  # 10 faces - 1
    ("range", "mesh 'body': a triangle names a vertex outside 0..11"),
])
def test_triangle_indices_that_are_not_whole_triangles_of_its_vertices_are_exit_2(
        tmp_path, damage, message):
    """A primitive's indices: a count that is not a multiple of three, or an index past its
    vertices (before: a reshape error or the OBJ writer's check, exit 3)."""
    from rigc.cli import main

    src = tmp_path / "damaged.gltf"
    morph_fixture(tmp_path / "morph.glb", "LINEAR")
    doc = g.GLTF2().load(str(tmp_path / "morph.glb"))
    accessor = doc.accessors[doc.meshes[0].primitives[0].indices]
    if damage == "count":
        accessor.count -= 1
    else:
        view = doc.bufferViews[accessor.bufferView]
        blob = bytearray(doc.binary_blob())
        at = (view.byteOffset or 0) + (accessor.byteOffset or 0)
        width = {5121: 1, 5123: 2, 5125: 4}[accessor.componentType]
        blob[at:at + width] = (200).to_bytes(width, "little")
        doc.set_binary_blob(bytes(blob))
    doc.convert_buffers(g.BufferFormat.DATAURI)
    doc.save(str(src))
    res = CliRunner().invoke(main, ["import", str(src), "-o", str(tmp_path / "x.yaml")])
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert not (tmp_path / "x.yaml").exists()


def _damaged_import(tmp_path, damage) -> str:
    """rigc import of the morph fixture after `damage(doc)` (a pygltflib document); the
    exit code must be 2 and nothing written: returns the message."""
    from rigc.cli import main

    morph_fixture(tmp_path / "morph.glb", "LINEAR")
    doc = g.GLTF2().load(str(tmp_path / "morph.glb"))
    damage(doc)
    doc.convert_buffers(g.BufferFormat.DATAURI)
    doc.save(str(tmp_path / "damaged.gltf"))
    res = CliRunner().invoke(main, ["import", str(tmp_path / "damaged.gltf"),
                                    "-o", str(tmp_path / "x.yaml")])
    assert res.exit_code == 2, res.output
    assert not (tmp_path / "x.yaml").exists()
    return res.output


def _set(obj, name, value):
    setattr(obj, name, value)


@pytest.mark.parametrize("damage, message", [
    (lambda d: _set(d.animations[0].channels[0], "target", None),
     "a channel of animation 0 has no target node or sampler"),
    (lambda d: _set(d.animations[0].channels[0], "sampler", 99),
     "a channel of animation 0 has no target node or sampler"),
    (lambda d: _set(d.nodes[0], "children", [0]), "node 0 is its own ancestor"),
    (lambda d: _set(d.meshes[0].primitives[0], "indices", 99),
     "a primitive of mesh 0 names no accessor"),
    (lambda d: _set(d.accessors[d.meshes[0].primitives[0].attributes.POSITION], "type", "VEC2"),
     "mesh 'body' POSITION: accessor 0 is not a VEC3 accessor"),
    (lambda d: _set(d.accessors[d.meshes[0].primitives[0].attributes.POSITION], "count", -4),
     "mesh 'body' POSITION: accessor 0 is not a VEC3 accessor"),
    (lambda d: _set(d.bufferViews[0], "byteLength", 10**9),
     "bufferView 0 does not lie within its buffer"),
    (lambda d: _set(d.animations[0].samplers[0], "interpolation", "BOUNCY"),
     "interpolation 'BOUNCY' is not LINEAR, STEP or CUBICSPLINE"),
])
def test_a_gltf_whose_numbers_name_nothing_is_exit_2(tmp_path, damage, message):
    """Found by fuzzing the JSON of an exported glTF (an index, type, count or name replaced):
    each was a KeyError, IndexError, TypeError or a numpy shape error (exit 3) before."""
    assert message in _damaged_import(tmp_path, damage)
