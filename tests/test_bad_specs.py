"""Every invalid spec in tests/bad_specs/ fails cleanly through the real CLI.

Each file states the message fragment it must produce (first line
`# expect: ...`, or a sibling .expect file for files that cannot hold a
comment). The run must exit 2, print `file:line:col: error: ...`, show no
traceback and write nothing.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

BAD = Path(__file__).parent / "bad_specs"
CASES = sorted(BAD.glob("*.yaml"))


def expected(path: Path) -> str:
    side = path.with_suffix(".expect")
    text = side.read_text() if side.exists() else path.read_text(errors="replace")
    first = text.splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} states no expectation"
    return first[len("# expect: "):].strip()


def test_corpus_is_large_enough():
    assert len(CASES) >= 40


def run_build(path: Path, out: Path) -> tuple[int, str]:
    """`rigc build` through the CLI's own entry point, in-process (the corpus is large:
    a subprocess per case would cost a second of imports each; a few cases below also run
    as real subprocesses)."""
    from click.testing import CliRunner

    from rigc.cli import main

    result = CliRunner().invoke(main, ["build", str(path), "-o", str(out)])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception  # a traceback escaped the CLI's guard
    return result.exit_code, result.stderr


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_bad_spec(path: Path, tmp_path: Path):
    out = tmp_path / "out"
    code, stderr = run_build(path, out)
    assert code == 2, stderr
    assert "Traceback" not in stderr
    assert expected(path) in stderr, stderr
    first = stderr.splitlines()[0]
    assert re.match(rf"^{re.escape(str(path))}(:\d+:\d+)?: error: ", first), first
    assert not out.exists(), "a failed build must write nothing"


@pytest.mark.parametrize("name", ["duplicate_key", "unknown_parent", "expr_unknown_function",
                                  "binary_garbage"])
def test_bad_spec_in_a_real_process(name: str, tmp_path: Path):
    path = BAD / f"{name}.yaml"
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "rigc.cli", "build", str(path), "-o", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert expected(path) in proc.stderr, proc.stderr
    assert not out.exists()
