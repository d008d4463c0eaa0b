"""SplineIkBatchOp: spline IKs of one level fused (rigc.compile.fuse) give exactly the
unfused ops' matrices: on a generated rig of three chains (two sharing a curve basis, one
stretching part of the time, one with another joint count) and on the creature."""

import dataclasses
from pathlib import Path

import numpy as np

from rigc.api import load
from rigc.evaluate.ops import unfused

ROOT = Path(__file__).resolve().parent.parent


def _chain(lines: list[str], name: str, joints: int, z: float) -> None:
    lines.append(f"  - {{name: {name}0, parent: root, translate: [0, 0, {z}], "
                 "jointOrient: [0, 0, 2]}")
    for j in range(1, joints):
        lines.append(f"  - {{name: {name}{j}, parent: {name}{j - 1}, translate: [2.2, 0, 0], "
                     f"jointOrient: [0, {(-1) ** j * 1.5}, 1]}}")


SPEC_HEAD = ["rigc: 1", "name: splines", "frames: \"1:40\"", "joints:", "  - {name: root}",
             "  - {name: driver, parent: root, translate: [30, 0, 0]}"]


def _spec(tmp_path: Path) -> Path:
    lines = list(SPEC_HEAD)
    for name, joints, z in (("a", 8, 0.0), ("b", 8, 10.0), ("c", 6, 20.0)):
        _chain(lines, name, joints, z)
    lines.append("ik:")
    for name, joints, _ in (("a", 8, 0), ("b", 8, 0), ("c", 6, 0)):
        lines += ["  - type: spline", f"    name: {name}_ik", f"    startJoint: {name}0",
                  f"    endJoint: {name}{joints - 1}",
                  "    curve: {through: chain, skin: {influences: [root, driver], "
                  "weights: auto}}"]
    lines += ["animation:",
              "  driver.rotateZ: {keys: [[1, 0], [20, 60], [40, -30]]}",
              "  driver.translateX: {keys: [[1, 30], [20, 42], [40, 24]]}",
              "  a_ik.twist: {keys: [[1, 0], [40, 90]]}",
              "  b_ik.roll: {keys: [[1, 10], [40, -20]]}",
              "  b_ik.stretch: {keys: [[1, 0], [15, 0], [16, 1], [40, 1]]}"]
    path = tmp_path / "splines.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _both(program, frames):
    fused = program.evaluate(frames, meshes=False).matrices
    alone = dataclasses.replace(program, ops=unfused(program.ops))
    return fused, alone.evaluate(frames, meshes=False).matrices


def test_fused_splines_equal_the_unfused_ops_bit_for_bit(tmp_path):
    program = load(_spec(tmp_path))
    batches = [op for op in program.ops if op.OPCODE == "ikSplineBatch"]
    assert len(batches) == 1 and len(batches[0].member_ops()) == 3
    keys = [op.shape_key() for op in batches[0].member_ops()]
    assert keys[0] == keys[1] != keys[2]  # a and b placed in one call, c alone
    frames = np.concatenate([np.arange(1.0, 41.0), [7.25, 15.5, 33.75]])
    fused, alone = _both(program, frames)
    moved = 0
    for name, world in alone.items():
        assert np.array_equal(fused[name], world), name
        moved += name[0] in "abc" and not np.allclose(world, world[:1])
    assert moved >= 18  # the chains do follow their curves


def test_the_creatures_fused_splines_equal_the_unfused_ops():
    program = load(ROOT / "specs" / "creature.yaml")
    assert any(op.OPCODE == "ikSplineBatch" for op in program.ops)
    fused, alone = _both(program, np.linspace(1.0, 48.0, 60))
    for name, world in alone.items():
        assert np.array_equal(fused[name], world), name
