"""glTF import is exact at any time: rigc's bake of an imported file agrees with the
numpy reference of the glTF spec (tests/gltf_reference.py) at every key time and at
every midpoint between keys, to 1e-5 × the model's size (its rest bounding-box
diagonal), on the Khronos samples and on generated files with random rotations and
STEP, LINEAR and CUBICSPLINE keys."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gltf_reference import Gltf
from rigc.api import load
from rigc.io.gltf_import import import_gltf

ASSETS = Path(__file__).parent / "data" / "gltf"
FPS = 24.0
REL_TOL = 1e-5  # × the rest bounding-box diagonal


def key_times_and_midpoints(g: Gltf, clip: int) -> np.ndarray:
    anim = g.doc.animations[clip]
    keys = np.unique(np.concatenate([g.accessor(s.input)[:, 0] for s in anim.samplers]))
    return np.sort(np.concatenate([keys, (keys[:-1] + keys[1:]) / 2]))


def size_of(g: Gltf) -> float:
    points = np.concatenate([g.accessor(p.attributes.POSITION) for i in g.skinned_nodes()
                             for p in g.doc.meshes[g.doc.nodes[i].mesh].primitives])
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def worst_relative_error(path: Path, out: Path, clip: int, name: str | None) -> float:
    report = import_gltf(path, out, clip=name)
    assert not any("Euler" in n or "slerp" in n for n in report.notes), report.notes
    g = Gltf(path)
    times = key_times_and_midpoints(g, clip)
    result = load(report.spec).evaluate(times * FPS)
    node = g.skinned_nodes()[0]
    mesh = load(report.spec).meshes[0].name
    worst = max(float(np.abs(g.skinned_points(node, t, clip, morphs=False)[0]
                             - result.meshes[mesh][k]).max()) for k, t in enumerate(times))
    return worst / size_of(g)


@pytest.mark.parametrize("name, clip", [("Fox", "Survey"), ("Fox", "Walk"), ("Fox", "Run"),
                                        ("RiggedFigure", None), ("RiggedSimple", None),
                                        ("SimpleSkin", None)])
def test_khronos_samples_match_the_glTF_rules_at_keys_and_midpoints(tmp_path, name, clip):
    path = ASSETS / f"{name}.gltf"
    names = [a.name for a in Gltf(path).doc.animations]
    index = names.index(clip) if clip else 0
    assert worst_relative_error(path, tmp_path / "imported.yaml", index, clip) < REL_TOL


def test_unnormalised_key_quaternions_are_normalised_and_the_notes_say_so(tmp_path):
    report = import_gltf(ASSETS / "SimpleSkin.gltf", tmp_path / "s.yaml")
    said = [n for n in report.notes if "normalised" in n and "rotation keys" in n]
    assert said and "0.999849" in said[0] and "1.00023" in said[0], report.notes


# -- generated files ----------------------------------------------------------------------

def _chain_gltf(path: Path, interpolation: str, seed: int, rigid: bool = False) -> None:
    """A 3-joint chain with random rest and key rotations, a translated root (with the
    same interpolation), a scaled middle joint and a 16-vertex skinned mesh, written from
    the glTF spec (not from rigc's exporter)."""
    rng = np.random.default_rng(seed)
    blob = bytearray()
    views, accessors = [], []

    def add(array: np.ndarray, kind: str, component: int = 5126) -> int:
        data = np.ascontiguousarray(array, dtype="<f4" if component == 5126 else "<u2")
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": data.nbytes})
        blob.extend(data.tobytes())
        acc = {"bufferView": len(views) - 1, "componentType": component,
               "count": int(len(data)), "type": kind}
        if kind in ("VEC3", "SCALAR") and component == 5126:
            acc["min"] = data.min(axis=0).reshape(-1).tolist()
            acc["max"] = data.max(axis=0).reshape(-1).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    rest_q = Rotation.random(3, random_state=rng.integers(1 << 30)).as_quat()
    nodes = [{"name": f"j{i}", "translation": [0.0, 0.0 if i == 0 else 1.0, 0.0],
              "rotation": rest_q[i].tolist(), **({"children": [i + 1]} if i < 2 else {})}
             for i in range(3)]
    worlds, parent_world = [], np.eye(4)
    for i in range(3):
        local = np.eye(4)
        local[:3, :3] = Rotation.from_quat(rest_q[i]).as_matrix()
        local[:3, 3] = nodes[i]["translation"]
        parent_world = parent_world @ local
        worlds.append(parent_world)
    joint_at = np.array([w[:3, 3] for w in worlds])
    along = rng.uniform(0, 2, 16)
    seg = np.minimum(along.astype(int), 1)
    frac = along - seg
    points = (joint_at[seg] * (1 - frac[:, None]) + joint_at[seg + 1] * frac[:, None]
              + rng.normal(0, 0.2, (16, 3)))
    joints = np.stack([seg, seg + 1, np.zeros(16), np.zeros(16)], axis=1)
    weights = np.stack([1 - frac, frac, np.zeros(16), np.zeros(16)], axis=1)
    ibm = np.stack([np.linalg.inv(w).T for w in worlds]).reshape(3, 16)  # column-major
    nodes.append({"name": "skinned", "mesh": 0, "skin": 0})
    faces = np.array([[k, k + 1, k + 2] for k in range(14)]).reshape(-1)
    prim = {"attributes": {"POSITION": add(points, "VEC3"),
                           "JOINTS_0": add(joints, "VEC4", 5123),
                           "WEIGHTS_0": add(weights, "VEC4")},
            "indices": add(faces, "SCALAR", 5123)}
    meshes = [{"primitives": [prim]}]
    if rigid:  # a mesh without a skin on a child of the last joint: moved by its node
        nodes[2]["children"] = [4]
        nodes.append({"name": "prop", "mesh": 1, "translation": [0.3, 0.5, -0.2],
                      "rotation": Rotation.random(random_state=seed).as_quat().tolist()})
        corners = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, 0.3, 0.1]])
        meshes.append({"primitives": [{"attributes": {"POSITION": add(corners, "VEC3")}}]})
    samplers, channels = [], []

    def animate(node: int, path_name: str, values: np.ndarray, times: np.ndarray,
                interp: str) -> None:
        samplers.append({"input": add(times, "SCALAR"), "output":
                         add(values, "VEC4" if values.shape[1] == 4 else "VEC3"),
                         "interpolation": interp})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node,
                                                                  "path": path_name}})

    for j in range(3):
        times = np.sort(rng.uniform(0, 2, 6))
        times[0] = 0.0
        quats = Rotation.random(6, random_state=rng.integers(1 << 30)).as_quat()
        quats[rng.random(6) < 0.5] *= -1  # either sign: slerp still takes the short way
        if interpolation == "CUBICSPLINE":
            tangents = rng.normal(0, 0.4, (2, 6, 4))
            values = np.stack([tangents[0], quats, tangents[1]], axis=1).reshape(-1, 4)
        else:
            values = quats
        animate(j, "rotation", values, times, interpolation)
    times = np.linspace(0, 2, 5)
    moves = rng.normal(0, 0.5, (5, 3))
    if interpolation == "CUBICSPLINE":
        moves = np.stack([rng.normal(0, 1, (5, 3)), moves, rng.normal(0, 1, (5, 3))],
                         axis=1).reshape(-1, 3)
    animate(0, "translation", moves, times, interpolation)
    animate(1, "scale", 1 + rng.uniform(-0.3, 0.3, (5, 3)), times,
            "STEP" if interpolation == "STEP" else "LINEAR")
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 3]}],
           "nodes": nodes, "meshes": meshes,
           "skins": [{"joints": [0, 1, 2], "inverseBindMatrices": add(ibm, "MAT4")}],
           "animations": [{"samplers": samplers, "channels": channels}],
           "accessors": accessors, "bufferViews": views,
           "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                        + base64.b64encode(bytes(blob)).decode()}]}
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize("interpolation", ["STEP", "LINEAR", "CUBICSPLINE"])
@pytest.mark.parametrize("seed", [1, 2])
def test_generated_random_rotations_match_the_glTF_rules(tmp_path, interpolation, seed):
    path = tmp_path / "chain.gltf"
    _chain_gltf(path, interpolation, seed)
    assert worst_relative_error(path, tmp_path / "chain.yaml", 0, None) < REL_TOL


def test_an_imported_file_is_exact_at_fractional_frames_between_keys(tmp_path):
    """The issue's Fox Run case: 1.06 m off between keys with Euler curves, now within
    1e-5 × size at arbitrary fractional frames."""
    path = ASSETS / "Fox.gltf"
    report = import_gltf(path, tmp_path / "fox.yaml", clip="Run")
    g = Gltf(path)
    run = [a.name for a in g.doc.animations].index("Run")
    times = np.array([0.013, 0.31, 0.5555, 0.9876, 1.1])
    result = load(report.spec).evaluate(times * FPS)
    node = g.skinned_nodes()[0]
    worst = max(float(np.abs(g.skinned_points(node, t, run)[0] - result.meshes["fox"][k]).max())
                for k, t in enumerate(times))
    assert worst < REL_TOL * size_of(g)


def test_a_glTF_clip_layered_onto_quaternion_nodes_is_exact_between_keys(tmp_path):
    """`--anim clip.gltf` onto a rig whose joints have rotateInterpolation: quaternion
    gives each one quaternion curve, so the layer too matches the glTF rules between keys
    (RiggedFigure's keys are 0 s and 1.25 s apart)."""
    path = ASSETS / "RiggedFigure.gltf"
    report = import_gltf(path, tmp_path / "fig.yaml")
    text = report.spec.read_text()
    bare = tmp_path / "bare.yaml"
    bare.write_text(text[:text.index("\nanimation:")] + "\n")
    layered = load(bare, anim=path)
    times = np.array([0.2, 0.61, 1.1])
    result = layered.evaluate(times * FPS).meshes["Proxy"]
    g = Gltf(path)
    node = g.skinned_nodes()[0]
    worst = max(float(np.abs(g.skinned_points(node, t, 0)[0] - result[k]).max())
                for k, t in enumerate(times))
    assert worst < REL_TOL * size_of(g)


def test_keys_with_slopes_are_the_hermite_of_those_slopes(tmp_path):
    """`[frame, value, inSlope, outSlope]` (how a CUBICSPLINE translation imports): the
    segment is h00 v0 + h10 d out0 + h01 v1 + h11 d in1, d in frames; inline and from a
    (K, 4) curve file alike."""
    from helpers import spec
    from rigc.io.curve_file import save_curves

    keys = np.array([[0.0, 1.0, 9.0, 0.5], [10.0, -2.0, 0.25, -0.75], [16.0, 3.0, 1.0, 7.0]])
    save_curves(tmp_path / "a.anim.npz", {"x": keys})
    body = "joints:\n  - {name: j}\nanimation:\n  j.translateX: %s\n"
    inline = spec(tmp_path, body % f"{{keys: {keys.tolist()}}}", "inline.yaml")
    filed = spec(tmp_path, body % "{file: a.anim.npz, curve: x}", "filed.yaml")
    frames = np.array([0.0, 2.5, 7.0, 10.0, 13.0, 16.0])
    want = []
    for f in frames:
        i = min(int(np.searchsorted(keys[:, 0], f, side="right")) - 1, 1)
        (t0, v0, _, out0), (t1, v1, in1, _) = keys[i], keys[i + 1]
        d = t1 - t0
        u = (f - t0) / d
        want.append((2 * u**3 - 3 * u**2 + 1) * v0 + (u**3 - 2 * u**2 + u) * d * out0
                    + (-2 * u**3 + 3 * u**2) * v1 + (u**3 - u**2) * d * in1)
    for program in (inline, filed):
        got = program.evaluate(frames).matrices["j"][:, 0, 3]
        assert np.abs(got - want).max() < 1e-12


def test_a_mesh_without_a_skin_follows_its_node_between_keys(tmp_path):
    """glTF moves an unskinned mesh by its node's world matrix: imported as a skin cluster
    of that one node (kept as 'prop_transform'), it matches the reference at keys and
    midpoints (the skinned mesh too)."""
    path = tmp_path / "chain.gltf"
    _chain_gltf(path, "LINEAR", 3, rigid=True)
    report = import_gltf(path, tmp_path / "chain.yaml")
    assert any("'prop' on 'prop_transform'" in n for n in report.notes), report.notes
    g = Gltf(path)
    times = key_times_and_midpoints(g, 0)
    result = load(report.spec).evaluate(times * FPS).meshes["prop"]
    worst = max(float(np.abs(result[k] - g.rigid_points(4, t, 0)[0]).max())
                for k, t in enumerate(times))
    assert worst < REL_TOL * size_of(g)
    assert worst_relative_error(path, tmp_path / "again.yaml", 0, None) < REL_TOL
