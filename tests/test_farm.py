"""Bakes that survive: parts, resume after SIGKILL (from the journal, CRC-checked), farm jobs, process pools and Dask."""

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, flip_middle_bit, npy_with_header, rigc
from tools import require_module

SPEC = "specs/walk_cycle.yaml"


def reference(tmp_path, frames="1:48"):
    ref = tmp_path / "reference.npz"
    rigc("bake", SPEC, "--frames", frames, "-o", ref, check=True)
    return ref.read_bytes()


def test_bake_is_deterministic_and_chunking_invisible(tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    rigc("bake", SPEC, "--frames", "1:48", "-o", a, check=True)
    rigc("bake", SPEC, "--frames", "1:48", "--chunk", "5", "-o", b, check=True)
    assert a.read_bytes() == b.read_bytes()
    assert not (tmp_path / "a.npz.parts").exists()


def test_farm_parts_then_assemble(tmp_path):
    out = tmp_path / "shot.npz"
    rigc("bake", SPEC, "--frames", "1:20", "--part-of", out, check=True)
    rigc("bake", SPEC, "--frames", "21:48", "--part-of", out, check=True)
    assert not out.exists() and len(list((tmp_path / "shot.npz.parts").glob("part_*"))) == 2
    proc = rigc("bake", SPEC, "--frames", "1:48", "-o", out, check=True)
    assert "48 resumed from finished parts" in proc.stdout
    assert out.read_bytes() == reference(tmp_path)


def test_parts_of_another_spec_version_are_recomputed(tmp_path):
    out = tmp_path / "shot.npz"
    rigc("bake", SPEC, "--frames", "1:20", "--part-of", out, check=True)
    part = next((tmp_path / "shot.npz.parts").glob("part_*"))
    part.write_bytes(b"garbage from a crashed writer")
    proc = rigc("bake", SPEC, "--frames", "1:48", "-o", out, check=True)
    assert "resumed" not in proc.stdout
    assert out.read_bytes() == reference(tmp_path)


@pytest.mark.parametrize("damage", ["flipped_byte", "unparseable_header", "meta_not_a_record"])
def test_a_part_that_cannot_be_read_whole_is_recomputed(tmp_path, damage):
    """Bit rot in a farm job's part (zipfile's CRC check), a member header numpy did not
    write (its parser raises SyntaxError), or a stamp that is JSON but not a record: the
    part is baked again, exit 0, and the output is the one-process bake's."""
    out = tmp_path / "shot.npz"
    rigc("bake", SPEC, "--frames", "1:20", "--part-of", out, check=True)
    part = next((tmp_path / "shot.npz.parts").glob("part_*"))
    with np.load(part) as npz:
        arrays = {k: npz[k] for k in npz.files}
    if damage == "flipped_byte":
        flip_middle_bit(part)
    elif damage == "unparseable_header":
        with zipfile.ZipFile(part, "w") as z:
            for name, value in arrays.items():
                with z.open(name + ".npy", "w") as fh:
                    if name == "frames":
                        fh.write(npy_with_header(
                            b"{'descr': '<f8', 'fortran_order': False, 'shape': (20,"))
                    else:
                        np.lib.format.write_array(fh, value)
    else:
        arrays["__meta__"] = np.frombuffer(b"[1, 2]", dtype=np.uint8)
        np.savez(part, **arrays)
    proc = rigc("bake", SPEC, "--frames", "1:48", "-o", out, check=True)
    assert "resumed" not in proc.stdout
    assert out.read_bytes() == reference(tmp_path)


def _streamed(parts: Path) -> int:
    """Frames the interrupted bake's journal says are in its output."""
    try:
        return json.loads((parts / "manifest.json").read_text())["stream"]["streamed"]
    except (OSError, ValueError, KeyError):
        return 0


def _kill_mid_bake(tmp_path, out: Path) -> int:
    parts = tmp_path / (out.name + ".parts")
    proc = subprocess.Popen([sys.executable, "-m", "rigc.cli", "bake", SPEC, "--frames",
                             "1:6000", "--chunk", "10", "-o", str(out)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and _streamed(parts) < 10:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    found = _streamed(parts)
    assert found, f"no journal after the kill: {sorted(p.name for p in parts.glob('*'))}"
    return found


def test_sigkill_mid_bake_keeps_previous_output_and_resumes(tmp_path):
    out = tmp_path / "shot.npz"
    rigc("bake", SPEC, "--frames", "1:5", "-o", out, check=True)
    previous = out.read_bytes()
    finished = _kill_mid_bake(tmp_path, out)
    assert 10 <= finished < 6000, "the bake must be killed part-way"
    assert out.read_bytes() == previous  # the previous good output is intact
    leftovers = [p.name for p in tmp_path.iterdir() if p.name not in ("shot.npz", "shot.npz.parts")]
    assert leftovers == []  # no truncated output next to it
    resumed = rigc("bake", SPEC, "--frames", "1:6000", "--chunk", "10", "-o", out, check=True)
    assert "resumed from finished parts" in resumed.stdout
    assert out.read_bytes() == reference(tmp_path, "1:6000")


def test_damaged_interrupted_output_is_rebaked_not_trusted(tmp_path):
    out = tmp_path / "shot.npz"
    assert _kill_mid_bake(tmp_path, out) >= 10
    stream = tmp_path / "shot.npz.parts" / "bake.npz.tmp"
    data = bytearray(stream.read_bytes())
    data[1000] ^= 0xFF  # in the first mesh's frames, which the journal counts as written
    stream.write_bytes(bytes(data))
    resumed = rigc("bake", SPEC, "--frames", "1:6000", "--chunk", "10", "-o", out, check=True)
    assert "resumed" not in resumed.stdout
    assert out.read_bytes() == reference(tmp_path, "1:6000")


def test_process_pool_is_identical(tmp_path):
    out = tmp_path / "pool.npz"
    rigc("bake", SPEC, "--frames", "1:48", "--chunk", "6", "--workers", "2", "-o", out,
         check=True)
    assert out.read_bytes() == reference(tmp_path)


@pytest.mark.slow  # starting a Dask cluster and killing a worker: ~25 s on a loaded 2-core box
def test_dask_local_cluster_survives_a_killed_worker(tmp_path):
    distributed = require_module("distributed", "run a Dask local cluster")
    from rigc.api import load
    from rigc.io import farm
    from rigc.io.bake import bake

    out = tmp_path / "dask.npz"
    program = load(ROOT / SPEC)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        executor = farm.DaskExecutor(str(ROOT / SPEC))
        executor.client = client
        killed = []

        class Killing:  # kills one worker process as soon as work is flowing
            spec = executor.spec

            def __call__(self, job, phases):
                for item in executor(job, phases):
                    if not killed:
                        pid = next(iter(client.run(os.getpid).values()))
                        os.kill(pid, signal.SIGKILL)
                        killed.append(pid)
                    yield item

            def close(self):
                executor.close()

        killing = Killing()
        bake(program, np.arange(1, 241, dtype=float), out, chunk=4, executor=killing)
    finally:
        client.close()
        cluster.close()
    assert killed
    assert out.read_bytes() == reference(tmp_path, "1:240")


def _pool_workers(pid: int) -> list[int]:
    """The --workers processes a bake started (forked or spawned; not multiprocessing's
    resource tracker)."""
    children = []  # every thread's children: a pool may be started from any of them
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            children += (task / "children").read_text().split()
        except OSError:
            continue
    found = []
    for child in map(int, children):
        try:
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if b"resource_tracker" not in cmdline:
            found.append(child)
    return found


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_dead_pool_worker_costs_only_its_task(tmp_path):
    """SIGKILL of a --workers process mid-bake: the bake goes on (its task runs again in
    another process, rigc.io.farm_dispatch), says so on stderr, and gives the
    single-process bake's bytes."""
    out = tmp_path / "shot.npz"
    command = [sys.executable, "-m", "rigc.cli", "bake", SPEC, "--frames", "1:6000", "--chunk",
               "10", "--workers", "3", "-o", str(out)]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 60
    while time.time() < deadline and _streamed(tmp_path / "shot.npz.parts") < 10:
        time.sleep(0.01)
    workers = _pool_workers(proc.pid)
    # --workers 3: this process and two more (forked)
    assert proc.poll() is None and len(workers) == 2, ("the bake must be killed part-way",
                                                       proc.poll(), workers)
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "bake worker rigc-bake-worker-" in err and "died (exit code -9)" in err, err
    assert "Traceback" not in err
    assert out.read_bytes() == reference(tmp_path, "1:6000")
    assert not (tmp_path / "shot.npz.parts").exists()
