"""Finite or failing: every output is finite as stored (float32), --set obeys the attribute's
range and the spec's limit on numbers, and a frame is finite and within ±1e6 (for a
simulation: within 1e6 frames of its start).

The expected frames are worked out by hand: `b.tx = exp(frame)` with every vertex bound to
`b` moves vertices by exp(frame) - 1 along x, and float32's largest value is 3.4028e38:
exp(88) = 1.65e38 is stored, exp(89) = 4.49e38 is not.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, rigc_within
from helpers import rigc_in_process as cli
from rigc.errors import EvalError
from rigc.evaluate.program import check_finite

F32_MAX = 3.4028234663852886e38

EXP_SPEC = """\
rigc: 1
name: exp
frames: "85:92"
joints:
  - {name: a}
  - {name: b, parent: a, translate: [1, 0, 0]}
transforms:
  - name: ctl
    type: locator
    attributes:
      - {name: amount, default: 1, min: 0, max: 1}
expressions: |
  b.tx = exp(frame) * ctl.amount;
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}
deformers:
  - {type: skinCluster, mesh: m, influences: [b]}
tests:
  golden: {frames: [85, 89]}
"""


@pytest.fixture
def exp_spec(tmp_path: Path) -> Path:
    path = tmp_path / "exp.yaml"
    path.write_text(EXP_SPEC)
    return path


def test_the_hand_worked_frames_bracket_float32s_limit():
    assert math.exp(88) < F32_MAX < math.exp(89)
    assert float(np.finfo(np.float32).max) == F32_MAX


def test_a_float64_value_beyond_float32_is_not_finite():
    values = np.zeros((4, 2, 3))
    values[2, 1, 0] = -3.5e38  # finite in float64, -inf once stored as float32
    with pytest.raises(EvalError, match="mesh 'm' is not finite at frame 12"):
        check_finite(values, "mesh 'm'", np.arange(10.0, 14.0))
    values[2, 1, 0] = -3.4e38  # the largest magnitudes float32 holds pass
    values[3] = 3.4e38
    check_finite(values, "mesh 'm'", np.arange(10.0, 14.0))


def test_pose_joints_beyond_float32_exit_1_naming_node_and_frame(exp_spec, tmp_path):
    """The mesh follows `a` only here, so the world matrix of `b` is what overflows."""
    exp_spec.write_text(EXP_SPEC.replace("influences: [b]", "influences: [a]"))
    code, err = cli("pose", exp_spec, "--frame", 88, "-o", "a.obj", "--joints", "a.json",
                    cwd=tmp_path)
    assert code == 0, err
    code, err = cli("pose", exp_spec, "--frame", 89, "-o", "b.obj", "--joints", "b.json",
                    cwd=tmp_path)
    assert code == 1, err
    assert "world matrix of 'b' is not finite at frame 89" in err, err
    assert not (tmp_path / "b.obj").exists() and not (tmp_path / "b.json").exists()


def test_bake_beyond_float32_exit_1_at_the_first_bad_frame(exp_spec, tmp_path):
    code, err = cli("bake", exp_spec, "--frames", "85:92", "-o", "m.npz", cwd=tmp_path)
    assert code == 1, err
    assert "mesh 'm' is not finite at frame 89" in err, err
    assert not (tmp_path / "m.npz").exists()


def test_golden_update_refuses_to_store_values_beyond_float32(exp_spec, tmp_path):
    code, err = cli("golden", "update", exp_spec, "--golden-dir", "golden", cwd=tmp_path)
    assert code == 1, err
    assert "is not finite at frame 89" in err, err
    assert not (tmp_path / "golden" / "exp" / "meshes.npz").exists()


@pytest.mark.parametrize("suffix", [".mdd", ".obj", ".glb"])
def test_exports_beyond_float32_exit_1(exp_spec, tmp_path, suffix):
    code, err = cli("export", exp_spec, "--frames", "87:90", "-o", f"x{suffix}", cwd=tmp_path)
    assert code == 1, err
    assert "not finite at frame 89" in err, err
    assert not list(tmp_path.glob("x*"))


def test_set_outside_the_attributes_range_is_refused(exp_spec, tmp_path):
    code, err = cli("pose", exp_spec, "--frame", 1, "--set", "ctl.amount=1.5", "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 2, err
    assert "--set ctl.amount=1.5 is outside the attribute's range [0, 1]" in err, err
    code, err = cli("pose", exp_spec, "--frame", 1, "--set", "ctl.amount=-0.1", "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 2 and "range [0, 1]" in err, err
    code, err = cli("pose", exp_spec, "--frame", 1, "--set", "ctl.amount=0", "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 0, err  # the ends of the range are in it


def test_set_obeys_the_specs_limit_on_numbers(tmp_path):
    spec = ROOT / "specs" / "arm_fk.yaml"
    code, err = cli("pose", spec, "--frame", 1, "--set", "wrist.tx=1e13", "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 2, err
    assert "--set wrist.tx=1e13: numbers are limited to 1e+12 in magnitude" in err, err
    code, err = cli("pose", spec, "--frame", 1, "--set", "wrist.tx=-1e39", "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 2 and "limited to 1e+12" in err, err
    code, err = cli("pose", spec, "--frame", 1, "--set", "wrist.tx=1e12", "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 0, err


@pytest.mark.parametrize("frame", ["nan", "inf", "-inf"])
def test_frame_that_is_not_a_number_is_refused(tmp_path, frame):
    code, err = cli("pose", ROOT / "specs" / "arm_fk.yaml", "--frame", frame, "-o", "a.obj",
                    cwd=tmp_path)
    assert code == 2, err
    assert err.startswith("--frame: error: frame") and "is not a finite number" in err, err


def test_frame_beyond_a_million_is_refused(tmp_path):
    spec = ROOT / "specs" / "arm_fk.yaml"
    code, err = cli("pose", spec, "--frame", 1000001, "-o", "a.obj", cwd=tmp_path)
    assert code == 2 and "frame 1000001 is beyond frame ±1000000" in err, err
    code, err = cli("pose", spec, "--frame", -1000000, "-o", "a.obj", cwd=tmp_path)
    assert code == 0, err


def test_frame_range_beyond_a_million_is_refused(tmp_path):
    code, err = cli("bake", ROOT / "specs" / "arm_fk.yaml", "--frames", "2000000:2000010",
                    "-o", "a.npz", cwd=tmp_path)
    assert code == 2, err
    assert "frame range '2000000:2000010' goes beyond frame ±1000000" in err, err
    assert not (tmp_path / "a.npz").exists()


def test_simulated_pose_far_beyond_the_start_fails_at_once(tmp_path):
    """belly_jiggle simulates from frame -23: frame 1e9 hung (1e9 steps)."""
    proc = rigc_within(30, "pose", ROOT / "specs" / "belly_jiggle.yaml", "--frame", "1e9",
                       "-o", tmp_path / "a.obj")
    assert proc.returncode == 2, proc.stderr
    assert "frame 1000000000 is beyond frame ±1000000" in proc.stderr, proc.stderr


def test_a_simulations_length_counts_against_the_bound(tmp_path):
    """Frame 600,000 is within ±1e6, but 1.2e6 frames after a jiggle starting at -600,000."""
    body = (ROOT / "specs" / "belly_jiggle.yaml").read_text()
    assert "startFrame: -23 " in body
    spec = tmp_path / "far.yaml"
    spec.write_text(body.replace("startFrame: -23 ", "startFrame: -600000 "))
    proc = rigc_within(30, "pose", spec, "--frame", 600000, "-o", tmp_path / "a.obj")
    assert proc.returncode == 2, proc.stderr
    assert ("frame 600000 is 1200000 frames after the simulation's start frame -600000; "
            "a simulation runs at most 1000000 frames") in proc.stderr, proc.stderr
