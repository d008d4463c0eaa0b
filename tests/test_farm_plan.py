"""`rigc farm plan`: the job list a farm scheduler submits, run here by a shell loop, and
the assembly job's refusals (missing parts, parts of another spec, other settings, another
rigc). The expected meshes come from a second method: the whole range evaluated in this
process in one call (Program.evaluate), cast to float32 as the bake's layout is."""

import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, rigc_in_process
from rigc.api import load
from rigc.io.atomic import atomic_save_npz

SPEC = ROOT / "specs/walk_cycle.yaml"


def _plan(tmp_path: Path, *extra) -> dict:
    code, err = rigc_in_process("farm", "plan", SPEC, "--frames", "1:48", "--chunk", "20",
                                "--bake-output", tmp_path / "shot.npz", "-o",
                                tmp_path / "jobs.json", *extra)
    assert code == 0, err
    return json.loads((tmp_path / "jobs.json").read_text())


def _expected(frames: np.ndarray) -> dict[str, np.ndarray]:
    result = load(SPEC).evaluate(frames, fast=False)
    return {name: np.asarray(p, dtype=np.float32) for name, p in result.meshes.items()}


def _jobs(plan: dict, kind: str) -> list[dict]:
    return [j for j in plan["jobs"] if j["kind"] == kind]


def test_plan_lists_every_chunk_and_the_assembly_after_them(tmp_path):
    plan = _plan(tmp_path)
    parts = _jobs(plan, "part")
    assert [j["frames"] for j in parts] == ["1:20", "21:40", "41:48"]
    assert [j["count"] for j in parts] == [20, 20, 8]
    (assemble,) = _jobs(plan, "assemble")
    assert assemble["after"] == [j["id"] for j in parts]
    assert plan["kernels"] == "reference"  # 2 x 62 vertices x 48 frames: far below 25e6
    for job in plan["jobs"]:  # the evaluation path is in every job's command line
        assert job["argv"][job["argv"].index("--kernels") + 1] == "reference"
        assert shlex.split(job["command"]) == job["argv"]
    assert "--part-of" in parts[0]["argv"] and "--assemble" in assemble["argv"]
    assert Path(parts[1]["output"]) == tmp_path / "shot.npz.parts" / "part_21_40.npz"


def test_plan_run_by_a_shell_loop_equals_a_single_bake(tmp_path):
    plan = _plan(tmp_path)
    rigc = f"{shlex.quote(sys.executable)} -m rigc.cli"
    commands = tmp_path / "commands.txt"  # what a farm's submit script reads
    commands.write_text("".join(rigc + j["command"][len("rigc"):] + "\n" for j in plan["jobs"]))
    loop = f'while IFS= read -r job; do eval "$job" || exit 1; done < {shlex.quote(str(commands))}'
    proc = subprocess.run(["sh", "-c", loop], cwd=tmp_path, capture_output=True, text=True,
                          timeout=180)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "shot.npz"
    expected = _expected(np.arange(1, 49, dtype=float))
    with np.load(out) as npz:
        for name, points in expected.items():
            assert np.array_equal(npz[name], points), name
    single = tmp_path / "single.npz"
    assert rigc_in_process("bake", SPEC, "--frames", "1:48", "-o", single)[0] == 0
    assert out.read_bytes() == single.read_bytes()
    assert not (tmp_path / "shot.npz.parts").exists()


def _run_job(job: dict) -> tuple[int, str]:
    return rigc_in_process(*job["argv"][1:])


def test_a_chunk_run_twice_writes_the_same_part(tmp_path):
    job = _jobs(_plan(tmp_path), "part")[1]
    assert _run_job(job)[0] == 0
    first = Path(job["output"]).read_bytes()
    assert _run_job(job)[0] == 0
    assert Path(job["output"]).read_bytes() == first


def _assemble(tmp_path: Path, plan: dict) -> tuple[int, str]:
    return _run_job(_jobs(plan, "assemble")[0])


def _all_parts(plan: dict, but: str | None = None) -> None:
    for job in _jobs(plan, "part"):
        if job["id"] != but:
            assert _run_job(job)[0] == 0


def test_assembly_refuses_missing_parts(tmp_path):
    plan = _plan(tmp_path)
    _all_parts(plan, but="part_21_40")
    code, err = _assemble(tmp_path, plan)
    assert code == 2
    assert "1 of 3 parts missing: part_21_40.npz (frames 21:40)" in err
    assert "--assemble" in err and "Traceback" not in err
    assert not (tmp_path / "shot.npz").exists()
    assert len(list((tmp_path / "shot.npz.parts").glob("part_*"))) == 2  # left to finish


def test_assembly_refuses_parts_of_another_spec(tmp_path):
    plan = _plan(tmp_path)
    _all_parts(plan)
    other = tmp_path / "walk_cycle.yaml"  # the same rig, one key changed
    other.write_text(SPEC.read_text().replace("[4, 88.5]", "[4, 88.0]"))
    argv = _jobs(plan, "part")[0]["argv"][1:]
    assert rigc_in_process(*[str(other) if a == str(SPEC) else a for a in argv])[0] == 0
    code, err = _assemble(tmp_path, plan)
    assert code == 2
    assert "part_1_20.npz was made from another spec" in err


@pytest.mark.parametrize("option, value, why", [
    ("--kernels", "compiled", "with other --kernels ('compiled', not 'reference')"),
    ("--set", "hip_L.rotateZ=5", "with other --set values"),
])
def test_assembly_refuses_parts_with_other_settings(tmp_path, option, value, why):
    if value == "compiled":
        pytest.importorskip("numba")
    plan = _plan(tmp_path)
    _all_parts(plan)
    argv = _jobs(plan, "part")[2]["argv"][1:]
    if option == "--kernels":
        argv[argv.index("--kernels") + 1] = value
    else:
        argv += [option, value]
    assert rigc_in_process(*argv)[0] == 0
    code, err = _assemble(tmp_path, plan)
    assert code == 2
    assert f"part_41_48.npz was made {why}" in err


def test_assembly_refuses_parts_of_another_chunking(tmp_path):
    plan = _plan(tmp_path)
    _all_parts(plan, but="part_1_20")
    for frames in ("1:10", "11:20"):  # a job list made with --chunk 10
        assert rigc_in_process("bake", SPEC, "--frames", frames, "--part-of",
                               tmp_path / "shot.npz", "--kernels", "reference")[0] == 0
    code, err = _assemble(tmp_path, plan)
    assert code == 2
    assert "part_1_20.npz (frames 1:20)" in err
    assert "part_11_20.npz, part_1_10.npz: not chunks of --frames 1:48 --chunk 20" in err


def test_assembly_refuses_parts_of_another_rigc_version(tmp_path):
    plan = _plan(tmp_path)
    _all_parts(plan)
    path = tmp_path / "shot.npz.parts" / "part_21_40.npz"
    with np.load(path) as npz:  # the same part, as another release would have stamped it
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(bytes(arrays["__meta__"]).decode())
    meta["rigc"] = "0.0.1"
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    atomic_save_npz(path, arrays)
    code, err = _assemble(tmp_path, plan)
    assert code == 2
    assert "part_21_40.npz was made by rigc 0.0.1" in err


def test_plan_of_an_unknown_set_attribute_is_exit_2(tmp_path):
    code, err = rigc_in_process("farm", "plan", SPEC, "--chunk", "10", "--set",
                                "hip_L.nope=1", "-o", tmp_path / "jobs.json")
    assert code == 2
    assert "nope" in err
    assert not (tmp_path / "jobs.json").exists()
