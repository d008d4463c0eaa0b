"""A bake's progress: the bar's fields (frames done of total, frames/s, time left, parts
done), its advance from inside a part's evaluation (mesh sub-chunks, also from pool
workers), no bar when piped or --quiet, and the summary line that ends every bake."""

import re
import time

import numpy as np
import pytest
from rich.console import Console

from helpers import ROOT, rigc, rigc_in_process
from rigc.api import load
from rigc.io import bake as baking
from rigc.io.bake_progress import BakeProgress

SPEC = "specs/walk_cycle.yaml"
SUMMARY = re.compile(r"^baked (\d+) frames in (\d+\.\d) s \(([\d,]+) frames/s\)$")


def test_bar_fields_count_frames_rate_time_left_and_parts():
    console = Console(record=True, force_terminal=True, width=160)
    with BakeProgress(True, 200, "shot", parts=4, console=console) as bar:
        bar.resume(20)  # found done: counted as done, not in the rate
        bar.start = time.monotonic() - 2.0  # as if this run had computed for 2 s
        bar.advance(80)
        fields = bar.fields()
        bar.part_done(0, counted=True)
        bar._bar.refresh()
    # 80 frames computed in ~2 s: 40 frames/s; 100 frames left at that rate: 2.5 s
    assert fields["frames"] == "100/200 frames"
    assert fields["rate"] == "40 frames/s"
    assert fields["left"] in ("0:02 left", "0:03 left")
    assert fields["parts"] == "0/4 parts"
    text = console.export_text()
    assert "baking shot" in text and "100/200 frames" in text and "1/4 parts" in text


def test_single_bake_advances_within_a_part(tmp_path, monkeypatch):
    """walk_cycle's 24 frames in one part, its mesh evaluated in sub-chunks of 5 frames
    (CHUNK_BYTES lowered): the bar moves five times, not once at the end."""
    counts = []
    monkeypatch.setattr(BakeProgress, "advance", lambda self, n: counts.append(n))
    program = load(ROOT / SPEC)
    per_frame = sum(m.vertex_count for m in program.meshes) * 3 * 8
    monkeypatch.setattr(baking, "CHUNK_BYTES", 5 * per_frame)
    baking.bake(program, np.arange(1, 25, dtype=float), tmp_path / "x.npz", progress=False)
    assert counts == [0, 5, 5, 5, 5, 4]  # resumed 0, then the sub-chunks


def test_pool_bake_advances_within_parts_and_counts_parts(tmp_path, monkeypatch):
    from rigc.io.farm import ProcessPoolExecutor

    counts, parts = [], []
    monkeypatch.setattr(BakeProgress, "advance", lambda self, n: counts.append(n))
    monkeypatch.setattr(BakeProgress, "part_done",
                        lambda self, n, counted: parts.append((n, counted)))
    program = load(ROOT / SPEC)
    pool = ProcessPoolExecutor(str(ROOT / SPEC), 2)
    try:
        baking.bake(program, np.arange(1, 25, dtype=float), tmp_path / "x.npz", chunk=12,
                    executor=pool, progress=False)
    finally:
        pool.close()
    assert counts == [0, 12, 12]  # reported by the workers as they evaluate
    assert parts == [(12, True), (12, True)]


def test_dask_local_bake_advances_within_parts_and_counts_parts(tmp_path, monkeypatch):
    """--dask-local's workers are threads of the bake: they report each mesh sub-chunk
    (CHUNK_BYTES lowered to 6 frames), each part's counts before its result."""
    pytest.importorskip("distributed")
    from rigc.io.farm import DaskExecutor

    counts, parts = [], []
    monkeypatch.setattr(BakeProgress, "advance", lambda self, n: counts.append(n))
    monkeypatch.setattr(BakeProgress, "part_done",
                        lambda self, n, counted: parts.append((n, counted)))
    program = load(ROOT / SPEC)
    per_frame = sum(m.vertex_count for m in program.meshes) * 3 * 8
    monkeypatch.setattr(baking, "CHUNK_BYTES", 6 * per_frame)
    executor = DaskExecutor(str(ROOT / SPEC), local_workers=2)
    try:
        baking.bake(program, np.arange(1, 25, dtype=float), tmp_path / "x.npz", chunk=12,
                    executor=executor, progress=False)
    finally:
        executor.close()
    assert counts == [0, 6, 6, 6, 6]  # resumed 0, then two sub-chunks of each part
    assert parts == [(12, True), (12, True)]


def test_piped_bake_draws_no_bar_and_ends_with_a_summary(tmp_path):
    proc = rigc("bake", SPEC, "--frames", "1:48", "-o", tmp_path / "x.npz", check=True)
    lines = proc.stderr.splitlines()
    assert not any("baking" in line or "frames/s" in line for line in lines[:-1]), lines
    match = SUMMARY.match(lines[-1])  # the bar would be "baking walk_cycle ... frames/s"
    assert match, lines
    frames, seconds, rate = int(match[1]), float(match[2]), int(match[3].replace(",", ""))
    assert frames == 48
    assert "\r" not in proc.stderr and "\x1b" not in proc.stderr
    assert rate > 0 and abs(rate * max(seconds, 0.05) - 48) <= 0.1 * rate + 1


def test_quiet_bake_ends_with_a_summary(tmp_path):
    code, err = rigc_in_process("bake", SPEC, "--frames", "1:12", "-q", "-o", tmp_path / "x.npz")
    assert code == 0
    assert SUMMARY.match(err.strip().splitlines()[-1]), err


def test_summary_counts_resumed_frames_apart():
    assert baking.bake_summary(100, 40, 2.0) == "baked 100 frames in 2.0 s (30 frames/s, 40 resumed)"
    assert baking.bake_summary(48, 0, 0.5) == "baked 48 frames in 0.5 s (96 frames/s)"
