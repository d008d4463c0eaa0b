"""glTF import reproduces the assets' own skinning (independent evaluator in
tests/gltf_reference.py); --anim layers rigc YAML, BVH and glTF clips."""

from __future__ import annotations

import hashlib
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gltf_reference import Gltf
from helpers import ROOT, spec
from rigc.api import animation_layer, load
from rigc.errors import SpecError
from rigc.io.gltf_import import import_gltf

ASSETS = Path(__file__).parent / "data" / "gltf"  # the Khronos samples, with their README
FPS = 24.0


def test_sample_assets_match_their_checksums():
    """The copies are the published samples, byte for byte (README: licences, SHA-256)."""
    listed = dict((name, digest) for digest, name in
                  re.findall(r"^ {4}([0-9a-f]{64})  (\S+)$", (ASSETS / "README.md").read_text(),
                             re.MULTILINE))
    assert sorted(listed) == sorted(p.name for p in ASSETS.glob("*.gltf"))
    assert len(listed) == 4
    for name, digest in listed.items():
        assert hashlib.sha256((ASSETS / name).read_bytes()).hexdigest() == digest, name


@lru_cache(maxsize=None)
def reference(name: str) -> Gltf:
    return Gltf(ASSETS / f"{name}.gltf")


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """imported(name, **options) -> ImportReport, each import done once per module."""
    folder = tmp_path_factory.mktemp("imported")
    done = {}

    def run(name: str, **options):
        key = (name, tuple(sorted(options.items())))
        if key not in done:
            stem = f"{name}_{len(done)}"
            done[key] = import_gltf(ASSETS / f"{name}.gltf", folder / f"{stem}.yaml", **options)
        return done[key]

    return run


def key_times(g: Gltf, clip: int = 0) -> np.ndarray:
    anim = g.doc.animations[clip]
    return np.unique(np.concatenate([g.accessor(s.input)[:, 0] for s in anim.samplers]))


def worst_error(program, g: Gltf, times: np.ndarray, clip: int = 0) -> float:
    result = program.evaluate(times * FPS)
    node = g.skinned_nodes()[0]
    mesh = program.meshes[0].name
    return max(float(np.abs(g.skinned_points(node, t, clip)[0] - result.meshes[mesh][k]).max())
               for k, t in enumerate(times))


@pytest.mark.parametrize("name", ["RiggedSimple", "RiggedFigure", "SimpleSkin"])
def test_import_reproduces_the_assets_own_skinning_at_every_key_time(name, imported):
    report = imported(name)
    g = reference(name)
    assert worst_error(load(report.spec), g, key_times(g)) < 1e-5
    if name == "SimpleSkin":  # hand-rounded quaternions: normalised, and said so
        assert any("normalised" in n for n in report.notes)


def test_resampling_is_exact_at_every_frame_between_keys_too(imported):
    report = imported("RiggedFigure", resample=True)
    g = reference("RiggedFigure")
    frames = np.array([5.0, 15.0, 23.0])  # keys are at 0 and 1.25 s only
    assert worst_error(load(report.spec), g, frames / FPS) < 1e-5
    plain = load(imported("RiggedFigure").spec)  # quaternion curves: exact between keys
    assert worst_error(plain, g, np.array([5.3, 15.5, 22.75]) / FPS) < 1e-5


def test_fox_is_read_tolerating_its_byte_strides_and_any_clip(imported, tmp_path):
    report = imported("Fox", clip="Walk")
    assert any("byteStride" in n and "tolerated" in n for n in report.notes)
    g = reference("Fox")
    walk = [a.name for a in g.doc.animations].index("Walk")
    times = key_times(g, walk)[::3]
    assert worst_error(load(report.spec), g, times, walk) < 1e-5 * 100  # Fox is ~100 units big
    with pytest.raises(SpecError, match="no animation 'Jump'"):
        import_gltf(ASSETS / "Fox.gltf", tmp_path / "x.yaml", clip="Jump")


def test_import_writes_spec_mesh_and_weights_beside_each_other(tmp_path):
    report = import_gltf(ASSETS / "SimpleSkin.gltf", tmp_path / "skin.yaml")
    assert [p.name for p in report.files] == ["skin.yaml", "skin.node0.obj",
                                              "skin.node0.weights.npz"]
    with np.load(tmp_path / "skin.node0.weights.npz") as npz:
        assert npz["weights"].shape == (10, 2)
    text = (tmp_path / "skin.yaml").read_text()
    assert "units: m" in text and "segmentScaleCompensate: false" in text


def test_import_cli(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    res = CliRunner().invoke(main, ["import", str(ASSETS / "RiggedSimple.gltf"), "-o",
                                    str(tmp_path / "rs.yaml")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["import", str(tmp_path / "rs.yaml"), "-o",
                                    str(tmp_path / "x.yaml")])
    assert res.exit_code == 2 and "glTF" in res.output


# -- --anim layers -------------------------------------------------------------------------

ARM = ROOT / "specs" / "arm_fk.yaml"


def test_yaml_animation_replaces_only_the_curves_it_names(tmp_path):
    anim = tmp_path / "shot.yaml"
    anim.write_text("rigc: 1\nanimation:\n"
                    "  elbow.ry: {keys: [[1, 0], [24, 30]], tangents: linear}\n")
    base, layered = load(ARM), load(ARM, anim=anim)
    frames = [1.0, 12.5, 24.0]
    a, b = base.evaluate(frames), layered.evaluate(frames)
    np.testing.assert_array_equal(a.matrices["shoulder"], b.matrices["shoulder"])  # kept
    local = np.linalg.solve(b.matrices["shoulder"], b.matrices["elbow"])
    expect = Rotation.from_euler("y", [[0], [30 * 11.5 / 23], [30]], degrees=True).as_matrix()
    np.testing.assert_allclose(local[:, :3, :3], expect, atol=1e-12)
    anim.write_text("rigc: 1\nanimation:\n  elbow.rotateQ: {keys: [[1, 0]]}\n")
    with pytest.raises(SpecError, match="rotateQ"):
        load(ARM, anim=anim)


BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -40 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
  JOINT tail
  {
    OFFSET 0 0 -10
    CHANNELS 3 Zrotation Xrotation Yrotation
  }
}
MOTION
Frames: 3
Frame Time: 0.0416666667
0 90 0 0 0 0 0 0 0 0 0 0
1 91 2 30 20 10 5 -45 15 0 0 0
2 92 4 -60 10 80 30 20 -10 0 0 0
"""

RIG = """
fps: 24
frames: "0:2"
joints:
  - {name: hips, translate: [0, 90, 0], jointOrient: [0, 0, 90]}
  - {name: knee, parent: hips, translate: [-40, 0, 0], jointOrient: [0, 0, 0], rotateOrder: yzx}
  - {name: ankle, parent: knee, translate: [-40, 0, 0]}
meshes:
  - {name: leg, tube: {along: [hips, knee, ankle], radius: 3, ringsPerSegment: 2, sides: 6}}
deformers:
  - {type: skinCluster, mesh: leg, influences: [hips, knee, ankle]}
"""


def test_bvh_motion_lands_on_joints_by_name_as_world_rotation_deltas(tmp_path):
    (tmp_path / "walk.bvh").write_text(BVH)
    (tmp_path / "rig.yaml").write_text("rigc: 1\nname: rig\n" + RIG)
    layer = animation_layer(tmp_path / "walk.bvh")
    program = load(tmp_path / "rig.yaml", anim=layer)
    assert any("2 of 3" in n for n in layer.notes)
    assert any("tail" in n for n in layer.notes) and any("ankle" in n for n in layer.notes)
    rest = load(tmp_path / "rig.yaml").evaluate([0.0]).matrices
    got = program.evaluate([0.0, 1.0, 2.0]).matrices
    # BVH channels Z X Y: intrinsic ZXY, R = Rz·Rx·Ry (scipy's uppercase = intrinsic)
    hips = Rotation.from_euler("ZXY", [[0, 0, 0], [30, 20, 10], [-60, 10, 80]], degrees=True)
    knee = Rotation.from_euler("ZXY", [[0, 0, 0], [5, -45, 15], [30, 20, -10]], degrees=True)
    for name, delta in (("hips", hips), ("knee", hips * knee), ("ankle", hips * knee)):
        expect = delta.as_matrix() @ rest[name][0, :3, :3]
        np.testing.assert_allclose(got[name][:, :3, :3], expect, atol=1e-6)
    np.testing.assert_allclose(got["hips"][:, :3, 3], [[0, 90, 0], [1, 91, 2], [2, 92, 4]],
                               atol=1e-5)


def test_gltf_clip_layer_onto_a_rig_of_the_same_names(imported, tmp_path):
    """RiggedFigure's clip layered onto its imported rig stripped of animation reproduces it."""
    report = imported("RiggedFigure")
    text = report.spec.read_text()
    bare = tmp_path / report.spec.name
    bare.write_text(text[:text.index("\nanimation:")] + "\n")
    for f in report.files[1:]:
        (tmp_path / f.name).write_bytes(f.read_bytes())
    layered = load(bare, anim=ASSETS / "RiggedFigure.gltf")
    frames = [0.0, 10.0, 30.0]
    still = load(bare).evaluate(frames).meshes["Proxy"]
    assert np.abs(still[2] - still[0]).max() == 0.0  # no animation of its own
    np.testing.assert_allclose(layered.evaluate(frames).meshes["Proxy"],
                               load(report.spec).evaluate(frames).meshes["Proxy"], atol=1e-12)


def test_anim_needs_a_spec_and_a_known_format(tmp_path):
    prog = spec(tmp_path, RIG)
    prog.save(tmp_path / "rig.rigc")
    with pytest.raises(SpecError, match="needs a spec"):
        load(tmp_path / "rig.rigc", anim=tmp_path / "x.yaml")
    with pytest.raises(SpecError, match=r"\.bvh"):
        animation_layer(tmp_path / "x.fbx")


def test_pose_and_bake_take_anim(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    (tmp_path / "walk.bvh").write_text(BVH)
    (tmp_path / "rig.yaml").write_text("rigc: 1\nname: rig\n" + RIG)
    runner = CliRunner()
    res = runner.invoke(main, ["bake", str(tmp_path / "rig.yaml"), "--anim",
                               str(tmp_path / "walk.bvh"), "-o", str(tmp_path / "b.npz")])
    assert res.exit_code == 0, res.output
    with np.load(tmp_path / "b.npz") as npz:
        moved = np.abs(npz["leg"][1] - npz["leg"][0]).max()
    assert moved > 1.0
    res = runner.invoke(main, ["pose", str(tmp_path / "rig.yaml"), "--frame", "1", "--anim",
                               str(tmp_path / "walk.bvh"), "-o", str(tmp_path / "p.obj")])
    assert res.exit_code == 0, res.output
