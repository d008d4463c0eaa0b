"""Small shared helpers for tests: write a spec, compile it, run the CLI."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from rigc.api import load

ROOT = Path(__file__).resolve().parent.parent


def spec(tmp_path: Path, body: str, name: str = "t.yaml"):
    """Write a spec (header added) into tmp_path and compile it."""
    path = tmp_path / name
    path.write_text("rigc: 1\nname: t\n" + textwrap.dedent(body))
    return load(path)


def rigc(*args, cwd=None, check=False) -> subprocess.CompletedProcess:
    """Run the real `rigc` entry point in a subprocess."""
    proc = subprocess.run([sys.executable, "-m", "rigc.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd or ROOT, timeout=120)
    if check and proc.returncode != 0:
        raise AssertionError(proc.stderr)
    return proc


def forget_simulations(program) -> None:
    """Drop what the program's simulation ops hold in memory (their runtime state), so the
    next evaluation reads the disk cache or simulates again."""
    for op in program.ops:
        op.prepare()
