"""Exports keep the rig: for every shipped spec the glTF and USD node hierarchy is the
spec's (parents read from the spec's YAML here, not from rigc), and `rigc import` of
the glTF gives back that hierarchy, the same world matrices and the same bake.

The bake of the import is compared with rigc's own bake for meshes the export
carries exactly as a linear skin, and with the independent glTF evaluator
(tests/gltf_reference.py), skin only, for meshes whose non-linear deformers the
export reports as left out or carries as morph targets (the import reads the
linear skin, not morph targets)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from gltf_reference import Gltf
from helpers import ROOT, spec
from rigc.api import load
from rigc.io.gltf_export import export_gltf
from rigc.io.gltf_import import import_gltf
from rigc.io.local_trs import nearest_trs
from rigc.io.rigview import exported_points, rig_export

SPECS = sorted((ROOT / "specs").glob("*.yaml"))
M_PER_UNIT = {"cm": 0.01, "m": 1.0}


def spec_parents(path) -> dict[str, str | None]:
    """Every transform node's parent as the spec writes it (joints, transforms, IK handles,
    muscle sections and muscles, space switches' groups and world locators), read from its YAML with includes and components expanded
    (`rigc build --expand`), not from the compiled program."""
    from rigc.nodes.mirroring import kind_mirror
    from rigc.spec.components import expanded_yaml

    doc = yaml.safe_load(expanded_yaml(path, kind_mirror()))
    out = {}
    for section in ("joints", "transforms"):
        for item in doc.get(section) or []:
            out[item["name"]] = item.get("parent")
    for item in doc.get("ik") or []:
        out[item["name"]] = item.get("parent")
    for item in doc.get("muscles") or []:
        out[item["name"]] = None
        for s in item.get("sections") or []:
            out[s["name"]] = s.get("parent")
    for item in doc.get("spaceSwitch") or []:  # a group between the node and its parent
        group = f"{item['node']}_spaceSwitch"
        out[group], out[item["node"]] = out[item["node"]], group
        if "world" in item["spaces"]:
            out[f"{group}_world"] = None
    return out


def gltf_parents(g: Gltf) -> dict[str, str | None]:
    """Parents of the file's non-mesh nodes; rigc's several-roots wrapper counts as none."""
    wrappers = {i for i, n in enumerate(g.doc.nodes) if (n.extras or {}).get("rigcRoot")}
    out = {}
    for i, n in enumerate(g.doc.nodes):
        if n.mesh is None and i not in wrappers:
            p = g.parent.get(i)
            out[n.name] = None if p is None or p in wrappers else g.doc.nodes[p].name
    return out


@pytest.fixture(scope="module")
def round_trip(tmp_path_factory):
    """stem -> (program, frames, rig, glb path, imported program), built on first use."""
    done = {}

    def run(path):
        if path.stem not in done:
            folder = tmp_path_factory.mktemp(path.stem)
            program = load(path)
            a, b = program.frame_range
            frames = np.arange(max(a, 0.0), b + 1.0, 3.0)  # glTF times are not negative
            rig = rig_export(program, frames)
            out = folder / f"{path.stem}.glb"
            export_gltf(rig, out)
            import_gltf(out, folder / "imported.yaml", fps=program.fps)
            done[path.stem] = (program, frames, rig, out, load(folder / "imported.yaml"))
        return done[path.stem]

    return run


def _size(program) -> float:
    """The rig's size in metres: the diagonal of its meshes' rest bounding box (or of its
    nodes' rest positions for a rig whose meshes are not skinned)."""
    a = program.frame_range[0]
    result = program.evaluate([a])
    points = [m.reshape(-1, 3) for m in result.meshes.values()]
    points += [np.array([m[0][:3, 3] for m in result.matrices.values()])]
    every = np.concatenate(points) * M_PER_UNIT[program.units]
    return float(np.linalg.norm(np.ptp(every, axis=0)))


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_gltf_hierarchy_is_the_specs(path, round_trip):
    program, _, rig, out, _ = round_trip(path)
    expected = spec_parents(path)
    g = Gltf(out)
    assert gltf_parents(g) == expected
    kinds = {n.name: n.extras["rigcKind"] for n in g.doc.nodes if n.mesh is None
             and "rigcKind" in (n.extras or {})}
    assert kinds == dict(zip(program.rig.skeleton.names, program.rig.skeleton.kinds))
    assert rig.parents == expected


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_import_of_the_export_gives_back_hierarchy_worlds_and_bake(path, round_trip):
    program, frames, rig, out, imported = round_trip(path)
    expected = spec_parents(path)
    sk = imported.rig.skeleton
    assert {n: sk.parent_name(i) for i, n in enumerate(sk.names)} == expected
    tol = 1e-5 * _size(program)
    u = M_PER_UNIT[program.units]
    check = frames[::2]
    original = program.evaluate(check)
    back = imported.evaluate(check)
    for name in expected:
        worst = np.abs(back.matrices[name][..., :3, 3] - original.matrices[name][..., :3, 3] * u)
        assert worst.max() < tol, name
        np.testing.assert_allclose(back.matrices[name][..., :3, :3],
                                   original.matrices[name][..., :3, :3], atol=1e-5)
    lossy = {line.split("'")[1] for line in rig.lossy if line.startswith("mesh '")}
    assert set(back.meshes) == {m.name for m in rig.meshes}  # skinned and rigid ones
    g = Gltf(out)
    for name, points in back.meshes.items():  # morph targets are imported (gltf_morph_import)
        if name in lossy:  # what the file holds: the glTF rules on it
            node = next(i for i, n in enumerate(g.doc.nodes) if n.name == name and n.mesh is not None)
            rule = g.skinned_points if g.doc.nodes[node].skin is not None else g.rigid_points
            want = np.array([rule(node, f / program.fps, 0)[0] for f in check])
        else:
            want = original.meshes[name] * u
        assert np.abs(points - want).max() < tol, name


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_usd_joint_paths_are_the_specs_hierarchy(path, round_trip, tmp_path):
    pytest.importorskip("pxr", reason="usd-core is part of rigc's interchange extra")
    from pxr import Usd, UsdSkel

    from rigc.io.usd_export import export_usd

    program, _, rig, _, _ = round_trip(path)
    export_usd(rig, tmp_path / "r.usda")
    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"/{program.name}/Skeleton"))
    paths = [str(p) for p in skel.GetJointsAttr().Get()]
    parents = {p.rsplit("/", 1)[-1]: (p.rsplit("/", 2)[-2] if "/" in p else None) for p in paths}
    assert parents == spec_parents(path)
    topology = UsdSkel.Topology(skel.GetJointsAttr().Get())
    assert topology.Validate()[0]  # parents before children, as UsdSkel requires


SHEARED = """
joints:
  - {name: hip, translate: [0, 10, 0], scale: [2, 1, 1]}
  - {name: knee, parent: hip, translate: [5, 0, 0], rotate: [0, 0, 30]}
  - {name: ankle, parent: knee, translate: [4, 0, 0]}
meshes:
  - {name: leg, tube: {along: [hip, knee, ankle], radius: 1, ringsPerSegment: 4, sides: 6}}
deformers:
  - {type: skinCluster, mesh: leg, influences: [hip, knee, ankle], weights: auto}
animation:
  knee.rotateZ: {keys: [[0, 0], [4, 60]]}
"""


def test_nearest_trs_is_the_polar_rotation_with_its_best_scale():
    from scipy.linalg import polar

    rng = np.random.default_rng(3)
    m = np.tile(np.eye(4), (6, 1, 1))
    m[:, :3, :3] = rng.normal(size=(6, 3, 3)) + 3 * np.eye(3)
    m[:, :3, 3] = rng.normal(size=(6, 3))
    m[0, :3, :3] = np.diag([-2.0, 1.0, 0.5])  # a mirror: negative x scale
    t, rot, s = nearest_trs(m)
    np.testing.assert_array_equal(t, m[:, :3, 3])
    for k in range(1, 6):
        r, _ = polar(m[k, :3, :3])  # m = R · P
        if np.linalg.det(r) < 0:
            continue  # the mirror case is checked on frame 0
        np.testing.assert_allclose(rot[k], r, atol=1e-12)
        np.testing.assert_allclose(s[k], np.diag(r.T @ m[k, :3, :3]), atol=1e-12)
    np.testing.assert_allclose(rot[0], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(s[0], [-2.0, 1.0, 0.5], atol=1e-12)


def test_a_corrective_exports_as_morph_targets_named_after_its_targets(round_trip):
    """elbow_corrective: the corrective's sculpt is a bind-space morph target before the
    linear skin, so the export is exact with no per-frame baking."""
    program, frames, rig, out, _ = round_trip(ROOT / "specs" / "elbow_corrective.yaml")
    assert rig.lossy == []
    (mesh,) = rig.meshes
    assert mesh.morph_names == ["bicep_bulge"]
    g = Gltf(out)
    node = next(i for i, n in enumerate(g.doc.nodes) if n.mesh is not None)
    assert g.doc.meshes[g.doc.nodes[node].mesh].extras["targetNames"] == ["bicep_bulge"]
    want = program.evaluate(frames[::2]).meshes["arm_skin"] * 0.01
    got = np.array([g.skinned_points(node, f / program.fps, 0)[0] for f in frames[::2]])
    assert np.abs(got - want).max() < 1e-6


def test_a_sheared_local_matrix_keeps_its_parent_and_is_reported(tmp_path):
    """knee under a non-uniformly scaled hip with segment scale compensation:
    IS · R has shear once the knee turns, so its TRS is the nearest one; the report names
    the node and frames, and the mesh error it states is the glTF's own."""
    program = spec(tmp_path, SHEARED)
    frames = np.arange(0.0, 5.0)
    rig = rig_export(program, frames)
    assert rig.parents == {"hip": None, "knee": "hip", "ankle": "knee"}
    # frame 0 has the knee unturned: no shear. The ankle is placed relative to the knee
    # as written (not rigc's knee), so its local matrix takes up the knee's shear too.
    nodes = [line for line in rig.lossy if line.startswith("node ")]
    assert [line.split("'")[1] for line in nodes] == ["knee", "ankle"]
    node = nodes[0]
    assert node.startswith("node 'knee': its local matrix has shear")
    assert "at frames 1:4," in node and "its parent kept" in node
    (leg,) = rig.meshes
    assert leg.node_error > 1e-3  # cm: clearly visible
    assert leg.loss == (f"mesh 'leg': up to {leg.node_error:.3g} cm from rigc's output, because "
                        "knee, ankle are written as their nearest TRS (--bake-deformers bakes "
                        "the difference into morph targets)")
    assert rig.lossy[-1] == leg.loss
    out = tmp_path / "shear.glb"
    export_gltf(rig, out)
    g = Gltf(out)
    want = program.evaluate(frames).meshes["leg"] * 0.01
    got = np.array([g.skinned_points(len(g.doc.nodes) - 1, f / program.fps, 0)[0]
                    for f in frames])
    measured = float(np.max(np.linalg.norm(got - want, axis=-1))) / 0.01
    assert abs(measured - leg.node_error) < 1e-4 * max(1.0, leg.node_error)
    np.testing.assert_allclose(exported_points(rig, leg) * 0.01, got, atol=1e-6)
    # baked, the per-frame residual absorbs the approximation
    baked = rig_export(program, frames, bake_deformers=True)
    assert [line for line in baked.lossy if line.startswith("mesh")] == [
        "mesh 'leg': nodes written as their nearest TRS baked into 5 morph targets (one per "
        "frame; exact at the exported frames, linear between them)"]
    export_gltf(baked, tmp_path / "baked.glb")
    g = Gltf(tmp_path / "baked.glb")
    got = np.array([g.skinned_points(len(g.doc.nodes) - 1, f / program.fps, 0)[0]
                    for f in frames])
    assert np.abs(got - want).max() < 1e-6
