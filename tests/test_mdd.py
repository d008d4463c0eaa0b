"""MDD point caches (+ rest OBJ) and per-frame OBJ/PLY sequences round-trip."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from helpers import ROOT
from rigc.api import load
from rigc.errors import SpecError
from rigc.io.mdd import export_mdd, read_mdd, write_mdd
from rigc.io.meshio import read_mesh
from rigc.io.rigview import rest_points
from rigc.io.sequence import export_sequence, frame_numbers


def test_mdd_layout_is_big_endian_counts_times_then_points(tmp_path):
    times = np.array([0.0, 0.5])
    pts = np.arange(2 * 3 * 3, dtype=np.float64).reshape(2, 3, 3) / 4
    write_mdd(tmp_path / "c.mdd", times, pts)
    data = (tmp_path / "c.mdd").read_bytes()
    assert struct.unpack(">ii", data[:8]) == (2, 3)
    assert struct.unpack(">2f", data[8:16]) == (0.0, 0.5)
    assert struct.unpack(">18f", data[16:]) == tuple(pts.reshape(-1))
    t2, p2 = read_mdd(tmp_path / "c.mdd")
    np.testing.assert_array_equal(t2, times)
    np.testing.assert_array_equal(p2, pts)


def test_truncated_mdd_is_a_clear_error(tmp_path):
    write_mdd(tmp_path / "c.mdd", np.zeros(2), np.zeros((2, 5, 3)))
    (tmp_path / "bad.mdd").write_bytes((tmp_path / "c.mdd").read_bytes()[:-4])
    with pytest.raises(SpecError, match="header says 2 frames of 5 points"):
        read_mdd(tmp_path / "bad.mdd")


def test_export_mdd_round_trips_the_bake_with_a_rest_obj(tmp_path):
    program = load(ROOT / "specs" / "walk_cycle.yaml")
    frames = np.arange(1.0, 26.0)
    written = export_mdd(program, frames, tmp_path / "walk.mdd")
    assert [p.name for p in written] == ["walk.leg_L.mdd", "walk.leg_L.obj",
                                         "walk.leg_R.mdd", "walk.leg_R.obj"]
    result = program.evaluate(frames)
    rest = rest_points(program)
    for mesh in ("leg_L", "leg_R"):
        times, pts = read_mdd(tmp_path / f"walk.{mesh}.mdd")
        np.testing.assert_allclose(times, frames / 24.0, rtol=1e-7)
        np.testing.assert_allclose(pts, result.meshes[mesh], atol=1e-4)  # float32 storage
        obj = read_mesh(tmp_path / f"walk.{mesh}.obj")
        assert obj.vertices.shape == pts.shape[1:]
        np.testing.assert_allclose(obj.vertices, rest[mesh], atol=1e-5)


def test_obj_and_ply_sequences_round_trip(tmp_path):
    program = load(ROOT / "specs" / "arm_fk.yaml")
    frames = np.arange(1.0, 4.0)
    result = program.evaluate(frames)
    obj = export_sequence(program, frames, tmp_path / "seq" / "arm.obj")
    assert [p.name for p in obj] == ["arm.0001.obj", "arm.0002.obj", "arm.0003.obj"]
    ply = export_sequence(program, frames, tmp_path / "seq" / "arm.ply")
    for k in range(3):
        np.testing.assert_allclose(read_mesh(obj[k]).vertices, result.meshes["arm_skin"][k],
                                   atol=1e-5)
        np.testing.assert_array_equal(read_mesh(ply[k]).vertices, result.meshes["arm_skin"][k])
        np.testing.assert_array_equal(read_mesh(ply[k]).faces, program.meshes[0].faces)


def test_sequence_numbering():
    assert frame_numbers(np.array([-1.0, 0.0, 7.0])) == [-1, 0, 7]
    assert frame_numbers(np.array([1.0, 1.5, 2.0])) == [1, 2, 3]


def test_export_cli_writes_mdd_and_sequences(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    spec = str(ROOT / "specs" / "arm_fk.yaml")
    res = CliRunner().invoke(main, ["export", spec, "-o", str(tmp_path / "a.mdd"),
                                    "--frames", "1:4"])
    assert res.exit_code == 0, res.output
    assert read_mdd(tmp_path / "a.mdd")[1].shape[0] == 4
    res = CliRunner().invoke(main, ["export", spec, "-o", str(tmp_path / "s" / "a.obj"),
                                    "--frames", "2:3"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["a.0002.obj", "a.0003.obj"]
