"""Lofted muscles (issue 6): closed forms, volume preservation, influence transforms."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
import trimesh

from helpers import ROOT, rigc, spec
from rigc.api import load
from rigc.errors import SpecError
from rigc.kernels.loft import preservation_factor

READOUT = """
transforms:
  - {name: readout, type: locator}
expressions: |
  readout.translateX = m.length;
  readout.translateY = m.volume;
  readout.translateZ = m.bulge;
"""


def volume(points: np.ndarray, faces: np.ndarray) -> float:
    mesh = trimesh.Trimesh(points, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    return float(mesh.volume)


def readout(result, frame: int = 0) -> tuple[float, float, float]:
    return tuple(result.matrices["readout"][frame, :3, 3])


@pytest.mark.parametrize("sides", [24, 64])
def test_equal_coaxial_circles_loft_into_a_cylinder(tmp_path, sides):
    r = 1.3
    p = spec(tmp_path, textwrap.dedent(f"""
        muscles:
          - name: m
            sections:
              - {{circle: {{radius: {r}, normal: y}}}}
              - {{translate: [0, 2, 0], circle: {{radius: {r}, normal: y}}}}
              - {{translate: [0, 4, 0], circle: {{radius: {r}, normal: y}}}}
            tessellation: {{u: 8, v: {sides}}}
        """) + READOUT)
    res = p.evaluate([1])
    pts = res.meshes["m_mesh"][0]
    rings = pts[:-2].reshape(9, sides, 3)
    np.testing.assert_allclose(np.hypot(rings[..., 0], rings[..., 2]), r, atol=1e-12)
    np.testing.assert_allclose(rings[..., 1], np.linspace(0, 4, 9)[:, None] + 0 * rings[..., 1],
                               atol=1e-12)
    np.testing.assert_allclose(pts[-2:], [[0, 0, 0], [0, 4, 0]], atol=1e-12)
    prism = sides / 2 * r * r * np.sin(2 * np.pi / sides) * 4.0  # the inscribed polygon × L
    v = volume(pts, p.meshes[0].faces)
    assert v == pytest.approx(prism, rel=1e-12)
    if sides >= 64:  # tessellation error only: within 0.5% of the true cylinder
        assert v == pytest.approx(np.pi * r * r * 4.0, rel=5e-3)
    length, vol, bulge = readout(res)
    assert (length, vol, bulge) == pytest.approx((4.0, prism, 1.0), rel=1e-12)


ARM = """
joints:
  - {name: shoulder, translate: [0, 10, 0]}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
muscles:
  - name: m
    preserveVolume: PRESERVE
    sections:
      - {parent: shoulder, translate: [5, 0, 2], circle: {radius: 1.5}}
      - {parent: shoulder, translate: [16, 0, 2.5], circle: {radius: 2.5}}
      - {parent: elbow, translate: [5, 0, 2], rotate: [0, 20, 0], circle: {radius: 1}}
    tessellation: {u: 24, v: 32}
"""

POSES = [{}, {"elbow.rotateY": -100}, {"elbow.rotateY": -60, "elbow.translateX": 36},
         {"elbow.translateX": 22}, {"elbow.rotateY": 30, "elbow.rotateX": 40}]


def test_volume_is_kept_however_the_muscle_stretches_and_bends(tmp_path):
    on = spec(tmp_path, (ARM + READOUT).replace("PRESERVE", "true"), "on.yaml")
    off = spec(tmp_path, (ARM + READOUT).replace("PRESERVE", "false"), "off.yaml")
    faces = on.meshes[0].faces
    rest = volume(on.evaluate([1]).meshes["m_mesh"][0], faces)
    for pose in POSES[1:]:
        res = on.evaluate([1], pose)
        v = volume(res.meshes["m_mesh"][0], faces)
        assert v == pytest.approx(rest, rel=5e-3)
        assert readout(res)[1] == pytest.approx(v, rel=1e-9)
        loose = volume(off.evaluate([1], pose).meshes["m_mesh"][0], faces)
        assert abs(loose / rest - 1) > 0.02  # the poses do change the unpreserved volume
    shorter = readout(on.evaluate([1], {"elbow.translateX": 22}))
    longer = readout(on.evaluate([1], {"elbow.translateX": 36}))
    assert shorter[2] > 1.05 and longer[2] < 0.95  # bulges when shortened, thins when stretched


def test_animated_section_scales_are_intended_and_preservation_applies_on_top():
    p = load(ROOT / "specs/simple_muscle.yaml")
    faces = p.meshes[0].faces
    frames = np.arange(12, 25, 2.0)  # the ends are at 0.1 from frame 12; 12-24 stretch them
    res = p.evaluate(frames)
    scaled = volume(res.meshes["muscle_mesh"][0], faces)
    assert readout(res)[2] == pytest.approx(1.0, abs=1e-12)  # scaling only: nothing to undo
    assert scaled < 0.7 * volume(p.evaluate([1]).meshes["muscle_mesh"][0], faces)
    for i in range(len(frames)):
        ends = res.matrices["circle3"][i, :3, 3] - res.matrices["circle1"][i, :3, 3]
        length, vol, bulge = readout(res, i)
        assert length == pytest.approx(np.linalg.norm(ends), rel=1e-12)  # a straight muscle
        # coaxial parallel sections: volume = L × k² × (area profile), so k = sqrt(4 / L)
        assert bulge == pytest.approx(np.sqrt(4.0 / length), rel=1e-12)
        assert volume(res.meshes["muscle_mesh"][i], faces) == pytest.approx(scaled, rel=1e-9)


def test_point_list_sections_pass_through_their_points(tmp_path):
    square = [[0, 1, 1], [0, -1, 1], [0, -1, -1], [0, 1, -1]]
    p = spec(tmp_path, f"""
        muscles:
          - name: m
            sections:
              - {{translate: [0, 0, 0], points: {square}}}
              - {{translate: [3, 0, 0], rotate: [30, 0, 0], points: {square}}}
            tessellation: {{u: 3, v: 8}}
        """)
    pts = p.evaluate([1]).meshes["m_mesh"][0]
    rings = pts[:-2].reshape(4, 8, 3)
    np.testing.assert_allclose(rings[0, ::2], square, atol=1e-12)  # every other point is given
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    np.testing.assert_allclose(rings[3, ::2], np.array(square) @ rot.T + [3, 0, 0], atol=1e-12)
    volume(pts, p.meshes[0].faces)  # watertight, consistently wound


def _predicted_influence(res, frame: int, rest_length: float, radius: float):
    """The bicep's influence matrix from its mesh alone: the caps are the first and
    last section origins, rings are centred on the centre curve (u evenly spaced,
    so ring u/2 is u = 0.5), the last ring's radius is bulge × section radius."""
    pts = res.meshes["bicep_mesh"][frame]
    rings = pts[:-2].reshape(13, 16, 3)
    centres = rings.mean(axis=1)
    length = np.linalg.norm(np.diff(centres, axis=0), axis=1).sum()
    x = (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
    up = res.matrices["bicep_origin"][frame, :3, 1]  # the first section's Y (most ⊥ at rest)
    y = up - (up @ x) * x
    y /= np.linalg.norm(y)
    bulge = np.linalg.norm(rings[-1] - pts[-1], axis=1).mean() / radius
    m = np.eye(4)
    m[:3, :3] = np.stack([x * length / rest_length, y * bulge, np.cross(x, y) * bulge], axis=1)
    m[:3, 3] = centres[6]
    return m, length


def test_bicep_skin_follows_the_influence_transform_it_predicts():
    p = load(ROOT / "specs/bicep_influence.yaml")
    skin = next(op for op in p.ops if op.OPCODE == "skinCluster")
    rest_res = p.evaluate([1])
    rest_inf, rest_length = _predicted_influence(rest_res, 0, 1.0, 0.9)
    rest_inf, _ = _predicted_influence(rest_res, 0, rest_length, 0.9)
    np.testing.assert_allclose(rest_res.matrices["bicep"][0], rest_inf, atol=1e-9)
    pose = {"elbow.rotateY": -110, "shoulder.rotateZ": 20}
    res = p.evaluate([1], pose)
    inf, _ = _predicted_influence(res, 0, rest_length, 0.9)
    np.testing.assert_allclose(res.matrices["bicep"][0], inf, atol=1e-9)
    assert inf[1, 1] ** 2 + inf[2, 1] ** 2 + inf[0, 1] ** 2 > 1.1 ** 2  # it bulges (> 10%)

    names = ["shoulder", "elbow", "wrist", "hand"]
    mats = [res.matrices[n][0] @ np.linalg.inv(rest_res.matrices[n][0]) for n in names]
    mats.append(inf @ np.linalg.inv(rest_inf))
    rest = rest_res.meshes["arm_skin"][0]
    hom = np.c_[rest, np.ones(len(rest))]
    expected = np.zeros_like(rest)
    for k in range(skin.index.shape[1]):
        m = np.array(mats)[skin.index[:, k]]
        expected += skin.weight[:, k, None] * np.einsum("vij,vj->vi", m[:, :3], hom)
    out = res.meshes["arm_skin"][0]
    np.testing.assert_allclose(out, expected, atol=1e-9)

    # the skin over the bicep swells: vertices weighted to it move away from the bone
    w = np.zeros(len(rest))
    for k in range(skin.index.shape[1]):
        w += np.where(skin.index[:, k] == 4, skin.weight[:, k], 0.0)
    over = w > 0.5
    bone = res.matrices["shoulder"][0]
    local = (np.linalg.inv(bone) @ np.c_[out, np.ones(len(out))].T).T[:, :3]
    gain = np.hypot(local[over, 1], local[over, 2]) - np.hypot(rest[over, 1] - 140, rest[over, 2])
    assert over.sum() >= 5 and gain.max() > 0.5


def test_muscle_attributes_and_influence_through_the_cli(tmp_path):
    out = tmp_path / "j.json"
    rigc("pose", "specs/simple_muscle.yaml", "--frame", "24", "-o", tmp_path / "m.obj",
         "--joints", out, check=True)
    m = json.loads(out.read_text())
    length, _, bulge = np.array(m["readout"])[:3, 3]
    assert length == pytest.approx(6.0, rel=1e-12) and bulge == pytest.approx(np.sqrt(2 / 3))
    np.testing.assert_allclose(np.array(m["muscle"])[:3, 3], [0, 2, 0], atol=1e-12)


@pytest.mark.parametrize("a2,a3,target", [(2.0, 0.0, 8.0), (1.0, 0.3, 1.7), (1.0, -0.2, 0.5),
                                          (1.0, 3.0, 1.0), (5.0, -0.01, 20.0)])
def test_preservation_factor_solves_the_cubic(a2, a3, target):
    k = float(preservation_factor(np.array([a2]), np.array([a3]), np.array([target]))[0])
    roots = np.roots([a3, a2, 0.0, -target]) if a3 else np.array([np.sqrt(target / a2)])
    real = roots[np.abs(roots.imag) < 1e-9].real
    expected = real[real > 0][np.argmin(np.abs(real[real > 0] - np.sqrt(target / a2)))]
    assert k == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("body,message", [
    ("sections: [{translate: [1, 0, 0]}, {translate: [1, 0, 0]}]", "same place"),
    ("sections: [{circle: {radius: 1}, points: [[0,1,0],[0,0,1],[0,1,1]]}, {translate: [1,0,0]}]",
     "not both"),
    ("sections: [{scale: [0, 1, 1]}, {translate: [1, 0, 0]}]", "zero scale"),
    ("sections: [{}, {translate: [1, 0, 0], parent: other}]", "cannot have children"),
])
def test_bad_muscles_are_located_errors(tmp_path, body, message):
    with pytest.raises(SpecError, match=message):
        spec(tmp_path, f"""
            muscles:
              - name: m
                {body}
              - name: other
                sections: [{{}}, {{translate: [0, 1, 0]}}]
            """)


def test_scaled_volume_form_equals_the_scaled_loft_measured_by_trimesh():
    """The preservation target's closed form (loft.ScaledVolume: quadratic and cubic forms
    in the section scales) against the volume trimesh measures on the mesh lofted through
    the scaled sections, for tilted, rotated, non-uniformly scaled sections."""
    from scipy.spatial.transform import Rotation

    from rigc.kernels import loft

    rng = np.random.default_rng(4)
    pivots = np.array([[0.0, 0, 0], [3.0, 0.4, 0.2], [6.0, 0.0, -0.3]])
    linear = np.stack([Rotation.from_rotvec(rng.normal(0, 0.25, 3)).as_matrix()
                       @ np.diag(rng.uniform(0.7, 1.4, 3)) for _ in pivots])
    local = np.stack([loft.circle_points(r, 16) for r in (1.0, 1.6, 0.8)])
    local[..., 0] += rng.normal(0, 0.05, local.shape[:2])  # not quite planar sections
    mu, faces = loft.loft_matrix(pivots, 9), loft.loft_faces(9, 16)
    form = loft.ScaledVolume(mu, pivots, linear, local, faces)
    factors = rng.uniform(0.6, 1.5, (4, 3, 3))
    measured = []
    for s in factors:
        offsets = np.einsum("nij,nsj->nsi", linear * s[:, None, :], local)
        c, r, _ = loft.split_vertices(mu, pivots[None], offsets[None])
        measured.append(volume((c + r)[0], faces))
    np.testing.assert_allclose(form.volume(factors), measured, rtol=1e-12)
    np.testing.assert_array_equal(form.volume(factors[2:3]), form.volume(factors)[2:3])


def test_tube_volume_coefficients_equal_the_face_by_face_sum():
    """The ring-structured sum (loft.tube_volume_coefficients) against the generic
    face-by-face triple products, on random ring centres, radial parts and cap centres."""
    from rigc.kernels import loft

    rng = np.random.default_rng(11)
    frames, rings, sides = 5, 7, 10
    centres, caps = rng.normal(size=(frames, rings, 3)), rng.normal(size=(frames, 2, 3))
    c = np.concatenate([np.repeat(centres, sides, axis=1), caps], axis=1)
    r = np.concatenate([rng.normal(size=(frames, rings * sides, 3)),
                        np.zeros((frames, 2, 3))], axis=1)
    expected = loft.volume_coefficients(c, r, loft.loft_faces(rings, sides))
    got = loft.tube_volume_coefficients(c, r, rings, sides)
    for e, g in zip(expected, got):
        np.testing.assert_allclose(g, e, rtol=1e-12, atol=1e-12 * np.abs(e).max())


def test_shipped_muscles_sum_their_volume_by_rings():
    program = load(ROOT / "specs" / "bicep_influence.yaml")
    muscles = [op for op in program.ops if op.OPCODE == "muscle"]
    assert muscles and all(op.state().orientation in (1.0, -1.0) for op in muscles)
