"""Golden meshes: every shipped spec matches its golden; failures are reported precisely."""

import json
import shutil

import numpy as np

from helpers import ROOT, flip_middle_bit, rigc


def test_all_shipped_specs_match_their_goldens(tmp_path):
    proc = rigc("golden", "check", "--report", tmp_path / "report.json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["ok"] and len(report["specs"]) == len(list((ROOT / "specs").glob("*.yaml")))


def test_a_moved_vertex_fails_with_frame_vertex_and_error(tmp_path):
    gold = tmp_path / "golden"
    shutil.copytree(ROOT / "golden" / "arm_fk", gold / "arm_fk")
    path = gold / "arm_fk" / "meshes.npz"
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["arm_skin"][3, 17, 1] += 0.01
    np.savez(path, **arrays)
    proc = rigc("golden", "check", "specs/arm_fk.yaml", "--golden-dir", gold,
                "--report", tmp_path / "r.json")
    assert proc.returncode == 1
    frame = arrays["frames"][3]
    assert f"at frame {frame:g}, vertex 17 (tolerance 0.0001)" in proc.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    mesh = report["specs"][0]["meshes"][0]
    assert mesh["worst_vertex"] == 17 and abs(mesh["worst_error"] - 0.01) < 1e-5


def test_missing_golden_and_changed_vertex_count(tmp_path):
    proc = rigc("golden", "check", "specs/arm_fk.yaml", "--golden-dir", tmp_path / "none",
                "--report", tmp_path / "r.json")
    assert proc.returncode == 1 and "no golden in" in proc.stdout
    gold = tmp_path / "golden"
    shutil.copytree(ROOT / "golden" / "arm_fk", gold / "arm_fk")
    path = gold / "arm_fk" / "meshes.npz"
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["arm_skin"] = arrays["arm_skin"][:, :-1]
    np.savez(path, **arrays)
    proc = rigc("golden", "check", "specs/arm_fk.yaml", "--golden-dir", gold,
                "--report", tmp_path / "r.json")
    assert proc.returncode == 1 and "vertex count changed: golden has 227, now 228" in proc.stdout


def test_update_writes_metadata(tmp_path):
    rigc("golden", "update", "specs/walk_cycle.yaml", "--golden-dir", tmp_path, check=True)
    meta = json.loads((tmp_path / "walk_cycle" / "meta.json").read_text())
    assert meta["schema"] == 1 and meta["vertex_counts"] == {"leg_L": 130, "leg_R": 130}
    assert meta["frames"][0] == -11 and len(meta["spec_hash"]) == 64


def test_a_damaged_golden_is_a_failed_check_that_says_so(tmp_path):
    """A golden whose bytes rotted (one bit of a mesh's data flipped: zipfile's CRC check)
    fails its check with the file named and what to do, exit 1, no traceback."""
    gold = tmp_path / "golden"
    shutil.copytree(ROOT / "golden" / "arm_fk", gold / "arm_fk")
    path = gold / "arm_fk" / "meshes.npz"
    flip_middle_bit(path, 0x04)
    proc = rigc("golden", "check", "specs/arm_fk.yaml", "--golden-dir", gold,
                "--report", tmp_path / "r.json")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert f"{path} cannot be read (damaged or not a golden)" in proc.stdout
    assert not json.loads((tmp_path / "r.json").read_text())["ok"]
