"""A real Dask cluster on this machine: `dask scheduler` and two `dask worker` processes on
127.0.0.1 (free ports), a bake through `--scheduler`, one worker SIGKILLed mid-bake; the
output must be byte-identical to a local bake. Everything started is stopped by pid."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import ROOT, rigc_in_process

pytest.importorskip("distributed")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as out:
        return subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=ROOT, stdout=out,
                                stderr=subprocess.STDOUT)


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_for_workers(address: str, count: int, seconds: float) -> None:
    from distributed import Client

    with Client(address, timeout=seconds) as client:
        client.wait_for_workers(count, timeout=seconds)


@pytest.mark.slow  # a scheduler, two workers and a bake: ~20 s on a loaded 2-core box
def test_bake_on_a_dask_cluster_survives_a_killed_worker(tmp_path):
    spec = tmp_path / "walk.yaml"  # walk_cycle with 1,640-vertex legs, 300 frames
    text = (ROOT / "specs/walk_cycle.yaml").read_text()
    text = text.replace("ringsPerSegment: 6, sides: 10", "ringsPerSegment: 20, sides: 40")
    spec.write_text(text.split("\ntests:")[0] + "\n")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(_start(["scheduler", "--host", "127.0.0.1", "--port", str(port),
                             "--no-dashboard"], tmp_path / "scheduler.log"))
        workers = [_start(["worker", address, "--nthreads", "1", "--no-nanny",
                           "--no-dashboard", "--name", f"w{i}"], tmp_path / f"worker{i}.log")
                   for i in range(2)]
        procs += workers
        _wait_for_workers(address, 2, 30)
        out = tmp_path / "cluster.npz"
        bake = subprocess.Popen([sys.executable, "-m", "rigc.cli", "bake", str(spec),
                                 "--frames", "1:300", "--chunk", "3", "--kernels", "reference",
                                 "--scheduler", address, "-o", str(out)], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(bake)
        journal = tmp_path / "cluster.npz.parts" / "manifest.json"
        deadline = time.monotonic() + 60
        while not journal.exists() and bake.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert bake.poll() is None, "the bake ended before a worker could be killed"
        os.kill(workers[0].pid, signal.SIGKILL)  # mid-bake: its tasks go to the other
        stdout, stderr = bake.communicate(timeout=120)
        assert bake.returncode == 0, stderr
        assert workers[0].wait(timeout=10) == -signal.SIGKILL
        assert workers[1].poll() is None  # the survivor did the rest
    finally:
        _stop(procs)
    local = tmp_path / "local.npz"
    code, err = rigc_in_process("bake", spec, "--frames", "1:300", "--kernels", "reference",
                                "-o", local)
    assert code == 0, err
    assert out.read_bytes() == local.read_bytes()
