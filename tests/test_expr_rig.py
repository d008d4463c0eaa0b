"""Expressions and driven keys inside rigs (issue 3): exact values through the CLI and API."""

import json

import numpy as np
import pytest

from helpers import rigc, spec
from rigc.errors import EvalError


def roll_about_x(parent: np.ndarray, child: np.ndarray) -> float:
    """The child's roll about its parent's X axis, in degrees (for pure X rotations)."""
    local = np.linalg.inv(parent) @ child
    return float(np.degrees(np.arctan2(local[2, 1], local[1, 1])))


@pytest.mark.parametrize("theta", [0.0, 37.0, 90.0, -135.0, 179.0])
def test_course_twist_lines_give_exact_rolls(tmp_path, theta):
    out = tmp_path / "j.json"
    rigc("pose", "specs/arm_wrist_twist_expr.yaml", "--frame", "1", "--set",
         f"wrist.rotateX={theta}", "-o", tmp_path / "p.obj", "--joints", out, check=True)
    m = {k: np.array(v) for k, v in json.loads(out.read_text()).items()}
    for joint, k in (("twist_1", 0.9), ("twist_2", 0.5), ("twist_3", 0.2)):
        assert roll_about_x(m["elbow"], m[joint]) == pytest.approx(k * theta, abs=1e-9)
        # and about the twist joint's own X axis: X is unchanged, the bone axis
        np.testing.assert_allclose(m[joint][:3, 0], m["elbow"][:3, 0], atol=1e-12)


def test_frame_time_and_custom_attributes(tmp_path):
    p = spec(tmp_path, """
        fps: 25
        joints:
          - name: ctrl
            attributes: [{name: bulge, default: 0.5}]
          - {name: a}
        expressions: |
          a.translateX = frame * 2 + ctrl.bulge;
          a.translateY = time;
          ctrl.scaleX = ctrl.bulge > 0.25 ? 3 : 4
        """)
    r = p.evaluate([10, 12.5], {"ctrl.bulge": 1.5})
    np.testing.assert_allclose(r.matrices["a"][:, 0, 3], [21.5, 26.5])
    np.testing.assert_allclose(r.matrices["a"][:, 1, 3], [0.4, 0.5])
    np.testing.assert_allclose(r.matrices["ctrl"][:, 0, 0], [3, 3])


def test_driven_keys_sum_like_blend_weighted(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: elbow}
          - {name: wrist}
          - name: ctrl
            attributes: [{name: bulge}]
        drivenKeys:
          - driven: ctrl.bulge
            curves:
              - {driver: elbow.rotateY, keys: [[0, 0], [-90, 1]], tangents: linear}
              - {driver: wrist.rotateX, keys: [[0, 0], [90, 0.5]], tangents: linear}
        expressions: |
          ctrl.translateX = ctrl.bulge * 10;
        """)
    r = p.evaluate([1], {"elbow.rotateY": -45, "wrist.rotateX": 180})
    # 0.5 from the elbow curve, 0.5 from the wrist curve (constant past its last key)
    assert r.matrices["ctrl"][0, 0, 3] == pytest.approx(10.0, abs=1e-12)


def test_domain_error_is_reported_not_emitted(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a}
        expressions: |
          a.translateX = sqrt(frame - 5);
        """)
    assert p.evaluate([5, 9]).matrices["a"][1, 0, 3] == pytest.approx(2.0)
    with pytest.raises(EvalError, match="non-finite"):
        p.evaluate([1])
