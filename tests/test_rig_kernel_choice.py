"""Which path the rig's batched ops take: a bake's cost model counts transform batches and
two-bone IK solves (Op.kernel_work), so a long IK-heavy bake picks the compiled kernels
and a short one the numpy path; an evaluation without a decision decides by each call's
size and small ones never import numba. Choices, not timings: the break-even is computed
here by hand from rigc.io.kernel_cost's documented constants."""

import math
import os
import subprocess
import sys
from pathlib import Path

from rigc.api import load
from rigc.io import kernel_cost as kc
from rigc.io.bake import kernel_choice
from rigc.io.kernel_cost import Work, path_costs
from rigc.kernels import skin_fast

ROOT = Path(__file__).resolve().parent.parent


def _legs(path: Path, count: int) -> Path:
    """`count` two-bone legs, each a rotate-plane handle with a pole locator, no meshes."""
    lines = ["rigc: 1", "name: legs", 'frames: "1:100"', "joints:"]
    ik, locs, anim = ["ik:"], ["transforms:"], ["animation:"]
    for i in range(count):
        x = 30.0 * i
        lines += [f"  - {{name: hip{i}, translate: [{x}, 95, 0], jointOrient: [0, 0, -90]}}",
                  f"  - {{name: knee{i}, parent: hip{i}, translate: [45, 0, 0], "
                  "jointOrient: [0, 0, 8]}",
                  f"  - {{name: ankle{i}, parent: knee{i}, translate: [42, 0, 0]}}"]
        locs.append(f"  - {{name: pole{i}, type: locator, translate: [{x}, 50, 40]}}")
        ik.append(f"  - {{type: rotatePlane, name: ik{i}, startJoint: hip{i}, "
                  f"endJoint: ankle{i}, poleVector: pole{i}}}")
        anim.append(f"  ik{i}.translateY: {{keys: [[1, 10], [50, 40], [100, 10]]}}")
    path.write_text("\n".join(lines + locs + ik + anim) + "\n")
    return path


def test_legs_state_their_transforms_and_solves(tmp_path):
    program = load(_legs(tmp_path / "legs.yaml", 6))
    batches = [op for op in program.ops if op.OPCODE == "transformBatch"]
    ik = [op for op in program.ops if op.OPCODE == "ikRotatePlaneBatch"]
    assert len(ik) == 1 and len(ik[0].members) == 6
    # handles and poles (12), then hips, knees, ankles (6 each) per level
    assert sorted(len(op.outputs) for op in batches) == [6, 6, 6, 12]
    assert kc.program_work(program) == Work(transforms=30, ik_solves=6)


def test_a_long_ik_bake_takes_the_compiled_path_a_short_one_numpy(tmp_path):
    program = load(_legs(tmp_path / "legs.yaml", 6))
    saving = 30 * (kc.NUMPY_TRANSFORM_S - kc.COMPILED_TRANSFORM_S) \
        + 6 * (kc.NUMPY_IK_S - kc.COMPILED_IK_S)
    first = math.ceil((kc.NUMBA_STARTUP_S - kc.NUMPY_STARTUP_S) / saving)
    assert 10_000 < first < 100_000  # 6 legs: tens of thousands of frames
    work = kc.program_work(program)
    assert not path_costs(work, first - 1).compiled_is_faster
    assert path_costs(work, first).compiled_is_faster
    if skin_fast.numba_available():
        assert kernel_choice(program, 48) is False
        assert kernel_choice(program, first) is True


def test_a_single_rig_op_of_no_compiled_kind_counts_nothing(tmp_path):
    """arm_fk's chain is one transform per level (nothing fused) and has no IK."""
    program = load(ROOT / "specs" / "arm_fk.yaml")
    work = kc.program_work(program)
    assert work.transforms == 0 and work.ik_solves == 0


def test_short_rig_evaluations_never_import_numba(tmp_path):
    """Without a decision (fast None) the rig's ops choose by size: 48 frames of six legs
    stay on the numpy path, in a fresh interpreter."""
    spec = _legs(tmp_path / "legs.yaml", 6)
    code = ("import sys, numpy as np\nfrom rigc.api import load\n"
            f"p = load({str(spec)!r})\np.evaluate(np.linspace(1, 100, 48))\n"
            "print('numba' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, env=dict(os.environ), timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "False"
