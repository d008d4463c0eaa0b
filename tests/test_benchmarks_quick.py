"""The benchmark suite runs (quick mode): it proves the runner works, never asserts times."""

import json
import subprocess
import sys

import pytest

from helpers import ROOT


@pytest.mark.slow  # 35-100 s on 2 cores: its own CI step (python3 -m pytest -q -m slow)
def test_quick_benchmarks_run(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "-o", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    cases = data["suites"]["bench_core"]["cases"]
    assert any(c["case"].startswith("skin linear") for c in cases)
    assert all(c["frames_per_s"] > 0 and c["speedup"] > 0 for c in cases)
    assert data["machine"]["cores"] >= 1
    production = data["suites"]["bench_production"]
    assert production["counts"]["spline_iks"] == 2 and production["counts"]["muscles"] > 0
