"""Fused rotate-plane IK (RotatePlaneBatchOp, rigc.compile.fuse): the same numbers as the
unfused ops, bit for bit, for mixed chains (poles or none, stretch, soft, ikBlend, a
parented chain, a three-bone chain, an animated FK chain), batched or member by member;
a zero-length bone still names its own handle; reach warnings still come per handle."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import spec
from rigc.compile import compiler
from rigc.errors import EvalError
from rigc.evaluate.reach import reach_warnings
from rigc.ops.ik import RotatePlaneBatchOp, RotatePlaneOp

LEGS = """
    fps: 24
    frames: "1:40"
    joints:
      - {name: base, translate: [0, 5, 0], rotate: [0, 20, 0]}
%(joints)s
    transforms:
%(locators)s
    ik:
%(iks)s
    animation:
      base.rotateZ: {keys: [[1, 0], [40, 30]]}
%(anim)s
"""


def legs_spec(count: int) -> str:
    """`count` legs of four kinds in turn: pole vector; no pole (single chain) under the
    animated base; stretch + soft with an animated ikBlend; a three-bone chain."""
    joints, locators, iks, anim = [], [], [], []
    for i in range(count):
        kind = i % 4
        parent = ", parent: base" if kind == 1 else ""
        joints += [f"      - {{name: hip{i}, translate: [{2 * i}, 10, 0], "
                   f"jointOrient: [0, 0, -90]{parent}}}",
                   f"      - {{name: knee{i}, parent: hip{i}, translate: [4.5, 0, 0], "
                   f"jointOrient: [0, 0, 8]}}",
                   f"      - {{name: ankle{i}, parent: knee{i}, translate: [4.2, 0, 0]}}"]
        end = f"ankle{i}"
        if kind == 3:
            joints.append(f"      - {{name: toe{i}, parent: ankle{i}, translate: [2, 0, 1]}}")
            end = f"toe{i}"
        extra = ""
        if kind in (0, 3):
            locators.append(f"      - {{name: pole{i}, type: locator, "
                            f"translate: [{2 * i}, 6, 4]}}")
            extra = f", poleVector: pole{i}"
            anim.append(f"      pole{i}.translateX: {{keys: [[1, {2 * i}], [40, {2 * i + 3}]]}}")
        if kind == 2:
            extra = ", stretch: true, soft: 0.5"
            anim.append(f"      ik{i}.ikBlend: {{keys: [[1, 1], [20, 0.3], [40, 1]]}}")
        typ = "singleChain" if kind == 1 else "rotatePlane"
        iks.append(f"      - {{type: {typ}, name: ik{i}, startJoint: hip{i}, "
                   f"endJoint: {end}{extra}}}")
        anim += [f"      ik{i}.translateY: {{keys: [[1, 3], [20, {1 + i % 3}], [40, -2]]}}",
                 f"      ik{i}.translateZ: {{keys: [[1, 0], [25, {3 - i % 5}], [40, 1]]}}"]
        if kind == 2:  # out of reach at the end: stretches
            anim.append(f"      ik{i}.translateX: {{keys: [[1, {2 * i}], [40, {2 * i + 12}]]}}")
    if not locators:
        locators = ["      - {name: spare, type: locator}"]
    return LEGS % {"joints": "\n".join(joints), "locators": "\n".join(locators),
                   "iks": "\n".join(iks), "anim": "\n".join(anim)}


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))


def unfused(monkeypatch, tmp_path, text):
    """The same rig compiled without fusion (a comment keeps it from the program cache)."""
    monkeypatch.setattr(compiler, "fuse", lambda ops: ops)
    program = spec(tmp_path, text + "    # unfused\n", name="unfused.yaml")
    monkeypatch.undo()
    return program


def worlds(program, frames):
    return program.evaluate(frames, meshes=False).matrices


@pytest.mark.parametrize("frames", [np.arange(1.0, 41.0), np.array([17.5]),
                                    np.linspace(1.0, 40.0, 3000)])
def test_fused_ik_equals_the_unfused_ops_bit_for_bit(tmp_path, monkeypatch, frames):
    text = legs_spec(8)
    fused = spec(tmp_path, text, name="fused.yaml")
    plain = unfused(monkeypatch, tmp_path, text)
    batches = [op for op in fused.ops if isinstance(op, RotatePlaneBatchOp)]
    assert sum(len(b.members) for b in batches) == 8  # a batch per level (ik1, ik5: lower)
    assert not any(isinstance(op, RotatePlaneOp) for op in fused.ops)
    assert sum(isinstance(op, RotatePlaneOp) for op in plain.ops) == 8
    a, b = worlds(fused, frames), worlds(plain, frames)
    assert set(a) == set(b)
    for name in a:
        np.testing.assert_array_equal(np.broadcast_to(a[name], b[name].shape), b[name],
                                      err_msg=name)
    # the chains really solved: where leg 0's handle is within reach (bones 4.5 + 4.2),
    # its ankle is on it
    handle = a["ik0"][:, :3, 3]
    within = np.linalg.norm(handle - a["hip0"][:, :3, 3], axis=-1) < 8.6
    miss = np.linalg.norm(a["ankle0"][:, :3, 3] - handle, axis=-1)
    assert len(frames) == 1 or within.any()
    assert miss[within].max(initial=0.0) < 1e-9


def test_fused_program_saves_and_loads(tmp_path):
    program = spec(tmp_path, legs_spec(4), name="saved.yaml")
    program.save(tmp_path / "saved.rigc")
    from rigc.api import load

    again = load(tmp_path / "saved.rigc")
    assert any(isinstance(op, RotatePlaneBatchOp) for op in again.ops)
    frames = np.arange(1.0, 41.0)
    a, b = worlds(program, frames), worlds(again, frames)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


def test_zero_length_bone_in_a_fused_batch_names_its_handle(tmp_path):
    text = legs_spec(4) + "      knee2.translateX: {keys: [[1, 4.5], [40, 0]]}\n"
    program = spec(tmp_path, text, name="zero.yaml")
    assert any(isinstance(op, RotatePlaneBatchOp) for op in program.ops)
    with pytest.raises(EvalError, match="ik2.*zero-length bone hip2 -> knee2"):
        program.evaluate(np.array([1.0, 40.0]), meshes=False)


def test_reach_warnings_name_each_fused_handle(tmp_path, monkeypatch):
    text = legs_spec(8).replace("stretch: true", "stretch: false")
    program = spec(tmp_path, text, name="reach.yaml")
    assert any(isinstance(op, RotatePlaneBatchOp) for op in program.ops)
    warnings = reach_warnings(program, np.arange(1.0, 41.0))
    assert len(warnings) > 2 and all("the handle is out of reach" in w for w in warnings)
    plain = reach_warnings(unfused(monkeypatch, tmp_path, text), np.arange(1.0, 41.0))
    assert sorted(warnings) == sorted(w.replace("unfused.yaml", "reach.yaml") for w in plain)


def test_viewer_guides_and_render_marks_list_every_fused_handle(tmp_path, monkeypatch):
    from rigc.io.render import handle_marks

    text = legs_spec(8)
    fused = spec(tmp_path, text, name="guides.yaml")
    plain = unfused(monkeypatch, tmp_path, text)
    assert any(isinstance(op, RotatePlaneBatchOp) for op in fused.ops)
    guides = [g.label for op in fused.ops for g in op.guides()]
    assert len(guides) == 6  # every rotatePlane handle (not the two singleChain ones)
    assert sorted(guides) == sorted(g.label for op in plain.ops for g in op.guides())
    frames = np.array([1.0, 20.0])
    marks = [handle_marks(p, frames, worlds(p, frames)) for p in (fused, plain)]
    assert len(marks[0]) == len(marks[1]) == 8

    def key(m):
        return tuple(np.round(m.handle[0], 9))

    for a, b in zip(sorted(marks[0], key=key), sorted(marks[1], key=key)):
        np.testing.assert_array_equal(a.handle, b.handle)
        np.testing.assert_array_equal(a.mid, b.mid)
