"""The farm worker's pieces: CRC-32 chaining of spans written by workers (against zlib over
the concatenated bytes), rows written in place (against one sequential NpzStream), and a
worker refusing a rig that changed after the bake planned it."""

import os
import zlib

import numpy as np
import pytest

from helpers import ROOT
from rigc.api import load
from rigc.errors import SpecError
from rigc.io.bake_job import BakeJob
from rigc.io.crc_combine import crc32_combine
from rigc.io.farm_worker import WorkerState
from rigc.io.npz_stream import Member, NpzRegions, NpzStream


@pytest.mark.parametrize("first, second", [(0, 5), (1, 1), (7, 1000), (100_000, 3),
                                           (12_345, 99_999), (5, 0)])
def test_crc32_combine_equals_the_crc_of_the_concatenation(first, second):
    a, b = os.urandom(first), os.urandom(second)
    assert crc32_combine(zlib.crc32(a), zlib.crc32(b), len(b)) == zlib.crc32(a + b)


def test_rows_written_in_place_out_of_order_equal_a_sequential_stream(tmp_path):
    rng = np.random.default_rng(3)
    data = rng.standard_normal((10, 7, 3)).astype(np.float32)
    frames = np.arange(10, dtype=np.float64)
    members = [Member("mesh", "<f4", data.shape), Member("frames", "<f8", (10,))]
    with NpzStream(tmp_path / "a.npz", members) as sequential:
        sequential.write("mesh", data)
        sequential.write("frames", frames)
        sequential.finish(durable=False)
    with NpzStream(tmp_path / "b.npz", members) as stream:
        stream.write("frames", frames)
        with NpzRegions(tmp_path / "b.npz", members) as regions:  # as two workers would
            late = regions.write_rows("mesh", 6, data[6:])
            early = regions.write_rows("mesh", 0, data[:6])
        stream.advance("mesh", data[:6].nbytes, early)  # folded in frame order
        stream.advance("mesh", data[6:].nbytes, late)
        stream.finish(durable=False)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    with np.load(tmp_path / "b.npz") as npz:  # zipfile checks the chained CRC
        assert np.array_equal(npz["mesh"], data)


def test_rows_beyond_a_member_are_refused(tmp_path):
    members = [Member("mesh", "<f4", (4, 2, 3))]
    NpzStream(tmp_path / "c.npz", members).close()
    with NpzRegions(tmp_path / "c.npz", members) as regions:
        with pytest.raises(ValueError, match="rows beyond its shape"):
            regions.write_rows("mesh", 3, np.zeros((2, 2, 3), np.float32))


def test_a_worker_refuses_a_rig_changed_after_the_bake_planned_it(tmp_path):
    spec = tmp_path / "walk.yaml"
    spec.write_text((ROOT / "specs/walk_cycle.yaml").read_text())
    planned = load(spec).spec_hash
    spec.write_text(spec.read_text().replace("[4, 88.5]", "[4, 88.0]"))  # edited mid-bake
    job = BakeJob(str(spec), planned, str(tmp_path / "x"), (), (1.0,), (), False)
    with pytest.raises(SpecError, match="changed after the bake started"):
        WorkerState().program(job)
