"""rigc.io.crash_isolated: an untrusted binary file is read in a forked child, so a crash
in a C++ reader is a located exit 2. Each check runs in a fresh interpreter: this test
process has threads (pytest-xdist's), and read_isolated forks only a single-threaded one."""

import os
import subprocess
import sys

import pytest

from helpers import ROOT

CHILD = """
import os, signal, sys
from pathlib import Path
from rigc.errors import Mark, SpecError
from rigc.io.crash_isolated import read_isolated

def crash():
    os.kill(os.getpid(), signal.SIGSEGV)

def refuse():
    raise SpecError("its skeleton is damaged", Mark("x.usdc"))

case = sys.argv[1]
try:
    if case == "result":
        value, child = read_isolated(Path("x.usdc"), "USD", lambda a, b: (a + b, os.getpid()),
                                     40, 2)
        print(value, child, os.getpid())
    else:
        read_isolated(Path("x.usdc"), "USD", crash if case == "crash" else refuse)
except SpecError as err:
    print("SpecError", err.mark, err.message)
"""


def _run(case: str) -> str:
    done = subprocess.run([sys.executable, "-c", CHILD, case], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_the_result_comes_from_a_child_process():
    value, child, parent = _run("result").split()
    assert value == "42" and child != parent


def test_a_reader_that_refuses_raises_its_own_error_here():
    assert _run("refuse") == "SpecError x.usdc its skeleton is damaged"


def test_a_reader_that_crashes_is_a_spec_error_naming_the_signal():
    assert _run("crash") == ("SpecError x.usdc 'x.usdc' is not a readable USD file: the USD "
                             "library crashed reading it (signal SIGSEGV), so it is damaged; "
                             "nothing was written")


def test_a_damaged_crate_file_is_exit_2_whatever_usd_does_with_it(tmp_path):
    """tests/data/usd/walk_cycle_damaged.usdc: an exported walk_cycle.usdc with one byte
    changed, found by fuzzing; usd-core 26.11 segfaults reading its jointWeights. Another
    USD may refuse it instead: either way rigc says so, exit 2, and writes nothing."""
    pytest.importorskip("pxr")
    src = ROOT / "tests/data/usd/walk_cycle_damaged.usdc"
    done = subprocess.run([sys.executable, "-m", "rigc.cli", "import", str(src), "-o",
                           str(tmp_path / "walk.yaml")], capture_output=True, text=True,
                          cwd=ROOT, timeout=120, env=dict(os.environ, RIGC_CACHE_DIR=""))
    assert done.returncode == 2, done.stderr
    assert f"'{src}' is not a readable USD file" in done.stderr
    assert list(tmp_path.iterdir()) == []
