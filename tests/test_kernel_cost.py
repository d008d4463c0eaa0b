"""rigc.io.kernel_cost: the bake's path is the cheaper one end to end, start-up included.

The choices are checked on constructed cases, never by timing: the break-even of each
kind of work is computed here by hand from the module's documented constants.
"""

import math
from pathlib import Path

import pytest

from rigc.api import load
from rigc.io import kernel_cost as kc
from rigc.io.kernel_cost import Work, path_costs

ROOT = Path(__file__).resolve().parent.parent


def break_even(per_frame_saving: float) -> int:
    """The first frame count at which the compiled path is no slower."""
    return math.ceil((kc.NUMBA_STARTUP_S - kc.NUMPY_STARTUP_S) / per_frame_saving)


def test_a_short_bake_of_the_issue_rig_takes_the_numpy_path_a_long_one_the_compiled():
    work = Work(linear=50_000)
    first = break_even(50_000 * (kc.NUMPY_LINEAR_S - kc.COMPILED_LINEAR_S))
    assert 1300 < first < 1400  # ≈ 1,330 frames: the docs' figure
    assert not path_costs(work, 440).compiled_is_faster
    assert not path_costs(work, first - 1).compiled_is_faster
    assert path_costs(work, first).compiled_is_faster
    assert path_costs(work, 100_000).compiled_is_faster


def test_start_up_counts_once_and_the_per_frame_costs_add_up():
    work = Work(linear=20_000, linear_float64=1_000, dual_quaternion=200, shape_deltas=3_000)
    costs = path_costs(work, 10)
    assert costs.numpy == pytest.approx(0.0002 + 10 * (20_000 * 6e-9 + 1_000 * 18e-9
                                                     + 200 * 1.4e-6 + 3_000 * 2.5e-9))
    assert costs.compiled == pytest.approx(0.20 + 10 * (21_000 * 3e-9 + 200 * 1e-8
                                                       + 3_000 * 1.2e-9))


def test_dual_quaternions_pay_for_the_start_up_sooner():
    first = break_even(2_000 * (kc.NUMPY_DQ_S - kc.COMPILED_DQ_S))
    assert first == 72  # 0.1998 s / (2,000 × 1.39 µs) = 71.9
    assert not path_costs(Work(dual_quaternion=2_000), first - 1).compiled_is_faster
    assert path_costs(Work(dual_quaternion=2_000), first).compiled_is_faster
    linear_first = break_even(2_000 * (kc.NUMPY_LINEAR_F64_S - kc.COMPILED_LINEAR_S))
    assert linear_first == 6_661  # 0.1998 s / (2,000 × 15 ns) = 6,660.0 (and a rounding)
    assert not path_costs(Work(linear_float64=2_000), first).compiled_is_faster


def test_no_work_with_a_compiled_kernel_is_never_compiled(tmp_path):
    assert not Work()
    text = (ROOT / "specs/arm_fk.yaml").read_text()
    (tmp_path / "bones.yaml").write_text(text[:text.index("meshes:")]
                                         + text[text.index("animation:"):text.index("tests:")])
    bones = load(tmp_path / "bones.yaml")
    assert kc.program_work(bones) == Work() and not bones.meshes
    assert kc.compiled_is_faster(bones, 10**9) is False


def test_program_work_counts_each_method(tmp_path):
    walk = load(ROOT / "specs/walk_cycle.yaml")
    vertices = sum(m.vertex_count for m in walk.meshes)
    batched = sum(len(op.outputs) for op in walk.ops if op.OPCODE == "transformBatch")
    assert batched == 6  # the legs' joints, fused per level
    assert kc.program_work(walk) == Work(linear_float64=vertices, transforms=batched)  # small
    text = (ROOT / "specs/walk_cycle.yaml").read_text().replace(
        "influences: [hip_L, knee_L, ankle_L]}",
        "influences: [hip_L, knee_L, ankle_L], method: dualQuaternion}")
    (tmp_path / "dq.yaml").write_text(text)
    dq = load(tmp_path / "dq.yaml")
    leg = dq.meshes[0].vertex_count
    assert dq.meshes[0].name == "leg_L"
    assert kc.program_work(dq) == Work(linear_float64=vertices - leg, dual_quaternion=leg,
                                       transforms=batched)
    # walk_cycle's 48 frames: the numpy path; the same 124 vertices over a million frames
    # (and the DQ leg sooner) pay for numba
    dq_first = break_even(leg * (kc.NUMPY_DQ_S - kc.COMPILED_DQ_S)
                          + (vertices - leg) * (kc.NUMPY_LINEAR_F64_S - kc.COMPILED_LINEAR_S)
                          + batched * (kc.NUMPY_TRANSFORM_S - kc.COMPILED_TRANSFORM_S))
    assert kc.compiled_is_faster(walk, 48) is False
    assert (kc.compiled_is_faster(dq, dq_first - 1), kc.compiled_is_faster(dq, dq_first)) \
        == (False, True)
    assert kc.compiled_is_faster(walk, 10**6) is True


def test_blend_shape_deltas_are_counted(tmp_path):
    shapes = load(ROOT / "specs/elbow_corrective.yaml")
    from rigc.ops.blend_shape import BlendShapeOp

    deltas = sum(len(op.index) for op in shapes.ops if isinstance(op, BlendShapeOp))
    assert deltas > 0 and kc.program_work(shapes).shape_deltas == deltas


def test_the_tests_only_break_even_is_exact():
    startup = kc.linear_break_even(100_000)
    assert not path_costs(Work(linear_float64=1_000), 99, startup).compiled_is_faster
    assert path_costs(Work(linear_float64=1_000), 100, startup).compiled_is_faster


def test_a_large_mesh_counts_on_the_float32_path(tmp_path, monkeypatch):
    from rigc.kernels import skin_csr32

    walk = load(ROOT / "specs/walk_cycle.yaml")
    vertices = sum(m.vertex_count for m in walk.meshes)
    monkeypatch.setattr(skin_csr32, "FLOAT32_VERTICES", 62)  # each leg's 62 vertices
    assert kc.program_work(walk) == Work(linear=vertices, transforms=6)


def test_jiggle_counts_its_vertices_and_substeps():
    belly = load(ROOT / "specs/belly_jiggle.yaml")
    op = next(op for op in belly.ops if op.OPCODE == "jiggle")
    assert kc.program_work(belly).jiggle == len(op.region) * op.substeps
    # 50k jiggled vertices at 2 substeps: the compiled kernel pays for numba from
    # 0.1998 s / (100,000 × 110 ns) = 18.2: 19 frames
    work = Work(jiggle=100_000)
    first = break_even(100_000 * (kc.NUMPY_JIGGLE_S - kc.COMPILED_JIGGLE_S))
    assert first == 19
    assert not path_costs(work, first - 1).compiled_is_faster
    assert path_costs(work, first).compiled_is_faster
