"""The real `rigc` entry point on the shipped specs."""

import json
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, rigc


def test_build_writes_program_and_summary(tmp_path):
    proc = rigc("build", "specs/arm_fk.yaml", "-o", tmp_path, check=True)
    assert "arm_fk: 5 nodes" in proc.stdout and "228 vertices" in proc.stdout
    assert (tmp_path / "arm_fk.rigc").exists()


def test_pose_from_program_equals_pose_from_spec(tmp_path):
    rigc("build", "specs/arm_fk.yaml", "-o", tmp_path, check=True)
    rigc("pose", tmp_path / "arm_fk.rigc", "--frame", "17.5", "--set", "wrist.rx=33",
         "-o", tmp_path / "a.npz", check=True)
    rigc("pose", "specs/arm_fk.yaml", "--frame", "17.5", "--set", "wrist.rotateX=33",
         "-o", tmp_path / "b.npz", check=True)
    a, b = np.load(tmp_path / "a.npz"), np.load(tmp_path / "b.npz")
    np.testing.assert_array_equal(a["arm_skin"], b["arm_skin"])
    assert a["arm_skin"].shape == (1, 228, 3) and a["arm_skin"].dtype == np.float32
    assert a["frames"].dtype == np.float64 and a["frames"].tolist() == [17.5]


def test_joints_json_layout(tmp_path):
    out = tmp_path / "j.json"
    rigc("pose", "specs/arm_fk.yaml", "--frame", "1", "--set", "shoulder.rotateZ=90",
         "-o", tmp_path / "p.obj", "--joints", out, check=True)
    data = json.loads(out.read_text())
    assert set(data) == {"shoulder", "elbow", "wrist", "hand"}
    hand = np.array(data["hand"])
    assert hand.shape == (4, 4)
    # shoulder at (0,140,0) turned 90° about Z: the chain (30+26+8) points up +Y
    np.testing.assert_allclose([hand[0][3], hand[1][3], hand[2][3]], [0, 204, 0], atol=1e-9)
    np.testing.assert_allclose(hand[3], [0, 0, 0, 1])


def test_pose_obj_per_mesh_names(tmp_path):
    rigc("pose", "specs/walk_cycle.yaml", "--frame", "7", "-o", tmp_path / "pose.obj", check=True)
    assert (tmp_path / "pose.leg_L.obj").exists() and (tmp_path / "pose.leg_R.obj").exists()
    text = (tmp_path / "pose.leg_L.obj").read_text()
    assert text.count("\nv ") + text.startswith("v ") == 130


def test_bake_layout_and_agreement_with_pose(tmp_path):
    rigc("bake", "specs/arm_fk.yaml", "--frames", "1:10", "-o", tmp_path / "b.npz", check=True)
    with np.load(tmp_path / "b.npz") as npz:
        assert set(npz.files) == {"arm_skin", "frames"}
        baked, frames = npz["arm_skin"], npz["frames"]
    assert baked.shape == (10, 228, 3) and baked.dtype == np.float32
    np.testing.assert_array_equal(frames, np.arange(1, 11, dtype=float))
    rigc("pose", "specs/arm_fk.yaml", "--frame", "7", "-o", tmp_path / "p.npz", check=True)
    np.testing.assert_array_equal(np.load(tmp_path / "p.npz")["arm_skin"][0], baked[6])


def test_bad_set_is_a_clean_error_and_keeps_previous_output(tmp_path):
    target = tmp_path / "p.obj"
    target.write_text("previous good output\n")
    proc = rigc("pose", "specs/arm_fk.yaml", "--frame", "1", "--set", "wrist.rotateQ=1",
                "-o", target)
    assert proc.returncode == 2
    assert "--set: error: unknown attribute 'wrist.rotateQ' (did you mean 'wrist.rotate" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert target.read_text() == "previous good output\n"
    assert [p.name for p in tmp_path.iterdir()] == ["p.obj"]


def test_program_of_another_format_is_a_clear_error(tmp_path):
    from rigc.evaluate import program as prog

    rigc("build", "specs/arm_fk.yaml", "-o", tmp_path, check=True)
    path = tmp_path / "arm_fk.rigc"
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    record = json.loads(bytes(arrays["program.json"]).decode())
    record["format"] = prog.FORMAT_VERSION + 1
    arrays["program.json"] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    proc = rigc("pose", path, "--frame", "1", "-o", tmp_path / "x.obj")
    assert proc.returncode == 2 and "recompile it from its spec with 'rigc build'" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_walk_cycle_repeats_with_offset():
    """Cycle infinity: frame f+24 is frame f moved 140 cm forward (cycle with offset)."""
    from rigc.api import load

    p = load(ROOT / "specs/walk_cycle.yaml")
    frames = np.array([1, 4.5, 9, 13, 20])
    a = p.evaluate(frames).meshes["leg_L"]
    for k in (1, 3, -2):
        b = p.evaluate(frames + 24 * k).meshes["leg_L"]
        np.testing.assert_allclose(b - a, np.broadcast_to([0, 0, 140 * k], a.shape), atol=1e-9)


def test_console_script_builds(tmp_path):
    """`pip install` puts the `rigc` script beside this interpreter's (the test command
    installs first); every other test runs the module entry point."""
    import subprocess
    import sysconfig

    exe = Path(sysconfig.get_path("scripts")) / "rigc"
    assert exe.exists(), f"no console script at {exe}: pip install -e '.[test]' first"
    proc = subprocess.run([exe, "build", "specs/walk_cycle.yaml", "-o", tmp_path], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "walk_cycle.rigc").stat().st_size > 0


@pytest.mark.parametrize("command", [("bake", "-o", "{f}/x.npz"), ("pose", "--frame", "3", "-o",
                                                                     "{f}/x.obj")])
def test_an_output_the_file_system_refuses_is_a_clear_error(tmp_path, command):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    args = [a.replace("{f}", str(blocker)) for a in command]
    proc = rigc(args[0], "specs/arm_fk.yaml", *args[1:])
    assert proc.returncode == 2
    assert "cannot write" in proc.stderr and str(blocker) in proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    assert blocker.read_text() == "not a folder"
