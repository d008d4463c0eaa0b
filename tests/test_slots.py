"""The slot record and its text form (rigc.slots): the grammar written and read in one place."""

import pytest

from helpers import ROOT
from rigc import slots
from rigc.api import load
from rigc.slots import Slot


@pytest.mark.parametrize("key,record", [
    ("elbow.rotateX", Slot("elbow", "rotateX")),
    ("elbow.rotateX@base", Slot("elbow", "rotateX", "base")),
    ("elbow.worldMatrix", Slot("elbow", "worldMatrix")),
    ("arm_skin.points@0", Slot("arm_skin", "points", 0)),
    ("arm_skin.points@12", Slot("arm_skin", "points", 12)),
])
def test_text_and_record_are_one_slot(key, record):
    assert Slot.parse(key) == record and record.key() == key


def test_constructors_write_the_grammar():
    assert slots.attribute("a", "tx") == "a.tx"
    assert slots.world("a") == "a.worldMatrix" and slots.is_world("a.worldMatrix")
    assert not slots.is_world("a.worldMatrixish") and not slots.is_world("a.tx")
    assert slots.base("a.tx") == "a.tx@base" and slots.unstaged("a.tx@base") == "a.tx"
    assert slots.points("m", 3) == "m.points@3"
    assert slots.mesh_stage("m.points@3") == ("m", 3)
    assert slots.mesh_stage("m.points") is None and slots.mesh_stage("m.tx@base") is None


@pytest.mark.parametrize("bad", ["elbow", ".tx", "elbow.", "a.b.c", "a.b@", "a.b@c@d", ""])
def test_what_is_not_a_slot_is_refused(bad):
    with pytest.raises(ValueError):
        Slot.parse(bad)


@pytest.mark.parametrize("name", ["arm_fk", "creature", "elbow_corrective", "leg_ikfk"])
def test_every_slot_of_a_shipped_rig_is_a_record(name):
    """Every input and output of every op of a compiled rig parses, and writes back the
    same text; world matrices, base values and mesh stages are among them."""
    program = load(ROOT / "specs" / f"{name}.yaml")
    keys = {s for op in program.ops for s in op.inputs + op.outputs}
    records = [Slot.parse(k) for k in keys]
    assert {r.key() for r in records} == keys
    assert any(r.attribute == "worldMatrix" for r in records)
    stages = {r.stage for r in records if r.attribute == "points"}
    assert 0 in stages and max(stages) >= 1
    assert all(m.slot in keys and slots.mesh_stage(m.slot)[0] == m.name for m in program.meshes)
