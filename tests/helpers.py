"""Small shared helpers for tests: write a spec, compile it, run the CLI."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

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


def rigc_within(seconds: float, *args, cwd=None, preexec_fn=None) -> subprocess.CompletedProcess:
    """`rigc` in a subprocess that must finish within `seconds` (a hang fails the test
    instead of stalling the suite); `preexec_fn` e.g. caps the child's memory."""
    import pytest

    try:
        return subprocess.run([sys.executable, "-m", "rigc.cli", *map(str, args)],
                              capture_output=True, text=True, cwd=cwd or ROOT, timeout=seconds,
                              preexec_fn=preexec_fn)
    except subprocess.TimeoutExpired:
        pytest.fail(f"rigc {' '.join(map(str, args[:2]))} still running after {seconds} s")


def rigc_in_process(*args, cwd=None) -> tuple[int, str]:
    """The CLI in-process (a second of imports saved per call): (exit code, stderr); a
    traceback that escapes the CLI's guard fails the test."""
    result = rigc_result(*args, cwd=cwd)
    return result.exit_code, result.stderr


def rigc_result(*args, cwd=None):
    """The CLI in-process: click's Result (exit_code, stdout, stderr); a traceback that
    escapes the CLI's guard fails the test."""
    import os

    from click.testing import CliRunner

    from rigc.cli import main

    old = os.getcwd()
    os.chdir(cwd or ROOT)
    try:
        result = CliRunner().invoke(main, [str(a) for a in args])
    finally:
        os.chdir(old)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


def evaluated_meshes(spec_path: Path, frames: np.ndarray, compiled: bool) -> dict[str, np.ndarray]:
    """The meshes a bake of `frames` must hold: one evaluation on the given path, as float32."""
    result = load(spec_path).evaluate(frames, fast=compiled)
    return {name: np.asarray(p, dtype=np.float32) for name, p in result.meshes.items()}


def assert_meshes_equal(path: Path, expected: dict[str, np.ndarray], how: str) -> None:
    """The npz at `path` holds exactly `expected`'s meshes, float32, byte for byte."""
    with np.load(path) as npz:
        assert sorted(n for n in npz.files if n != "frames") == sorted(expected), how
        for name, points in expected.items():
            assert npz[name].dtype == np.float32, how
            assert np.array_equal(npz[name], points), f"{how}: {name} differs"


def flip_middle_bit(path: Path, mask: int = 0x08) -> None:
    """Bit rot: the byte in the middle of `path` XORed with `mask`."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= mask
    path.write_bytes(bytes(data))


def npy_with_header(header: bytes, payload: bytes = b"") -> bytes:
    """A version-1.0 .npy member whose header is `header` as given (padded to 64 bytes, as
    numpy pads), then `payload`: for headers numpy never writes (unclosed, trailing junk)."""
    padded = header + b" " * (-(len(header) + 11) % 64) + b"\n"
    return (np.lib.format.MAGIC_PREFIX + b"\x01\x00" + len(padded).to_bytes(2, "little")
            + padded + payload)
