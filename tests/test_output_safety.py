"""Outputs never overwrite inputs, and a bake never mixes runs (issue 15).

Refusals run the CLI in-process (click's runner: no interpreter start-up); everything
that involves a kill, a signal or a lock held by another process runs real processes.
Expected values come from the files themselves (bytes unchanged), from a fresh bake (a
second, uninterrupted run) or, for --set, from the closed form of a root translation.
"""

from __future__ import annotations

import base64
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from helpers import ROOT

WALK = ROOT / "specs" / "walk_cycle.yaml"


def cli(*args):
    """Run `rigc ARGS` in this process; the result has exit_code, stdout and stderr."""
    from rigc.cli import main

    return CliRunner().invoke(main, [str(a) for a in args])


def ok(*args):
    """cli(ARGS), which must succeed."""
    res = cli(*args)
    assert res.exit_code == 0, res.stderr
    return res


@pytest.fixture
def arm(tmp_path, monkeypatch):
    """A folder holding arm_fk.yaml and elbow_corrective.yaml with its sculpt; cwd there."""
    for name in ("arm_fk.yaml", "elbow_corrective.yaml", "elbow_corrective_sculpt.obj"):
        shutil.copy(ROOT / "specs" / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _unchanged(folder: Path, name: str) -> bool:
    return (folder / name).read_bytes() == (ROOT / "specs" / name).read_bytes()


# -- outputs that are inputs, or each other ------------------------------------------------

def test_pose_joints_cannot_replace_the_spec(arm):
    res = cli("pose", "arm_fk.yaml", "--frame", "1", "--joints", "arm_fk.yaml")
    assert res.exit_code == 2
    assert res.stderr.strip() == ("--joints arm_fk.yaml: error: output would replace the spec "
                                  "it reads")
    assert _unchanged(arm, "arm_fk.yaml")
    assert not (arm / "out").exists()  # the mesh (-o default) was not written either


def test_pose_mesh_cannot_replace_the_sculpt_the_spec_reads(arm):
    res = cli("pose", "elbow_corrective.yaml", "--frame", "24", "-o",
              "elbow_corrective_sculpt.obj")
    assert res.exit_code == 2
    assert ("-o elbow_corrective_sculpt.obj: error: output would replace a file the spec reads "
            "(elbow_corrective_sculpt.obj)") in res.stderr
    assert _unchanged(arm, "elbow_corrective_sculpt.obj")


def test_golden_check_report_cannot_replace_the_spec(arm):
    res = cli("golden", "check", "arm_fk.yaml", "--report", "arm_fk.yaml")
    assert res.exit_code == 2
    assert "--report arm_fk.yaml: error: output would replace the spec it reads" in res.stderr
    assert _unchanged(arm, "arm_fk.yaml")


def test_golden_check_report_cannot_replace_the_golden_it_compares_with(arm):
    assert cli("golden", "update", "arm_fk.yaml").exit_code == 0
    meshes = arm / "golden" / "arm_fk" / "meshes.npz"
    before = meshes.read_bytes()
    res = cli("golden", "check", "arm_fk.yaml", "--report", meshes)
    assert res.exit_code == 2 and "output would replace the golden it compares with" in res.stderr
    assert meshes.read_bytes() == before


def test_golden_update_of_two_specs_with_one_stem_writes_nothing(arm):
    (arm / "other").mkdir()
    shutil.copy(arm / "arm_fk.yaml", arm / "other" / "arm_fk.yaml")
    res = cli("golden", "update", "arm_fk.yaml", "other/arm_fk.yaml")
    assert res.exit_code == 2
    assert "output would replace another output of this command" in res.stderr
    assert not (arm / "golden").exists()


def test_two_outputs_of_one_command_are_refused(arm):
    res = cli("pose", "arm_fk.yaml", "--frame", "1", "-o", "a.obj", "--joints", "a.obj")
    assert res.exit_code == 2
    assert ("--joints a.obj: error: output would replace another output of this command "
            "(-o a.obj)") in res.stderr
    assert not (arm / "a.obj").exists()


@pytest.mark.parametrize("how", ["dot-slash", "dot-dot", "symlinked spec", "hard link"])
def test_every_spelling_of_the_same_file_is_refused(arm, how):
    (arm / "sub").mkdir()
    spec, out = "arm_fk.yaml", {"dot-slash": "./arm_fk.yaml",
                                "dot-dot": "sub/../arm_fk.yaml"}.get(how)
    if how == "symlinked spec":  # reading through a link, writing the real file
        (arm / "link.yaml").symlink_to("arm_fk.yaml")
        spec, out = "link.yaml", "arm_fk.yaml"
    elif how == "hard link":
        os.link(arm / "arm_fk.yaml", arm / "hard.json")
        out = "hard.json"
    res = cli("pose", spec, "--frame", "1", "--joints", out)
    assert res.exit_code == 2, res.stderr
    assert f"--joints {out}: error: output would replace the spec it reads" in res.stderr
    assert _unchanged(arm, "arm_fk.yaml")


def test_export_mdd_rest_mesh_cannot_replace_the_sculpt(arm):
    res = cli("export", "elbow_corrective.yaml", "-o", "elbow_corrective_sculpt.mdd")
    assert res.exit_code == 2
    assert ("-o (rest mesh) elbow_corrective_sculpt.obj: error: output would replace a file "
            "the spec reads") in res.stderr
    assert _unchanged(arm, "elbow_corrective_sculpt.obj")
    assert not (arm / "elbow_corrective_sculpt.mdd").exists()


def test_export_sequence_frame_cannot_replace_a_file_the_spec_reads(arm):
    text = (arm / "elbow_corrective.yaml").read_text()
    (arm / "seq.yaml").write_text(text.replace("elbow_corrective_sculpt.obj", "seq.0002.obj"))
    shutil.copy(arm / "elbow_corrective_sculpt.obj", arm / "seq.0002.obj")
    res = cli("export", "seq.yaml", "-o", "seq.obj", "--frames", "1:3")
    assert res.exit_code == 2
    assert "-o seq.0002.obj: error: output would replace a file the spec reads" in res.stderr
    assert (arm / "seq.0002.obj").read_bytes() == (arm / "elbow_corrective_sculpt.obj").read_bytes()
    assert not (arm / "seq.0001.obj").exists()  # refused before the first frame was written


@pytest.mark.parametrize("command,out", [("graph", "g.dot"), ("render", "sheet.png"),
                                         ("export", "e.glb")])
def test_graph_render_export_refuse_a_link_to_the_spec(arm, command, out):
    (arm / out).symlink_to("arm_fk.yaml")
    res = cli(command, "arm_fk.yaml", "-o", out)
    assert res.exit_code == 2
    assert f"-o {out}: error: output would replace the spec it reads" in res.stderr
    assert (arm / out).is_symlink() and _unchanged(arm, "arm_fk.yaml")


def test_build_refuses_a_program_path_that_is_a_link_to_the_spec(arm):
    (arm / "arm_fk.rigc").symlink_to("arm_fk.yaml")
    res = cli("build", "arm_fk.yaml", "-o", ".")
    assert res.exit_code == 2
    assert "-o arm_fk.rigc: error: output would replace the spec it reads" in res.stderr
    assert (arm / "arm_fk.rigc").is_symlink() and _unchanged(arm, "arm_fk.yaml")


def _imported(arm: Path) -> Path:
    """arm_fk exported to glTF with its buffer in a file named like an import's side file
    (imp.arm_skin.obj); returns the glTF."""
    assert cli("export", "arm_fk.yaml", "-o", "rt.gltf", "--frames", "1:3").exit_code == 0
    doc = json.loads((arm / "rt.gltf").read_text())
    data = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    (arm / "imp.arm_skin.obj").write_bytes(data)
    doc["buffers"][0]["uri"] = "imp.arm_skin.obj"
    (arm / "ext.gltf").write_text(json.dumps(doc))
    return arm / "ext.gltf"


def test_import_side_files_cannot_replace_the_gltfs_buffer(arm):
    gltf = _imported(arm)
    buffer = (arm / "imp.arm_skin.obj").read_bytes()
    res = cli("import", gltf, "-o", "imp.yaml")
    assert res.exit_code == 2
    assert ("-o (mesh) imp.arm_skin.obj: error: output would replace a buffer file the glTF "
            "reads (imp.arm_skin.obj)") in res.stderr
    assert (arm / "imp.arm_skin.obj").read_bytes() == buffer
    assert not (arm / "imp.yaml").exists() and not (arm / "imp.arm_skin.weights.npz").exists()


def test_bake_cannot_replace_the_weights_an_imported_spec_reads(arm):
    gltf = _imported(arm)
    assert cli("import", gltf, "-o", "skin.yaml").exit_code == 0
    weights = arm / "skin.arm_skin.weights.npz"
    before = weights.read_bytes()
    res = cli("bake", "skin.yaml", "-o", weights)
    assert res.exit_code == 2
    assert "output would replace a file the spec reads (skin.arm_skin.weights.npz)" in res.stderr
    assert weights.read_bytes() == before


def test_bake_whose_working_folder_holds_the_spec_is_refused(arm):
    (arm / "x.npz.parts").mkdir()
    shutil.copy(arm / "arm_fk.yaml", arm / "x.npz.parts" / "arm_fk.yaml")
    res = cli("bake", "x.npz.parts/arm_fk.yaml", "-o", "x.npz")
    assert res.exit_code == 2 and "holds the spec it reads" in res.stderr
    assert _unchanged(arm / "x.npz.parts", "arm_fk.yaml")  # the bake would have removed it
    assert not (arm / "x.npz").exists()


# -- messages name the target, never the hidden temporary ---------------------------------

def test_a_refused_write_names_the_target_not_the_temporary(arm):
    (arm / "d.obj").mkdir()  # the file system refuses to rename a file over a folder
    res = cli("pose", "arm_fk.yaml", "--frame", "1", "-o", "d.obj")
    assert res.exit_code == 2
    assert res.stderr.strip() == "d.obj: error: cannot write: Is a directory"
    assert sorted(p.name for p in arm.iterdir()) == [
        "arm_fk.yaml", "d.obj", "elbow_corrective.yaml", "elbow_corrective_sculpt.obj"]


def test_a_bake_the_file_system_refuses_names_the_output_and_removes_its_parts(arm):
    (arm / "d.npz").mkdir()
    res = cli("bake", "arm_fk.yaml", "-o", "d.npz")
    assert res.exit_code == 2
    assert res.stderr.strip() == "d.npz: error: cannot write: Is a directory"
    assert not (arm / "d.npz.parts").exists()


def _full_disk(*args):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as fsync reports it: no name


def test_a_full_disk_during_an_atomic_write_names_the_target(tmp_path, monkeypatch):
    from rigc.io.atomic import atomic_write_bytes

    monkeypatch.setattr(os, "fsync", _full_disk)
    with pytest.raises(OSError) as caught:
        atomic_write_bytes(tmp_path / "mesh.obj", b"v 0 0 0\n")
    assert caught.value.errno == errno.ENOSPC
    assert caught.value.filename == str(tmp_path / "mesh.obj")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_at_the_end_of_a_bake_names_the_output_and_removes_its_parts(
        tmp_path, monkeypatch):
    from rigc.api import load
    from rigc.io.bake import bake

    program = load(WALK)
    monkeypatch.setattr(os, "fsync", _full_disk)  # the stream's last step: fsync the output
    with pytest.raises(OSError) as caught:
        bake(program, np.arange(1, 21, dtype=float), tmp_path / "shot.npz", chunk=10)
    assert caught.value.filename == str(tmp_path / "shot.npz")
    assert list(tmp_path.iterdir()) == []


# -- a failed bake leaves nothing behind ------------------------------------------------

def test_a_bake_failing_on_a_non_finite_value_removes_its_parts(arm):
    text = (arm / "arm_fk.yaml").read_text()
    (arm / "blowup.yaml").write_text(text.replace(
        "animation:", "expressions: |\n  shoulder.translateX = exp(frame);\n\nanimation:", 1))
    (arm / "shot.npz").write_bytes(b"previous good output")
    res = cli("bake", "blowup.yaml", "--frames", "1:800", "--chunk", "10", "-o", "shot.npz")
    assert res.exit_code == 1 and "finite" in res.stderr  # exp(frame) overflows part-way
    assert not (arm / "shot.npz.parts").exists()
    assert (arm / "shot.npz").read_bytes() == b"previous good output"


def test_a_bake_failing_on_a_bug_exits_3_and_removes_its_parts(tmp_path, monkeypatch):
    from rigc.evaluate.program import Program

    real = Program.evaluate_chunks

    def breaks_after_one_chunk(self, frames, *args, **kwargs):
        if frames[0] > 1:
            raise RuntimeError("a bug")
        yield from real(self, frames, *args, **kwargs)

    monkeypatch.setattr(Program, "evaluate_chunks", breaks_after_one_chunk)
    monkeypatch.chdir(tmp_path)
    res = cli("bake", WALK, "--frames", "1:40", "--chunk", "10", "-o", "shot.npz")
    assert res.exit_code == 3
    assert res.stderr.startswith("internal error: RuntimeError: a bug")
    assert list(tmp_path.iterdir()) == []


# -- resume is keyed on everything that changes the result --------------------------------

def test_farm_parts_made_with_another_set_are_recomputed(tmp_path):
    out = tmp_path / "shot.npz"
    for frames in ("1:20", "21:48"):
        ok("bake", WALK, "--frames", frames, "--set", "pelvis.translateX=5", "--part-of", out)
    proc = ok("bake", WALK, "--frames", "1:48", "-o", out)
    assert "resumed" not in proc.stdout
    fresh = tmp_path / "fresh.npz"
    ok("bake", WALK, "--frames", "1:48", "-o", fresh)
    assert out.read_bytes() == fresh.read_bytes()


def _streamed(parts: Path) -> int:
    try:
        return json.loads((parts / "manifest.json").read_text())["stream"]["streamed"]
    except (OSError, ValueError, KeyError):
        return 0


def _start_bake(out: Path, *args) -> subprocess.Popen:
    """A real `rigc bake` of walk_cycle in the background, once its journal counts frames."""
    proc = subprocess.Popen([sys.executable, "-m", "rigc.cli", "bake", str(WALK), "-o", str(out),
                             "--chunk", "10", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and _streamed(out.parent / (out.name + ".parts")) < 10:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    return proc


def _stop(proc: subprocess.Popen, sig=signal.SIGKILL) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
    return proc.wait(timeout=60)


def test_a_bake_killed_and_rerun_with_another_set_does_not_mix_runs(tmp_path):
    out = tmp_path / "shot.npz"
    killed = _start_bake(out, "--frames", "1:2000", "--set", "pelvis.translateX=5")
    _stop(killed)
    assert 10 <= _streamed(tmp_path / "shot.npz.parts") < 2000
    proc = ok("bake", WALK, "--frames", "1:2000", "--chunk", "10", "--set",
              "pelvis.translateX=-5", "-o", out)
    assert "resumed" not in proc.stdout
    plain = tmp_path / "plain.npz"
    ok("bake", WALK, "--frames", "1:2000", "-o", plain)
    with np.load(out) as moved, np.load(plain) as rest:
        for leg in ("leg_L", "leg_R"):  # the root moved by -5 in x moves every vertex so
            np.testing.assert_allclose(moved[leg], rest[leg] + [-5.0, 0, 0], atol=1e-4)


def _interrupted_at_frame_40(monkeypatch, run) -> None:
    """run() a bake that Ctrl-C stops once frame 40 is reached: the same path as a real
    one (KeyboardInterrupt out of the evaluation)."""
    from rigc.evaluate.program import Program

    real = Program.evaluate_chunks

    def until_frame_40(self, f, *args, **kwargs):
        if f[0] > 40:
            raise KeyboardInterrupt
        yield from real(self, f, *args, **kwargs)

    with monkeypatch.context() as m:
        m.setattr(Program, "evaluate_chunks", until_frame_40)
        with pytest.raises(KeyboardInterrupt):
            run()


def test_an_interrupted_output_resumes_only_with_the_same_skinning_kernels(tmp_path,
                                                                            monkeypatch):
    """The compiled (float32) and reference skinning kernels differ in the last bits, so an
    output begun with one is finished with the other only by starting over."""
    from rigc.api import load
    from rigc.io.bake import bake

    program = load(WALK)
    frames = np.arange(1, 101, dtype=float)

    def interrupt(out: Path, fast: bool) -> None:
        _interrupted_at_frame_40(monkeypatch, lambda: bake(program, frames, out, chunk=10,
                                                           fast=fast))
        assert _streamed(out.parent / (out.name + ".parts")) >= 10

    def finish(out: Path, fast: bool):
        return bake(program, frames, out, chunk=10, fast=fast)

    same, other, fresh = tmp_path / "same.npz", tmp_path / "other.npz", tmp_path / "fresh.npz"
    interrupt(same, False)
    interrupt(other, False)
    assert finish(same, False).resumed >= 10  # same kernels: resumed
    assert finish(other, True).resumed == 0  # other kernels: started over
    finish(fresh, True)
    assert other.read_bytes() == fresh.read_bytes()
    assert same.read_bytes() != fresh.read_bytes()  # the kernels do differ on this rig


def test_an_interrupted_output_is_not_resumed_after_the_anim_file_changed(tmp_path,
                                                                           monkeypatch):
    """Same --anim path, other content: the key holds the file's bytes, not its name."""
    from rigc.api import load
    from rigc.io.bake import bake

    anim, out = tmp_path / "move.yaml", tmp_path / "shot.npz"
    frames = np.arange(1, 101, dtype=float)

    def layer(distance: float):
        anim.write_text(f"rigc: 1\nanimation:\n  pelvis.translateX: "
                        f"{{keys: [[1, 0], [101, {distance}]], tangents: linear}}\n")
        return load(WALK, anim=anim)

    _interrupted_at_frame_40(monkeypatch, lambda: bake(layer(10.0), frames, out, chunk=10))
    assert _streamed(tmp_path / "shot.npz.parts") >= 10
    assert bake(layer(20.0), frames, out, chunk=10).resumed == 0
    plain = tmp_path / "plain.npz"
    bake(load(WALK), frames, plain)
    shift = np.zeros((len(frames), 1, 3))
    shift[:, 0, 0] = 20.0 * (frames - 1) / 100  # the new curve: 0 at frame 1, 20 at 101
    with np.load(out) as moved, np.load(plain) as rest:
        for leg in ("leg_L", "leg_R"):  # the root's x moves every vertex by as much
            np.testing.assert_allclose(moved[leg] - rest[leg],
                                       np.broadcast_to(shift, rest[leg].shape), atol=1e-4)


# -- one bake at a time per output ---------------------------------------------------------

def test_a_second_bake_fails_at_once_naming_the_pid_and_farm_jobs_do_not_lock(tmp_path):
    out = tmp_path / "shot.npz"
    first = _start_bake(out, "--frames", "1:100000")
    try:
        started = time.monotonic()
        second = cli("bake", WALK, "--frames", "1:48", "-o", out)  # this process: the second
        assert second.exit_code == 2
        assert f"{out}: error: another bake (pid {first.pid} on " in second.stderr
        assert time.monotonic() - started < 30  # it did not wait for the first
        job = cli("bake", WALK, "--frames", "1:20", "--part-of", out)
        assert job.exit_code == 0, job.stderr
        assert (tmp_path / "shot.npz.parts" / "part_1_20.npz").exists()
        assert first.poll() is None  # the first bake was never disturbed
    finally:
        _stop(first)
    assert not out.exists()


def test_the_lock_of_a_killed_bake_is_taken_over(tmp_path):
    out = tmp_path / "shot.npz"
    killed = _start_bake(out, "--frames", "1:2000")
    _stop(killed)
    lock = tmp_path / "shot.npz.parts" / "lock"
    assert lock.read_text().startswith(f"pid {killed.pid} on ")
    proc = ok("bake", WALK, "--frames", "1:2000", "--chunk", "10", "-o", out)
    assert "resumed from finished parts" in proc.stdout
    fresh = tmp_path / "fresh.npz"
    ok("bake", WALK, "--frames", "1:2000", "-o", fresh)
    assert out.read_bytes() == fresh.read_bytes()
    assert not (tmp_path / "shot.npz.parts").exists()


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, -signal.SIGTERM)])
def test_an_interrupted_bake_keeps_its_parts_to_resume(tmp_path, sig, code):
    out = tmp_path / "shot.npz"
    proc = _start_bake(out, "--frames", "1:2000")
    assert _stop(proc, sig) == code
    parts = tmp_path / "shot.npz.parts"
    assert _streamed(parts) >= 10 and (parts / "bake.npz.tmp").exists()
    assert not out.exists()
