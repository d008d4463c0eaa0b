"""Skin cluster methods (linear, dualQuaternion, weightBlended) against closed forms."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import spec
from rigc.errors import SpecError

RADIUS, SIDES, RINGS = 1.5, 16, 9

TUBE = f"""
        joints:
          - {{name: a}}
          - {{name: b, translate: [10, 0, 0]}}
        meshes:
          - {{name: m, tube: {{along: [a, b], radius: {RADIUS}, ringsPerSegment: 8, sides: {SIDES}}}}}
"""


def skin(method_lines: str) -> str:
    return TUBE + f"""
        deformers:
          - type: skinCluster
            mesh: m
            influences: [a, b]
            weights: {{a: 0.5, b: 0.5}}
{method_lines}"""


def rolls(theta):
    return {"a.rotateX": -theta, "b.rotateX": theta}


def radius_from_axis(points):
    return np.linalg.norm(points[..., 1:], axis=-1)


@pytest.mark.parametrize("theta", [30.0, 80.0, 150.0])
def test_half_half_ring_between_opposite_rolls(tmp_path, theta):
    """Rolls ∓θ about the common X axis: LBS radius r·|cos θ|; DQ keeps the radius.

    DQ blends along the shorter arc between the two rolls (2θ apart): the
    midpoint is the identity for 2θ < 180°, a half turn Rx(180°) beyond.
    """
    rest = spec(tmp_path, skin("")).evaluate([1]).meshes["m"][0]
    lbs = spec(tmp_path, skin("")).evaluate([1], rolls(theta)).meshes["m"][0]
    dq = spec(tmp_path, skin("            method: dualQuaternion")).evaluate([1], rolls(theta))
    np.testing.assert_allclose(radius_from_axis(lbs), RADIUS * abs(np.cos(np.radians(theta))),
                               atol=1e-12)
    np.testing.assert_allclose(radius_from_axis(dq.meshes["m"][0]), RADIUS, atol=1e-12)
    mid = Rotation.from_euler("x", 0.0 if 2 * theta < 180 else 180.0, degrees=True).as_matrix()
    np.testing.assert_allclose(dq.meshes["m"][0], rest @ mid.T, atol=1e-12)


def test_dq_single_influence_is_rigid(tmp_path):
    p = spec(tmp_path, TUBE + """
        deformers:
          - {type: skinCluster, mesh: m, influences: [a, b], weights: {a: 1.0, b: 0.0},
             method: dualQuaternion}
        """)
    rest = p.evaluate([1]).meshes["m"][0]
    out = p.evaluate([1], {"a.rotateY": 70, "a.rotateZ": -20, "a.translateZ": 3}).meshes["m"][0]
    r = Rotation.from_euler("xyz", [0, 70, -20], degrees=True).as_matrix()
    np.testing.assert_allclose(out, rest @ r.T + [0, 0, 3], atol=1e-12)


def test_weight_blended_mixes_per_vertex(tmp_path):
    theta = 80.0
    lbs = spec(tmp_path, skin("")).evaluate([1], rolls(theta)).meshes["m"][0]
    dq = spec(tmp_path, skin("            method: dualQuaternion")).evaluate([1], rolls(theta))
    dq = dq.meshes["m"][0]
    for value in (0.0, 0.25, 1.0):
        out = spec(tmp_path, skin(f"            method: weightBlended\n"
                                  f"            blendWeights: {value}")).evaluate([1], rolls(theta))
        np.testing.assert_allclose(out.meshes["m"][0], (1 - value) * lbs + value * dq, atol=1e-12)
    listed = spec(tmp_path, skin("            method: weightBlended\n"
                                 "            blendWeights: [[3, 1.0], [5, 0.5]]"))
    out = listed.evaluate([1], rolls(theta)).meshes["m"][0]
    expected = lbs.copy()
    expected[3] = dq[3]
    expected[5] = 0.5 * (lbs[5] + dq[5])
    np.testing.assert_allclose(out, expected, atol=1e-12)
    np.savez(tmp_path / "blend.npz", blend=np.linspace(0, 1, RINGS * SIDES))
    filed = spec(tmp_path, skin("            method: weightBlended\n"
                                "            blendWeights: {file: blend.npz}"))
    b = np.linspace(0, 1, RINGS * SIDES)[:, None]
    np.testing.assert_allclose(filed.evaluate([1], rolls(theta)).meshes["m"][0],
                               (1 - b) * lbs + b * dq, atol=1e-12)


def test_dq_over_frames_with_envelope(tmp_path):
    p = spec(tmp_path, skin("            method: dualQuaternion\n            envelope: 0.5") + """
        frames: "1:3"
        animation:
          b.rotateX: {keys: [[1, 0], [3, 120]], tangents: linear}
        """)
    out = p.evaluate([1, 2, 3]).meshes["m"]
    rest = out[0]
    # half/half between Rx(0) and Rx(t): DQ gives Rx(t/2); envelope 0.5 halves the displacement
    for f, t in ((1, 0.0), (2, 60.0), (3, 120.0)):
        r = Rotation.from_euler("x", t / 2, degrees=True).as_matrix()
        np.testing.assert_allclose(out[f - 1], rest + 0.5 * (rest @ r.T - rest), atol=1e-12)


@pytest.mark.parametrize("lines, message", [
    ("            method: weightBlended", "needs blendWeights"),
    ("            blendWeights: 0.5", "only used by method weightBlended"),
    ("            method: weightBlended\n            blendWeights: 1.5", "between 0 and 1"),
    ("            method: weightBlended\n            blendWeights: [[999, 1.0]]", "vertex 999"),
    ("            method: weightBlended\n            blendWeights: {file: nope.npz}", "not found"),
    ("            method: weightBlended\n            blendWeights: {file: short.npz}",
     r"shape \(3,\)"),
    ("            method: quaternion", "method"),
])
def test_bad_skin_methods(tmp_path, lines, message):
    np.savez(tmp_path / "short.npz", blend=np.zeros(3))
    with pytest.raises(SpecError, match=message):
        spec(tmp_path, skin(lines))
