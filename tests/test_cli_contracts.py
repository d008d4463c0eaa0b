"""CLI contracts from issue 15: exit 3 is always a bug, and messages that say enough.

Each case here failed on the main branch before its fix: an internal error
(exit 3) where the input was at fault or fine, or a message missing what the
user needed (an IK handle silently short of its target, a golden check not
saying that the spec changed).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from helpers import ROOT
from rigc.cli import main


def invoke(*args) -> tuple[int, str, str]:
    """The CLI in-process: (exit code, stdout, stderr); a traceback escaping is a failure."""
    result = CliRunner().invoke(main, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.parametrize("camera", ["nan,nan", "inf,10", "10,-inf", "1e999,0"])
def test_render_refuses_a_non_finite_camera(tmp_path, camera):
    out = tmp_path / "sheet.png"
    code, _, err = invoke("render", ROOT / "specs" / "arm_fk.yaml", "--camera", camera,
                          "-o", out)
    assert code == 2, err
    assert err.startswith(f"--camera: error: camera '{camera}': azimuth and elevation must "
                          "be finite")
    assert not out.exists()


def test_fast_bake_of_a_jiggle_exits_0(tmp_path):
    """`RIGC_FAST=1 rigc bake specs/belly_jiggle.yaml --frames 1:200` was exit 3 (a float32
    goal from the compiled skinning kernels reached the float64 volume patch); its meshes
    now agree with the reference bake's within the skinning kernels' float32 tolerance
    (1e-6 of the extent: tests/test_stateful_fast.py)."""
    outs = {}
    for fast in ("1", "0"):
        out = tmp_path / f"belly_{fast}.npz"
        env = dict(os.environ, RIGC_FAST=fast, RIGC_CACHE_DIR=str(tmp_path / f"cache{fast}"))
        proc = subprocess.run([sys.executable, "-m", "rigc.cli", "bake", "specs/belly_jiggle.yaml",
                               "--frames", "1:200", "-o", str(out)], capture_output=True,
                              text=True, cwd=ROOT, env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr
        with np.load(out) as npz:
            outs[fast] = npz["torso"].astype(np.float64)
    assert outs["1"].shape == (200, 210, 3)
    extent = float(np.abs(outs["0"]).max())
    assert float(np.abs(outs["1"] - outs["0"]).max()) <= 1e-6 * extent


# -- IK handles out of reach ---------------------------------------------------
REACH = """rigc: 1
name: reach
frames: "1:11"
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
  - {name: c, parent: b, translate: [10, 0, 0]}
  - {name: d, translate: [0, 50, 0]}
  - {name: e, parent: d, translate: [10, 0, 0]}
  - {name: f, parent: e, translate: [10, 0, 0]}
ik:
  - {type: rotatePlane, name: far_ik, startJoint: a, endJoint: c, translate: [15, 0, 0]}
  - {type: singleChain, name: near_ik, startJoint: d, endJoint: f, translate: [12, 50, 0]}
animation:
  far_ik.translateX: {keys: [[1, 15], [11, 25]], tangents: linear}
"""
# far_ik: bones 10 + 10 = 20 from a at the origin; the handle at x = 14 + frame, so beyond
# reach at frames 7..11 (x = 21..25), by x - 20: up to 5 cm at frame 11. near_ik: 12 < 20.
FAR = "rotatePlane IK far_ik: the handle is out of reach at"


@pytest.fixture
def reach_spec(tmp_path):
    path = tmp_path / "reach.yaml"
    path.write_text(REACH)
    return path


def test_build_summary_warns_once_per_handle_out_of_reach(reach_spec, tmp_path):
    code, out, err = invoke("build", reach_spec, "-o", tmp_path / "out")
    assert code == 0, err
    warnings = [line for line in out.splitlines() if "warning:" in line]
    assert warnings == [f"{reach_spec}:12:31: warning: {FAR} frames 7-11, falling short by "
                        "up to 5 cm"]


def test_pose_warns_on_stderr_with_the_frame_and_shortfall(reach_spec, tmp_path):
    code, _, err = invoke("pose", reach_spec, "--frame", "9", "-o", tmp_path / "p.npz")
    assert code == 0, err
    assert f"{FAR} frame 9, falling short by up to 3 cm" in err
    code, _, err = invoke("pose", reach_spec, "--frame", "6", "-o", tmp_path / "q.npz")
    assert code == 0 and "warning" not in err  # exactly at full reach: reached


def test_bake_warns_for_its_own_frames_only(reach_spec, tmp_path):
    code, _, err = invoke("bake", reach_spec, "--frames", "1:8", "-o", tmp_path / "b.npz")
    assert code == 0, err
    assert [line for line in err.splitlines() if "warning" in line] == [
        f"{reach_spec}:12:31: warning: {FAR} frames 7-8, falling short by up to 2 cm"]


@pytest.mark.parametrize("setting", ["far_ik.stretch=1", "far_ik.ikBlend=0",
                                     "far_ik.translateX=20"])
def test_no_warning_when_the_handle_is_reached_or_not_followed(reach_spec, tmp_path, setting):
    code, _, err = invoke("bake", reach_spec, "--set", setting, "-o", tmp_path / "b.npz")
    assert code == 0, err
    assert "warning" not in err


def test_reach_is_checked_in_chunks_with_the_same_answer(reach_spec, monkeypatch):
    """Long bakes evaluate the handles' inputs in chunks; runs spanning chunks join up."""
    from rigc.api import load
    from rigc.evaluate import reach

    monkeypatch.setattr(reach, "CHUNK_FRAMES", 3)  # chunks 1-3, 4-6, 7-9, 10-11
    warnings = reach.reach_warnings(load(reach_spec), np.arange(1.0, 12.0))
    assert warnings == [f"{reach_spec}:12:31: warning: {FAR} frames 7-11, falling short by "
                        "up to 5 cm"]


def test_a_one_bone_chain_aims_and_never_warns(tmp_path):
    """One bone aims at its handle (shoulder.yaml's clavicle): reach is not its job."""
    path = tmp_path / "aim.yaml"
    path.write_text(REACH.replace("endJoint: c, translate: [15, 0, 0]",
                                  "endJoint: b, translate: [15, 0, 0]"))
    code, out, err = invoke("build", path, "-o", tmp_path / "out")
    assert code == 0, err
    assert "warning" not in out + err


# -- golden check: did the spec change? ---------------------------------------
def test_golden_check_says_when_the_spec_changed(tmp_path):
    spec = tmp_path / "arm_fk.yaml"
    shutil.copy(ROOT / "specs" / "arm_fk.yaml", spec)
    gold, report = tmp_path / "gold", tmp_path / "r" / "report.json"
    assert invoke("golden", "update", spec, "--golden-dir", gold)[0] == 0
    stored = json.loads((gold / "arm_fk" / "meta.json").read_text())["spec_hash"]
    code, out, _ = invoke("golden", "check", spec, "--golden-dir", gold, "--report", report)
    assert code == 0 and "changed" not in out

    spec.write_text(spec.read_text().replace("[24, 35]", "[24, 36]"))  # a key moved
    code, out, _ = invoke("golden", "check", spec, "--golden-dir", gold, "--report", report)
    assert code == 1
    head = out.splitlines()[0]
    assert head.startswith(f"FAIL {spec}: the spec or a file it reads changed since the golden "
                           f"was written (spec hash {stored[:12]} in meta.json, now ")
    assert "max error" in out.splitlines()[1]
    entry = json.loads(report.read_text())["specs"][0]
    assert entry["spec_changed"].startswith("the spec or a file it reads changed")

    spec.write_text("# a comment\n" + spec.read_text().replace("[24, 36]", "[24, 35]"))
    code, out, _ = invoke("golden", "check", spec, "--golden-dir", gold, "--report", report)
    assert code == 0  # the meshes still match; the hash says the file is not the same
    assert out.startswith(f"ok   {spec}: the spec or a file it reads changed")


def test_a_bakes_reach_check_simulates_on_the_bakes_own_path(tmp_path, monkeypatch):
    """The creature's IK handles sit downstream of its simulation: `rigc bake` checks their
    reach on the bake's kernel path (kernel_choice), so the simulation cache (keyed by the
    path) holds what the bake then reads, instead of one simulation per path."""
    import shutil

    from helpers import ROOT, rigc_result

    from rigc.api import load
    from rigc.evaluate.simulation import SimulationCache

    seen: list = []
    extend = SimulationCache._extend

    def spy(self, need, fast):
        seen.append(fast)
        return extend(self, need, fast)

    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))
    load(ROOT / "specs" / "creature.yaml", cached=True)  # compiled and cached; its
    shutil.rmtree(tmp_path / "cache" / "sim")  # correctives' poses simulated: forget them
    monkeypatch.setattr(SimulationCache, "_extend", spy)
    for kernels in ("reference", "compiled"):
        seen.clear()
        out = tmp_path / f"{kernels}.npz"
        result = rigc_result("bake", "specs/creature.yaml", "--frames", "1:24", "--kernels",
                             kernels, "-o", out, "--quiet")
        assert result.exit_code == 0, result.stderr
        assert seen and set(seen) == {kernels == "compiled"}
