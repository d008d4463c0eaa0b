"""rigc.kernels.skin_csr32 (the numpy path's float32 blocked LBS) against a written-out
float64 Σ w·M·p on random rigs, and against the float64 reference on every shipped spec.

Tolerance: float32 operator, matrices and accumulation; for points within ±100 and
translations within ±50 the result stays within TOL = 1e-4 of float64.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigc.api import load
from rigc.kernels import skin_csr32
from rigc.kernels.skin_csr32 import BlockedOperator, BlockedWeights
from rigc.kernels.skin_fast import LinearSkinner

TOL = 1e-4
SPECS = sorted((Path(__file__).resolve().parent.parent / "specs").glob("*.yaml"))


def random_rig(v, k, f, joints, seed=0, scale=False):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-100, 100, (v, 3))
    index = np.argsort(rng.random((v, joints)), axis=1)[:, :k]
    weight = rng.uniform(0.05, 1.0, (v, k))
    weight /= weight.sum(axis=1, keepdims=True)
    mats = np.zeros((f, joints, 4, 4))
    mats[..., :3, :3] = Rotation.random(f * joints, random_state=seed).as_matrix().reshape(
        f, joints, 3, 3)
    if scale:
        mats[..., :3, :3] *= rng.uniform(0.5, 2.0, (f, joints, 1, 3))
    mats[..., :3, 3] = rng.uniform(-50, 50, (f, joints, 3))
    mats[..., 3, 3] = 1.0
    return index, weight, points, mats


def written_out(index, weight, points, mats):
    """Σ_k w_k · M_{j_k} · [p, 1], vertex by vertex in a Python loop over influences."""
    hom = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    out = np.zeros((len(mats), len(points), 3))
    for k in range(index.shape[1]):
        out += weight[None, :, k, None] * np.einsum("fvab,vb->fva", mats[:, index[:, k], :3], hom)
    return out


@pytest.mark.parametrize("v, k, f, joints", [(1, 1, 1, 1), (511, 4, 9, 7), (1300, 4, 70, 100),
                                             (2049, 8, 33, 30), (700, 3, 200, 250)])
def test_random_rigs_match_the_written_out_sum(v, k, f, joints):
    index, weight, points, mats = random_rig(v, k, f, joints, seed=v)
    out = np.full((f, v, 3), np.nan, np.float32)
    BlockedOperator(index, weight, joints, points).skin(mats, out)
    np.testing.assert_allclose(out, written_out(index, weight, points, mats), atol=TOL, rtol=0)


def test_blocks_of_frames_and_vertices_cover_the_output_exactly(monkeypatch):
    """Small blocks (3 vertex slices, 4 frame blocks, short last ones) write every value once."""
    monkeypatch.setattr(skin_csr32, "ROWS", 40)
    monkeypatch.setattr(skin_csr32, "TABLE_BYTES", 5 * 8 * 48)  # 8 frames of 5 joints
    index, weight, points, mats = random_rig(101, 2, 29, 5, seed=3, scale=True)
    weight = weight * 1.7  # used as given, not normalised
    assert skin_csr32.frames_per_block(29, 5) == 8
    out = np.full((29, 101, 3), np.nan, np.float32)
    BlockedOperator(index, weight, 5, points).skin(mats, out)
    np.testing.assert_allclose(out, written_out(index, weight, points, mats), atol=TOL, rtol=0)


@pytest.fixture
def float32_meshes(monkeypatch):
    """Every mesh on the float32 numpy path, however small."""
    monkeypatch.setattr(skin_csr32, "FLOAT32_VERTICES", 0)


def test_small_meshes_keep_the_exact_float64_sums():
    index, weight, points, mats = random_rig(300, 4, 12, 10, seed=5)
    assert 300 < skin_csr32.FLOAT32_VERTICES
    skinner = LinearSkinner(index, weight, points, 10, dtype=None, fast=False)
    for frames in (mats, mats[:1]):  # a bake's call and a pose's
        out = skinner.skin(frames)
        assert out.dtype == np.float64
        np.testing.assert_allclose(out, written_out(index, weight, points, frames), atol=1e-9)


def test_the_skinner_takes_it_for_calls_of_computed_dtype(float32_meshes):
    index, weight, points, mats = random_rig(300, 4, 12, 10, seed=5)
    expected = written_out(index, weight, points, mats)
    computed = LinearSkinner(index, weight, points, 10, dtype=None, fast=False).skin(mats)
    f32 = LinearSkinner(index, weight, points, 10, dtype=np.float32, fast=False).skin(mats)
    f64 = LinearSkinner(index, weight, points, 10, fast=False).skin(mats)
    assert computed.dtype == f32.dtype == np.float32 and f64.dtype == np.float64
    assert computed.flags.c_contiguous
    np.testing.assert_allclose(computed, expected, atol=TOL, rtol=0)
    np.testing.assert_array_equal(computed, f32)
    np.testing.assert_allclose(f64, expected, atol=1e-9, rtol=0)  # the float64 reference


@pytest.mark.parametrize("v, k, f, joints, constant", [(1, 1, 1, 1, False), (300, 4, 70, 100, False),
                                                       (257, 8, 9, 20, True), (129, 3, 41, 5, False)])
def test_per_frame_points_match_the_written_out_sum(v, k, f, joints, constant):
    index, weight, points, mats = random_rig(v, k, f, joints, seed=v + 1, scale=True)
    moving = points + np.random.default_rng(v).normal(0.0, 3.0, (f, v, 3))
    if constant:  # one set of matrices for every frame
        mats = mats[:1]
    expected = np.stack([written_out(index, weight, moving[i], mats[min(i, len(mats) - 1)][None])[0]
                         for i in range(f)])
    out = np.full((f, v, 3), np.nan, np.float32)
    BlockedWeights(index, weight, joints).skin(mats, moving, out)
    np.testing.assert_allclose(out, expected, atol=TOL, rtol=0)


def test_the_skinner_takes_it_for_per_frame_calls(float32_meshes):
    index, weight, points, mats = random_rig(200, 4, 10, 10, seed=8)
    moving = (points + np.random.default_rng(8).normal(0.0, 3.0, (10, 200, 3))).astype(np.float32)
    expected = np.stack([written_out(index, weight, moving[i].astype(float), mats[i:i + 1])[0]
                         for i in range(10)])
    computed = LinearSkinner(index, weight, None, 10, dtype=None, fast=False).skin(mats, moving)
    f64 = LinearSkinner(index, weight, None, 10, fast=False).skin(mats, moving)
    assert computed.dtype == np.float32 and f64.dtype == np.float64
    np.testing.assert_allclose(computed, expected, atol=TOL, rtol=0)
    np.testing.assert_allclose(f64, expected, atol=1e-9, rtol=0)


def test_a_bake_on_the_numpy_path_does_not_depend_on_its_chunks(float32_meshes):
    """Frames skinned in one call or in calls of 1 and 5 frames (a pose is a call of one
    frame), repeated influences (summed by the sparse matrix) included, fixed and per-frame
    points: the same bits, so a bake's chunk sizes never show in its bytes."""
    index, weight, points, mats = random_rig(400, 4, 11, 30, seed=4)
    index[::5, 1] = index[::5, 0]
    weight[::5, 1] = 0.3
    moving = points + np.random.default_rng(4).normal(0.0, 3.0, (11, 400, 3))
    skinner = LinearSkinner(index, weight, points, 30, dtype=None, fast=False)
    whole, whole_moving = skinner.skin(mats), skinner.skin(mats, moving, per_frame=True)
    assert whole.dtype == whole_moving.dtype == np.float32
    spans = ((0, 1), (1, 6), (6, 11))
    np.testing.assert_array_equal(np.concatenate([skinner.skin(mats[a:b]) for a, b in spans]),
                                  whole)
    np.testing.assert_array_equal(np.concatenate([skinner.skin(mats[a:b], moving[a:b],
                                                               per_frame=True)
                                                  for a, b in spans]), whole_moving)
    np.testing.assert_allclose(whole, written_out(index, weight, points, mats), atol=TOL)


def test_a_wrong_output_buffer_is_refused():
    index, weight, points, mats = random_rig(10, 2, 3, 4)
    op, weights = BlockedOperator(index, weight, 4, points), BlockedWeights(index, weight, 4)
    for bad in (np.empty((3, 10, 3)), np.empty((2, 10, 3), np.float32),
                np.empty((3, 3, 10), np.float32).transpose(0, 2, 1)):
        with pytest.raises(ValueError, match="C-contiguous"):
            op.skin(mats, bad)
        with pytest.raises(ValueError, match="C-contiguous"):
            weights.skin(mats, np.zeros((3, 10, 3)), bad)


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_every_shipped_spec_matches_the_float64_reference(path, monkeypatch):
    """The numpy path with every mesh through the blocked float32 path (FLOAT32_VERTICES 0)
    against the same evaluation on the float64 reference (every shipped mesh is below
    FLOAT32_VERTICES)."""
    program = load(path)
    first, last = program.frame_range
    frames = np.linspace(first, last, 7)
    assert all(m.vertex_count < skin_csr32.FLOAT32_VERTICES for m in program.meshes)
    reference = program.evaluate(frames, fast=False).meshes
    monkeypatch.setattr(skin_csr32, "FLOAT32_VERTICES", 0)
    program = load(path)  # fresh runtime state (simulation caches, skinners)
    blocked = program.evaluate(frames, fast=False).meshes
    for name, ref in reference.items():
        scale = max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(blocked[name], ref, atol=2e-6 * scale, rtol=0,
                                   err_msg=f"{path.stem}: {name}")


def test_a_skin_after_deformers_takes_its_points_per_frame(float32_meshes):
    """The creature's torso and arms are skinned after blend shapes: their skin ops read
    per-frame points (SkinClusterOp.moving_points), the others a mesh's fixed rest points;
    one-frame sub-chunks give the bits of one pass."""
    program = load(Path(__file__).resolve().parent.parent / "specs" / "creature.yaml")
    moving = {op.label.split()[1]: op.moving_points for op in program.ops
              if op.OPCODE == "skinCluster"}
    assert {n for n, m in moving.items() if m} == {"torso_skinCluster", "arm_skin_L_skinCluster",
                                                   "arm_skin_R_skinCluster"}
    frames = np.arange(program.frame_range[0], program.frame_range[0] + 5, dtype=float)
    whole = program.evaluate(frames, fast=False).meshes
    pieces = [m for _, _, m in program.evaluate_chunks(frames, mesh_chunk=1, fast=False)]
    for name in ("torso", "arm_skin_L"):
        np.testing.assert_array_equal(np.concatenate([p[name] for p in pieces]), whole[name])
