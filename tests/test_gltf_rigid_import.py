"""glTF meshes without a skin import as rigc meshes that follow their node exactly.

The file is generated here from the glTF spec (pygltflib writes it; nothing comes from
rigc's exporter): an animated parent `arm` (LINEAR rotation, CUBICSPLINE translation),
under it an animated mesh node `lid` (CUBICSPLINE rotation, STEP scale, LINEAR morph
weights of two targets), under that a still mesh node `gem` of two primitives, and a
mesh node `floor` at the scene root that never leaves identity, and a still mesh node
`base` at identity whose child `pin` (the same glTF mesh) is placed, so base is kept. Key times are not
whole frames. rigc's bake of the import must equal the numpy reference of the glTF
rules (tests/gltf_reference.py: world matrix · (p + Σ w·d)) at every key time and at
every midpoint, to 1e-5 × the model's size (its rest bounding-box diagonal).
"""

from __future__ import annotations

import base64

import numpy as np
import pygltflib
import pytest
import yaml
from scipy.spatial.transform import Rotation

from gltf_reference import Gltf
from rigc.api import animation_layer, load
from rigc.errors import SpecError
from rigc.io.gltf_import import import_gltf

FPS = 24.0
REL_TOL = 1e-5
TIMES = np.array([0.0, 0.3, 0.95, 1.6])  # s: frames 0, 7.2, 22.8, 38.4


class _Writer:
    """Accessors in one data-URI buffer (float32 unless told), 4-byte aligned."""

    def __init__(self):
        self.doc = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0"), scene=0)
        self.blob = bytearray()

    def add(self, array, kind: str, component: int = pygltflib.FLOAT) -> int:
        dtype = "<u2" if component == pygltflib.UNSIGNED_SHORT else "<f4"
        data = np.ascontiguousarray(array, dtype=dtype)
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob),
                                                         byteLength=data.nbytes))
        self.blob += data.tobytes()
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[kind]
        acc = pygltflib.Accessor(bufferView=len(self.doc.bufferViews) - 1,
                                 componentType=component, count=data.size // width, type=kind)
        if array is TIMES:
            acc.min, acc.max = [float(TIMES[0])], [float(TIMES[-1])]
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def primitive(self, points, targets=()) -> pygltflib.Primitive:
        faces = np.arange(len(points) // 3 * 3)
        return pygltflib.Primitive(
            attributes=pygltflib.Attributes(POSITION=self.add(points, "VEC3")),
            indices=self.add(faces, "SCALAR", pygltflib.UNSIGNED_SHORT),
            targets=[{"POSITION": self.add(d, "VEC3")} for d in targets])

    def save(self, path) -> None:
        self.doc.buffers.append(pygltflib.Buffer(
            byteLength=len(self.blob),
            uri="data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()))
        self.doc.save(str(path))


def _rigid_gltf(path) -> None:
    rng = np.random.default_rng(18)
    w = _Writer()
    quats = lambda n, seed: Rotation.random(n, random_state=seed).as_quat()  # noqa: E731
    w.doc.nodes = [
        pygltflib.Node(name="arm", children=[1], translation=[0.1, 0.2, 0.3]),
        pygltflib.Node(name="lid", mesh=0, children=[2], translation=[0.5, 0.0, -0.2],
                       rotation=quats(1, 1)[0].tolist(), scale=[1.0, 1.5, 0.8]),
        pygltflib.Node(name="gem", mesh=1, translation=[0.0, 0.4, 0.1],
                       rotation=quats(1, 2)[0].tolist()),
        pygltflib.Node(name="floor", mesh=2),
        pygltflib.Node(name="base", mesh=3, children=[5]),  # still, but the parent of pin
        pygltflib.Node(name="pin", mesh=3, translation=[0.0, 0.0, 0.7])]  # the same mesh
    w.doc.scenes = [pygltflib.Scene(nodes=[0, 3, 4])]
    lid = rng.uniform(-0.3, 0.3, (6, 3))
    w.doc.meshes = [
        pygltflib.Mesh(name="lid", weights=[0.0, 0.0], extras={"targetNames": ["open", "bulge"]},
                       primitives=[w.primitive(lid, rng.uniform(-0.1, 0.1, (2, 6, 3)))]),
        pygltflib.Mesh(name="gem", primitives=[w.primitive(rng.uniform(-0.2, 0.2, (3, 3))),
                                               w.primitive(rng.uniform(-0.2, 0.2, (3, 3)))]),
        pygltflib.Mesh(name="floor", primitives=[w.primitive(rng.uniform(-1, 1, (3, 3)))]),
        pygltflib.Mesh(name="peg", primitives=[w.primitive(rng.uniform(-0.1, 0.1, (3, 3)))])]
    anim = pygltflib.Animation(name="open")
    time_acc = w.add(TIMES, "SCALAR")

    def channel(node: int, target: str, values, kind: str, interpolation: str) -> None:
        anim.samplers.append(pygltflib.AnimationSampler(
            input=time_acc, output=w.add(values, kind), interpolation=interpolation))
        anim.channels.append(pygltflib.AnimationChannel(
            sampler=len(anim.samplers) - 1,
            target=pygltflib.AnimationChannelTarget(node=node, path=target)))

    def cubic(values, slope: float):  # (3K, w) rows: in-tangent, value, out-tangent per key
        tangents = rng.uniform(-slope, slope, (2,) + values.shape)
        return np.stack([tangents[0], values, tangents[1]], axis=1).reshape(-1, values.shape[1])

    channel(0, "rotation", quats(4, 3), "VEC4", "LINEAR")
    channel(0, "translation", cubic(rng.uniform(-0.5, 0.5, (4, 3)), 1.0), "VEC3", "CUBICSPLINE")
    channel(1, "rotation", cubic(quats(4, 4), 0.5), "VEC4", "CUBICSPLINE")
    channel(1, "scale", rng.uniform(0.6, 1.4, (4, 3)), "VEC3", "STEP")
    channel(1, "weights", rng.uniform(0.0, 1.0, (4, 2)).reshape(-1), "SCALAR", "LINEAR")
    w.doc.animations = [anim]
    w.save(path)


WANT = {"lid": (1, 0), "gem_0": (2, 0), "gem_1": (2, 1), "floor": (3, 0), "base": (4, 0),
        "pin": (5, 0)}  # rigc mesh: (glTF node, primitive)


def _size(g: Gltf) -> float:
    """The diagonal of the rest bounding box of every mesh, in world space."""
    rest = np.concatenate([g.rigid_points(n, 0.0, None)[p] for n, p in WANT.values()])
    return float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))


def _imported(tmp_path):
    path = tmp_path / "rigid.gltf"
    _rigid_gltf(path)
    return path, import_gltf(path, tmp_path / "rigid.yaml", fps=FPS)


def test_animated_rigid_meshes_under_an_animated_parent_follow_the_glTF_rules(tmp_path):
    path, report = _imported(tmp_path)
    g = Gltf(path)
    times = np.sort(np.concatenate([TIMES, (TIMES[:-1] + TIMES[1:]) / 2]))
    size = _size(g)
    baked = load(report.spec).evaluate(times * FPS).meshes
    assert sorted(baked) == sorted(WANT)
    for mesh, (node, prim) in WANT.items():
        reference = np.array([g.rigid_points(node, t, 0)[prim] for t in times])
        worst = float(np.abs(baked[mesh] - reference).max())
        assert worst < REL_TOL * size, (mesh, worst, size)
    # the morph targets matter: the lid moved by its node alone is far from the bake
    base = g.accessor(g.doc.meshes[0].primitives[0].attributes.POSITION)
    worlds = [g.worlds(g.locals_at(t, 0)[0])[1] for t in times]
    unmorphed = np.array([base @ m[:3, :3].T + m[:3, 3] for m in worlds])
    assert float(np.abs(baked["lid"] - unmorphed).max()) > 1000 * REL_TOL * size


def test_rigid_nodes_are_kept_in_the_hierarchy_and_the_notes_say_how(tmp_path):
    _, report = _imported(tmp_path)
    spec = yaml.safe_load(report.spec.read_text())
    parents = {t["name"]: t.get("parent") for t in spec["transforms"]}
    assert parents == {"arm": None, "lid_transform": "arm", "gem_transform": "lid_transform",
                       "base_transform": None, "pin_transform": "base_transform"}
    skins = {d["mesh"]: d for d in spec["deformers"] if d["type"] == "skinCluster"}
    assert sorted(skins) == ["base", "gem_0", "gem_1", "lid", "pin"]  # floor: a plain mesh
    assert skins["lid"]["influences"] == ["lid_transform"]
    assert [d["mesh"] for d in spec["deformers"] if d["type"] == "blendShape"] == ["lid"]
    assert not any("not imported" in n and "skin" in n for n in report.notes), report.notes
    assert any("'lid' on 'lid_transform'" in n for n in report.notes), report.notes
    assert not any("no mesh" in n for n in report.notes), report.notes


def test_a_file_with_no_mesh_and_no_rigc_nodes_is_a_clear_error(tmp_path):
    w = _Writer()
    w.doc.nodes = [pygltflib.Node(name="empty")]
    w.doc.scenes = [pygltflib.Scene(nodes=[0])]
    path = tmp_path / "empty.gltf"
    w.save(path)
    with pytest.raises(SpecError, match="has no mesh and no rigc nodes: nothing to import"):
        import_gltf(path, tmp_path / "empty.yaml")
    assert not (tmp_path / "empty.yaml").exists()


def test_the_clip_layered_onto_the_import_drives_the_rigid_meshes_nodes(tmp_path):
    """`--anim FILE.gltf` on the imported spec finds lid_transform for the glTF node 'lid'
    (the mesh took its name): the layered bake is the glTF rules again, and a spec with
    its own keys removed is animated by the layer alone."""
    path, report = _imported(tmp_path)
    spec = yaml.safe_load(report.spec.read_text())
    spec.pop("animation")
    still = tmp_path / "still.yaml"
    still.write_text(yaml.safe_dump(spec))
    g = Gltf(path)
    times = np.sort(np.concatenate([TIMES, (TIMES[:-1] + TIMES[1:]) / 2]))
    layer = animation_layer(path)
    baked = load(still, anim=layer).evaluate(times * FPS).meshes
    reference = np.array([g.rigid_points(2, t, 0)[1] for t in times])  # gem, under lid
    assert float(np.abs(baked["gem_1"] - reference).max()) < REL_TOL * _size(g)
    assert not any("not in the rig" in n for n in layer.notes), layer.notes
