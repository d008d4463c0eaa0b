"""rigc.kernels.ik_jit (compiled two-bone rotate-plane IK) and rigc.kernels.curve_jit
against their numpy references, on random inputs, and every shipped spec's world
matrices evaluated on the compiled path against the numpy path."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigc.api import load
from rigc.kernels.channels import world_rotation_to_rotate_matrix
from rigc.kernels.curve import curve_from_arrays
from rigc.kernels.curve_bank import CurveBank
from rigc.kernels.ik import solve_rotate_plane
from rigc.kernels.rotation import ROTATE_ORDERS, euler_to_matrix, matrix_to_euler
from tools import require_module

numba = require_module("numba", "compile the IK kernels")

from rigc.kernels import ik_jit  # noqa: E402  (needs numba)

ROOT = Path(__file__).resolve().parent.parent
F = 400


def _chains(rng, frames: int):
    """Random three-joint FK chains (positions and world rotations consistent with bone
    offsets along each joint's rotated x axis, bones 0.5-3 long)."""
    Rw = Rotation.random(frames * 3, random_state=rng.integers(1 << 30)).as_matrix()
    Rw = Rw.reshape(frames, 3, 3, 3)
    P = np.zeros((frames, 3, 3))
    P[:, 0] = rng.uniform(-5, 5, (frames, 3))
    for j in (1, 2):
        bone = rng.uniform(0.5, 3.0, (frames, 1)) * Rw[:, j - 1, :, 0]
        bend = 0.3 * rng.normal(size=(frames, 3)) if j == 1 else 0.0
        P[:, j] = P[:, j - 1] + bone + bend
    return P, Rw


def _targets(rng, P):
    """Targets within reach, beyond it, at the start and exactly behind the FK chain."""
    reach = np.linalg.norm(np.diff(P, axis=1), axis=-1).sum(axis=-1)[:, None]
    direction = rng.normal(size=(len(P), 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    target = P[:, 0] + direction * reach * rng.uniform(0.05, 1.6, (len(P), 1))
    target[::37] = P[::37, 0]  # at the start
    behind = P[:, 0] - (P[:, 2] - P[:, 0])
    target[5::41] = behind[5::41]
    return target


@pytest.mark.parametrize("with_pole", [True, False])
@pytest.mark.parametrize("constant_chain", [True, False])
def test_two_bone_solve_matches_the_numpy_solver(with_pole, constant_chain):
    rng = np.random.default_rng(2 * with_pole + constant_chain)
    P, Rw = _chains(rng, 1 if constant_chain else F)
    start = np.broadcast_to(P, (F, 3, 3))[:, 0]
    target = _targets(rng, np.broadcast_to(P, (F, 3, 3)))
    pole = rng.uniform(-8, 8, (F, 3)) if with_pole else None
    if with_pole:  # some on the start -> target line: the FK plane's fallback
        pole[3::29] = start[3::29] + 2.0 * (target[3::29] - start[3::29])
    twist = rng.uniform(-4, 4, F)
    soft = np.where(rng.random(F) < 0.5, 0.0, rng.uniform(0, 2, F))
    stretch = rng.random(F) < 0.5
    ref = [solve_rotate_plane(P, Rw, target, pole, twist, stretch=flag, soft=soft)
           for flag in (False, True)]
    want_R = np.where(stretch[:, None, None, None], ref[1][0], ref[0][0])
    want_P = np.where(stretch[:, None, None], ref[1][1], ref[0][1])
    got_R, got_P = ik_jit.rotate_plane(P, Rw, target, pole, twist, stretch, soft)
    size = 1.0 + np.abs(want_P).max()
    np.testing.assert_allclose(got_P, want_P, rtol=0, atol=1e-9 * size)
    np.testing.assert_allclose(got_R, want_R, rtol=0, atol=1e-9)


@pytest.mark.parametrize("order", ROTATE_ORDERS)
def test_rotate_channels_match_the_reference_decomposition(order):
    """JO^T · P^T · W · RA^T decomposed nearest the hint, gimbal lock included."""
    rng = np.random.default_rng(ROTATE_ORDERS.index(order))
    world = Rotation.random(F, random_state=1).as_matrix()
    parent = Rotation.random(F, random_state=2).as_matrix()
    jo = np.array([[12.0, -40.0, 95.0]])  # constant
    ra = rng.uniform(-30, 30, (F, 3))
    ra[::3] = 0.0  # some frames without a rotate axis
    hint = rng.uniform(-500, 500, (F, 3))
    locked = np.radians(rng.uniform(-180, 180, (F, 3)))
    locked[:, "xyz".index(order[1])] = np.pi / 2 * np.sign(rng.normal(size=F))
    world[::7] = (parent @ euler_to_matrix(np.radians(jo), "xyz") @ euler_to_matrix(
        locked, order) @ np.swapaxes(euler_to_matrix(np.radians(ra), "xyz"), -1, -2))[::7]
    want_R = world_rotation_to_rotate_matrix(np.swapaxes(parent, -1, -2) @ world, None, jo, ra)
    want = np.degrees(matrix_to_euler(want_R, order, hint=np.radians(hint)))
    R, got = ik_jit.joint_rotation(world[:, None], 0, parent, jo, ra, hint,
                                   tuple("xyz".index(c) for c in order))
    chain = np.stack([parent, world], axis=1)  # the parent as the chain's joint 0
    np.testing.assert_array_equal(ik_jit.joint_rotation(chain, 1, None, jo, ra, hint, (
        tuple("xyz".index(c) for c in order)))[1], got)
    np.testing.assert_allclose(R, want_R, rtol=0, atol=1e-12)
    # away from gimbal lock the channels are the reference's; at the lock, where the
    # split of the free angle is ill-conditioned, they rebuild the same rotation
    free = np.ones(F, bool)
    free[::7] = False
    np.testing.assert_allclose(got[free], want[free], rtol=0, atol=1e-9 * 500)
    np.testing.assert_allclose(euler_to_matrix(np.radians(got), order), want_R, atol=1e-7)


def test_compiled_curve_bank_is_the_reference_bit_for_bit():
    rng = np.random.default_rng(5)
    curves = []
    for c in range(40):
        keys = 1 + c % 5  # one key (a constant) to five
        times = np.sort(rng.choice(np.arange(-20, 60), keys, replace=False)).astype(float)
        curves.append(curve_from_arrays({
            "times": times, "values": rng.uniform(-9, 9, keys),
            "in_slopes": rng.uniform(-2, 2, keys), "out_slopes": rng.uniform(-2, 2, keys),
            "step": rng.random(keys) < 0.2, "pre_infinity": ["constant", "linear", "cycle",
                                                             "cycleOffset", "oscillate"][c % 5],
            "post_infinity": ["linear", "oscillate", "constant", "cycle", "cycleOffset"][c % 5]}))
    bank = CurveBank(curves)
    frames = np.concatenate([np.linspace(-80, 140, 997), np.arange(-20.0, 60.0)])
    assert np.array_equal(bank.evaluate(frames, compiled=True), bank.evaluate(frames))


@pytest.mark.parametrize("spec", sorted(p.name for p in (ROOT / "specs").glob("*.yaml")))
def test_every_shipped_spec_poses_alike_on_both_paths(spec):
    """World matrices of every transform node, 64 frames across the spec's range (a bake's
    compiled path against the numpy path): ≤ 1e-9 × size."""
    program = load(ROOT / "specs" / spec)
    frames = np.linspace(*program.frame_range, 64)
    reference = program.evaluate(frames, meshes=False, fast=False).matrices
    compiled = program.evaluate(frames, meshes=False, fast=True).matrices
    assert reference.keys() == compiled.keys() and reference
    for name, want in reference.items():
        size = 1.0 + np.abs(want).max()
        np.testing.assert_allclose(compiled[name], want, rtol=0, atol=1e-9 * size,
                                   err_msg=name)


def test_compiled_zero_length_bone_names_its_handle(tmp_path):
    """The compiled solve checks bone lengths as the reference does: the error names the
    handle and its joints, fused or alone."""
    from rigc.errors import EvalError

    lines = ["rigc: 1", "name: zero", 'frames: "1:40"', "joints:"]
    ik, anim = ["ik:"], ["animation:", "  knee1.translateX: {keys: [[1, 4], [40, 0]]}"]
    for i in range(3):
        lines += [f"  - {{name: hip{i}, translate: [{3 * i}, 9, 0]}}",
                  f"  - {{name: knee{i}, parent: hip{i}, translate: [4, 0, 0], "
                  "jointOrient: [0, 0, 10]}",
                  f"  - {{name: ankle{i}, parent: knee{i}, translate: [4, 0, 0]}}"]
        ik.append(f"  - {{type: rotatePlane, name: ik{i}, startJoint: hip{i}, "
                  f"endJoint: ankle{i}, translate: [{3 * i + 5}, 6, 0]}}")
    (tmp_path / "zero.yaml").write_text("\n".join(lines + ik + anim) + "\n")
    program = load(tmp_path / "zero.yaml")
    assert any(op.OPCODE == "ikRotatePlaneBatch" for op in program.ops)
    with pytest.raises(EvalError, match="ik1.*zero-length bone hip1 -> knee1"):
        program.evaluate(np.array([1.0, 40.0]), meshes=False, fast=True)
