"""Which evaluation path a bake takes: a cost model of both, end to end, start-up included.

A bake runs on the numpy path (rigc.kernels.skin_csr32, skin, skin_dq, blendshape) or on
the compiled kernels (skin_fast, skin_dq_fast, blendshape_fast). The compiled kernels are
faster per frame but cost a start-up once per process: importing numba and loading the
cached kernels. The numpy path's own start-up is loading scipy's sparse kernel
(rigc.kernels.csr: 0.2 ms, without importing scipy.sparse). This module
estimates the seconds of each path for a whole bake,

    seconds = start-up + frames × Σ_kind work_kind × seconds per unit of work,

from the work the program's ops do per frame, which each op kind states (Op.kernel_work):
vertices skinned linearly, on the numpy path in float32 for meshes of at least
skin_csr32.FLOAT32_VERTICES, else in float64; vertices skinned by dual quaternions;
blend-shape deltas; jiggled vertices × substeps (compiled: rigc.kernels.flesh_jit); members
of transform batches (rigc.kernels.xform_jit); two-bone rotate-plane IK solves
(rigc.kernels.ik_jit). It picks the cheaper (rigc.io.bake.kernel_choice takes it; `--kernels`
and RIGC_FAST override). Everything else a frame costs (the rig's other ops, the write) is
the same on both paths and cancels.

The constants are wall seconds measured on the reference machine (2 cores, AMD EPYC,
benchmarks/bench_skin.py, bench_bake.py and bench_startup.py, December 2026;
docs/internals/benchmarks.md): they only have to be right about which side of the
break-even a bake falls. The start-up, linear-skinning and blend-shape constants were
measured again on December 24th, on the VM of the benchmarks page's fourth pass, after
cached kernels stopped loading numba's registries (rigc.kernels.numba_start) and blend
shapes became one sparse product (rigc.kernels.blendshape.ShapeSums); the others are the
third pass's (a slower VM: they overstate the numpy path's cost there, so those kinds go
compiled a little early). For the issue-22 rig (50k vertices, 4 influences,
linear) the break-even is ≈ 67 M vertex-frames, ≈ 1,330 frames: a shorter bake is faster
on the numpy path, even counting the write (measured there: 2,000 frames 1.27-1.31 s numpy,
1.21-1.23 s compiled).
The choice depends on the program and the frame count only (not on what this process
has imported already), so every farm job of a bake makes the same one.
"""

from __future__ import annotations

from dataclasses import dataclass

# start-up, seconds per process
# (`rigc bake` of 40 frames of the issue-22 rig, compiled against numpy: 0.54-0.56 against
# 0.35 s, best of 3, December 24th)
NUMBA_STARTUP_S = 0.20  # `import numba` (≈ 0.2 there) + its runtime and a bake's cached
# kernels (≈ 0.01-0.03 each), which load without numba's registries (rigc.kernels.numba_start)
NUMPY_STARTUP_S = 0.0002  # loading scipy's sparse kernel alone (rigc.kernels.csr; importing
# scipy.sparse for it, as before, cost 0.20 s)

# seconds per unit of work per frame, on 2 cores
NUMPY_LINEAR_S = 6e-9  # per vertex of a mesh on the float32 numpy path (skin_csr32, 4
# influences): in a bake its two threads compete with the writer's, so `rigc bake` of the
# issue-22 rig costs 0.14 ms/frame more than compiled (2,000 - 40 frames, December 24th)
NUMPY_LINEAR_F64_S = 18e-9  # per vertex of a smaller mesh (float64 reference + layout copy:
# 17-18 ns against 2.2-2.5 compiled, 3,000-8,000 vertices, the kernels alone)
COMPILED_LINEAR_S = 3e-9
NUMPY_DQ_S = 1.4e-6  # per vertex (skin_dq's float64 reference: SVDs, per-vertex temporaries)
COMPILED_DQ_S = 1e-8
NUMPY_SHAPE_S = 2.5e-9  # per blend-shape delta and frame (blendshape.ShapeSums, one sparse
# product; bench_shapes: 50 targets + 20 correctives, 350k deltas, 1,160 frames/s, December 24th)
COMPILED_SHAPE_S = 1.2e-9  # blendshape_fast, two threads, the same run (2,410 frames/s)
NUMPY_JIGGLE_S = 1.7e-7  # per jiggled vertex and substep (rigc.kernels.flesh, 59 frames/s;
COMPILED_JIGGLE_S = 6e-8  # flesh_jit on one thread: 2.5x less CPU, bench_flesh 50k, 2026-12-23)

# the rig's batched ops (benchmarks/bench_ik_rig.py, 100 legs x 10,000 frames, 2026-12-23):
NUMPY_TRANSFORM_S = 4.5e-7  # per member of a TransformBatchOp and frame (rigc.kernels.xform)
COMPILED_TRANSFORM_S = 1.4e-7  # rigc.kernels.xform_jit (output memory included)
NUMPY_IK_S = 1.5e-6  # per rotate-plane solve (member of a RotatePlaneBatchOp) and frame
COMPILED_IK_S = 6e-7  # rigc.kernels.ik_jit (with the chain read and the channels written)


@dataclass(frozen=True)
class Work:
    """What one frame of a program asks of the kernels that have a compiled path."""

    linear: int = 0  # vertices skinned linearly (and weight-blended skins' linear pass)
    linear_float64: int = 0  # the same, of meshes below skin_csr32.FLOAT32_VERTICES
    dual_quaternion: int = 0  # vertices skinned by dual quaternions
    shape_deltas: int = 0  # blend-shape deltas (vertex offsets of all targets)
    jiggle: int = 0  # jiggled vertices × substeps (simulated once per frame)
    transforms: int = 0  # world matrices of batched transforms (TransformBatchOp members)
    ik_solves: int = 0  # two-bone rotate-plane solves (RotatePlaneBatchOp members)

    def __bool__(self) -> bool:
        return bool(self.linear or self.linear_float64 or self.dual_quaternion
                    or self.shape_deltas or self.jiggle or self.transforms or self.ik_solves)


@dataclass(frozen=True)
class PathCosts:
    """Estimated wall seconds of a whole bake on each path."""

    numpy: float
    compiled: float

    @property
    def compiled_is_faster(self) -> bool:
        return self.compiled <= self.numpy


def program_work(program) -> Work:
    """Work per frame of `program`: the sum of its ops' own answers (Op.kernel_work)."""
    totals: dict[str, int] = {}
    for op in program.ops:
        for kind, amount in op.kernel_work().items():
            totals[kind] = totals.get(kind, 0) + amount
    return Work(**totals)


def path_costs(work: Work, frames: int, startup_difference: float | None = None) -> PathCosts:
    """Both paths' seconds for `frames` frames of `work`. `startup_difference` (seconds,
    compiled minus numpy) replaces the measured one (tests of the choice only)."""
    numpy = frames * (work.linear * NUMPY_LINEAR_S + work.linear_float64 * NUMPY_LINEAR_F64_S
                      + work.dual_quaternion * NUMPY_DQ_S + work.shape_deltas * NUMPY_SHAPE_S
                      + work.jiggle * NUMPY_JIGGLE_S + work.transforms * NUMPY_TRANSFORM_S
                      + work.ik_solves * NUMPY_IK_S)
    compiled = frames * ((work.linear + work.linear_float64) * COMPILED_LINEAR_S
                         + work.dual_quaternion * COMPILED_DQ_S
                         + work.shape_deltas * COMPILED_SHAPE_S
                         + work.jiggle * COMPILED_JIGGLE_S
                         + work.transforms * COMPILED_TRANSFORM_S
                         + work.ik_solves * COMPILED_IK_S)
    if startup_difference is None:
        return PathCosts(NUMPY_STARTUP_S + numpy, NUMBA_STARTUP_S + compiled)
    return PathCosts(numpy, startup_difference + compiled)


def linear_break_even(vertex_frames: int) -> float:
    """The start-up difference that puts the break-even of a small (float64) mesh's linear
    skinning at `vertex_frames` (what the tests-only RIGC_BAKE_COMPILED_WORK sets)."""
    return vertex_frames * (NUMPY_LINEAR_F64_S - COMPILED_LINEAR_S)


def compiled_is_faster(program, frames: int, startup_difference: float | None = None) -> bool:
    """Whether a bake of `frames` frames of `program` is faster on the compiled kernels
    (False when nothing in it has a compiled kernel)."""
    work = program_work(program)
    return bool(work) and path_costs(work, frames, startup_difference).compiled_is_faster
