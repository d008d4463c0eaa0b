"""rigc.kernels.skin_fast (compiled LBS) against closed forms and a written-out Σ w·M·p.

Tolerance: the fast path computes in float32; for points within ±100 and
translations within ±50 it stays within TOL = 1e-4 of float64 (measured
≈ 3e-5 at most), which is what these tests assert.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigc.kernels import skin, skin_fast
from rigc.kernels.skin_fast import LinearSkinner
from tools import require_module

numba = require_module("numba", "compile the fast linear skinning kernel")

TOL = 1e-4
J = 12


def affine(rotation, translation):
    m = np.zeros(rotation.shape[:-2] + (4, 4))
    m[..., :3, :3], m[..., :3, 3], m[..., 3, 3] = rotation, translation, 1.0
    return m


def random_rig(v, k, f, joints=J, seed=0, scale=False):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-100, 100, (v, 3))
    index = np.argsort(rng.random((v, joints)), axis=1)[:, :k]
    weight = rng.uniform(0.05, 1.0, (v, k))
    weight /= weight.sum(axis=1, keepdims=True)
    rot = Rotation.random(f * joints, random_state=seed).as_matrix().reshape(f, joints, 3, 3)
    if scale:
        rot = rot * rng.uniform(0.5, 2.0, (f, joints, 1, 3))
    return index, weight, points, affine(rot, rng.uniform(-50, 50, (f, joints, 3)))


def written_out(index, weight, points, mats):
    """Σ_k w_k · M_{j_k} · [p, 1], one einsum per influence slot, in float64."""
    hom = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    out = 0.0
    for k in range(index.shape[1]):
        moved = np.einsum("fvab,vb->fva", mats[:, index[:, k], :3], hom)
        out = out + weight[None, :, k, None] * moved
    return out


def test_single_influence_is_the_rigid_transform():
    points = np.array([[1.0, 2.0, 3.0], [-40.0, 5.0, 60.0], [0.0, 0.0, 0.0]])
    rot = Rotation.from_euler("xyz", [[10, 20, 30], [-50, 0, 90]], degrees=True).as_matrix()
    mats = affine(rot, np.array([[1.0, -2.0, 3.0], [0.0, 10.0, 0.0]]))[:, None]  # (2, 1, 4, 4)
    out = LinearSkinner(np.zeros((3, 1), int), np.ones((3, 1)), points, 1, fast=True).skin(mats)
    expected = np.einsum("fab,vb->fva", rot, points) + mats[:, 0, None, :3, 3]
    assert out.shape == (2, 3, 3) and out.flags.c_contiguous and out.dtype == np.float64
    np.testing.assert_allclose(out, expected, atol=TOL)


@pytest.mark.parametrize("theta", [10.0, 90.0, 135.0])
def test_half_half_between_opposite_rolls_shrinks_by_cos(theta):
    """R(+θ)p/2 + R(−θ)p/2 about X = (x, r cos θ, 0) for p = (x, r, 0)."""
    points = np.array([[3.0, 1.0, 0.0], [-7.0, 20.0, 0.0]])
    rot = Rotation.from_rotvec([[np.radians(theta), 0, 0], [-np.radians(theta), 0, 0]]).as_matrix()
    mats = affine(rot, np.zeros((2, 3)))[None]
    out = LinearSkinner([[0, 1], [1, 0]], np.full((2, 2), 0.5), points, 2, fast=True).skin(mats)[0]
    np.testing.assert_allclose(out[:, 0], points[:, 0], atol=TOL)
    np.testing.assert_allclose(out[:, 1], points[:, 1] * np.cos(np.radians(theta)), atol=TOL)
    np.testing.assert_allclose(out[:, 2], 0.0, atol=TOL)


@pytest.mark.parametrize("v, k, f, joints", [(3000, 4, 100, J), (700, 1, 13, J), (513, 8, 9, J),
                                              (40, 3, 1, J), (600, 4, 70, 300)])
def test_random_rigs_match_the_written_out_sum(v, k, f, joints):
    """Vertex ranges split across threads, ragged blocks, F = 1; 300 joints: 5 frame blocks."""
    index, weight, points, mats = random_rig(v, k, f, joints, seed=v + k)
    assert skin_fast.frames_per_block(f, joints * 12) < f or joints == J
    expected = written_out(index, weight, points, mats)
    out = LinearSkinner(index, weight, points, joints, fast=True).skin(mats)
    np.testing.assert_allclose(out, expected, atol=TOL)
    operator = skin.lbs_operator(index, weight, joints, points)
    np.testing.assert_allclose(skin.skin_static(operator, mats), expected,
                               atol=1e-9)  # the reference agrees with the same sum


def test_scaled_matrices_and_unnormalised_weights_are_used_as_given():
    index, weight, points, mats = random_rig(600, 4, 20, seed=3, scale=True)
    weight = weight * np.linspace(0.0, 2.0, 600)[:, None]  # includes an all-zero vertex
    out = LinearSkinner(index, weight, points, J, fast=True).skin(mats)
    np.testing.assert_allclose(out, written_out(index, weight, points, mats), atol=2 * TOL)
    np.testing.assert_allclose(out[:, 0], 0.0, atol=TOL)  # weight 0: the origin, as the reference


def test_float32_output_and_reused_buffer():
    index, weight, points, mats = random_rig(800, 4, 30, seed=5)
    expected = written_out(index, weight, points, mats)
    skinner = LinearSkinner(index, weight, points, J, dtype=np.float32, fast=True)
    buf = np.full((30, 800, 3), np.nan, np.float32)
    assert skinner.skin(mats, out=buf) is buf
    np.testing.assert_allclose(buf, expected, atol=TOL)
    with pytest.raises(ValueError):
        skinner.skin(mats, out=np.empty((30, 800, 3)))  # wrong dtype


def test_constant_matrices_with_leading_axis_one():
    index, weight, points, mats = random_rig(300, 4, 1, seed=7)
    out = LinearSkinner(index, weight, points, J, fast=True).skin(mats)
    assert out.shape == (1, 300, 3)
    np.testing.assert_allclose(out, written_out(index, weight, points, mats), atol=TOL)


def test_per_frame_points_match_the_written_out_sum():
    index, weight, points, mats = random_rig(900, 4, 20, seed=9)
    moving = points + np.random.default_rng(9).normal(0.0, 5.0, (20, 900, 3))
    skinner = LinearSkinner(index, weight, None, J, fast=True)
    expected = np.stack([written_out(index, weight, moving[f], mats[f:f + 1])[0]
                         for f in range(20)])
    np.testing.assert_allclose(skinner.skin(mats, moving), expected, atol=TOL)
    constant = np.stack([written_out(index, weight, moving[f], mats[:1])[0] for f in range(20)])
    np.testing.assert_allclose(skinner.skin(mats[:1], moving), constant, atol=TOL)


def test_points_passed_per_call_replace_the_cached_tables():
    index, weight, points, mats = random_rig(400, 4, 10, seed=11)
    skinner = LinearSkinner(index, weight, points, J, fast=True)
    skinner.skin(mats)
    other = points[::-1].copy()
    np.testing.assert_allclose(skinner.skin(mats, other[None]),
                               written_out(index, weight, other, mats), atol=TOL)


def test_reference_path_is_used_for_small_calls_and_agrees():
    index, weight, points, mats = random_rig(200, 4, 3, seed=13)
    assert not skin_fast.use_fast(200, 3)
    assert not skin_fast.use_fast(50_000, 55)  # one bake chunk does not pay for numba's start
    assert not skin_fast.use_fast(10_000_000, 1)  # nor does a single-frame pose
    assert skin_fast.use_fast(50_000, 1000)
    out = LinearSkinner(index, weight, points, J).skin(mats)
    assert out.flags.c_contiguous
    np.testing.assert_allclose(out, written_out(index, weight, points, mats), atol=1e-9)


def test_an_explicit_choice_wins_over_the_call_size():
    assert skin_fast.use_fast(10, 1, fast=True) and not skin_fast.use_fast(50_000, 1000, False)
    # an evaluation's option: True only where numba can run, None still decides by size
    assert skin_fast.evaluation_choice(True) is skin_fast.numba_available()
    assert skin_fast.evaluation_choice(False) is False
    assert skin_fast.evaluation_choice(None) is None


def test_rigc_fast_is_read_by_the_cli_only(monkeypatch):
    from rigc import cli

    for value, expected in (("1", True), ("yes", True), ("0", False), ("off", False),
                            (" FALSE ", False), ("", None)):
        monkeypatch.setenv("RIGC_FAST", value)
        assert cli._fast_option() is expected
    monkeypatch.delenv("RIGC_FAST")
    assert cli._fast_option() is None


def test_small_calls_do_not_import_numba():
    code = ("import sys, numpy as np; from rigc.kernels.skin_fast import LinearSkinner;"
            "s = LinearSkinner(np.zeros((5, 1), int), np.ones((5, 1)), np.ones((5, 3)), 1);"
            "s.skin(np.eye(4)[None, None]); print('numba' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != "RIGC_FAST"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env)
    assert res.stdout.strip() == "False"


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        LinearSkinner([[0, 5]], [[0.5, 0.5]], [[0.0, 0.0, 0.0]], 3)  # joint 5 of 3
    skinner = LinearSkinner([[0]], [[1.0]], [[0.0, 0.0, 0.0]], 1)
    with pytest.raises(ValueError):
        skinner.skin(np.zeros((2, 2, 4, 4)))  # two joints, one expected


def test_dtype_none_gives_what_each_path_computes_in():
    index, weight, points, mats = random_rig(300, 4, 10, seed=17)
    expected = written_out(index, weight, points, mats)
    fast = LinearSkinner(index, weight, points, J, dtype=None, fast=True).skin(mats)
    ref = LinearSkinner(index, weight, points, J, dtype=None, fast=False).skin(mats)
    assert fast.dtype == np.float32 and ref.dtype == np.float64
    np.testing.assert_allclose(fast, expected, atol=TOL)
    np.testing.assert_allclose(ref, expected, atol=1e-9)


def test_the_reference_paths_sum_repeated_influences():
    index, weight, points, mats = random_rig(700, 4, 6, seed=19)
    moving = points + np.random.default_rng(19).normal(0.0, 3.0, (6, 700, 3))
    index[::5, 1] = index[::5, 0]  # repeated influences: the sparse matrix sums them
    weight[::5, 1] = 0.0
    weight[::7, 2], index[::7, 2] = 0.4, index[::7, 0]
    skinner = LinearSkinner(index, weight, points, J, fast=False)
    np.testing.assert_allclose(skinner.skin(mats), written_out(index, weight, points, mats),
                               atol=1e-9)
    np.testing.assert_allclose(skinner.skin(mats, moving), np.stack(
        [written_out(index, weight, moving[f], mats[f:f + 1])[0] for f in range(6)]), atol=1e-9)


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("float32_numpy", [False, True])
def test_one_frame_of_per_frame_points_is_that_frame_of_a_longer_call(fast, float32_numpy,
                                                                     monkeypatch):
    """A deformer's output in a one-frame call (a pose, a bake's last sub-chunk) is (1, V, 3),
    like fixed points; per_frame keeps it on the per-frame formulation, so the frame has
    the bits it has in any other call (without it, 2e-5 apart on a 49k-vertex rig)."""
    from rigc.kernels import skin_csr32

    if float32_numpy:
        monkeypatch.setattr(skin_csr32, "FLOAT32_VERTICES", 0)
    index, weight, points, mats = random_rig(900, 4, 7, seed=29, scale=True)
    moving = points + np.random.default_rng(29).normal(0.0, 3.0, (7, 900, 3))
    skinner = LinearSkinner(index, weight, None, J, dtype=None, fast=fast)
    whole = skinner.skin(mats, moving, per_frame=True)
    for f in (0, 3, 6):
        np.testing.assert_array_equal(
            skinner.skin(mats[f:f + 1], moving[f:f + 1], per_frame=True), whole[f:f + 1])
    still = skinner.skin(mats, moving[:1], per_frame=True)  # the same points at every frame
    np.testing.assert_array_equal(still[2:3], skinner.skin(mats[2:3], moving[:1],
                                                           per_frame=True))
    np.testing.assert_allclose(whole, np.stack([written_out(index, weight, moving[f],
                                                            mats[f:f + 1])[0]
                                                for f in range(7)]), atol=TOL)


def test_skinning_never_imports_scipy_sparse():
    """A pose and a 60-frame call on the float32 numpy path (20,000 vertices): scipy's
    sparse product without scipy.sparse's import (rigc.kernels.csr)."""
    code = ("import sys, numpy as np; from rigc.kernels.skin_fast import LinearSkinner;"
            "v = 20_000; m = np.tile(np.eye(4), (60, 3, 1, 1)); m[:, 1, 0, 3] = 2.0;"
            "s = LinearSkinner(np.tile([0, 1], (v, 1)), np.full((v, 2), .5), np.ones((v, 3)),"
            " 3, dtype=None, fast=False); a = s.skin(m[:1]); b = s.skin(m);"
            "assert b.dtype == np.float32 and np.all(b[..., 0] == 2.0) and np.all(a == b[:1]);"
            "print('scipy.sparse' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


def test_float32_per_frame_points_are_read_as_they_are():
    index, weight, points, mats = random_rig(500, 4, 8, seed=23)
    moving = (points + np.random.default_rng(23).normal(0.0, 2.0, (8, 500, 3)))
    expected = np.stack([written_out(index, weight, moving[f], mats[f:f + 1])[0]
                         for f in range(8)])
    for fast in (True, False):
        out = LinearSkinner(index, weight, None, J, fast=fast).skin(mats,
                                                                    moving.astype(np.float32))
        np.testing.assert_allclose(out, expected, atol=TOL)
