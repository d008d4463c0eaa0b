"""The benchmarks' measuring helpers: benchmarks/storage.py writes exactly the bytes asked
for, where asked, and cleans up; bench_bake.rigc_process reports the child's own peak RSS."""

from pathlib import Path

import numpy as np
import pytest

from benchmarks.bench_bake import rigc_process
from benchmarks.storage import BLOCK, write_seconds
from helpers import ROOT


@pytest.fixture
def sizes_at_removal(monkeypatch):
    """{file name: its size when write_seconds removes it}."""
    seen: dict[str, int] = {}
    unlink = Path.unlink

    def recording(self, missing_ok=False):
        if self.exists():
            seen[self.name] = self.stat().st_size
        unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(Path, "unlink", recording)
    return seen


@pytest.mark.parametrize("processes, one_file", [(1, True), (2, True), (2, False), (3, False)])
def test_the_bytes_are_written_then_removed(tmp_path, sizes_at_removal, processes, one_file):
    nbytes = 2 * BLOCK + 12_345  # blocks and a partial block, split unevenly
    assert write_seconds(tmp_path, nbytes, processes, one_file) > 0
    share = -(-nbytes // processes)  # ceil: the last process writes the rest
    expected = ([nbytes] if one_file
                else [share] * (processes - 1) + [nbytes - share * (processes - 1)])
    assert sorted(sizes_at_removal.values()) == sorted(expected)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_writer_is_an_error(tmp_path):
    with pytest.raises(RuntimeError, match="storage writer failed"):
        write_seconds(tmp_path / "missing", 1000, 2, False)


def test_a_childs_peak_rss_is_its_own(tmp_path):
    """A parent holding 800 MB: os.wait4's ru_maxrss would report it for the child (Linux
    carries the high-water mark over exec); a `rigc build` of arm_fk needs well under
    200 MB (55 MB here)."""
    held = np.ones(100_000_000)  # 800 MB, touched
    times = rigc_process("build", ROOT / "specs/arm_fk.yaml", "-o", tmp_path)
    assert held[-1] == 1.0
    assert 10 < times.rss_mib < 200
    assert (tmp_path / "arm_fk.rigc").exists()
