"""The rig description a compiled program carries (rigc.evaluate.rig), its printer, and
the checks a loaded `.rigc` goes through (rigc.evaluate.artefact): expected values are
the specs' own numbers, written out here, and a second composition of the rest pose
with scipy's rotations."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import ROOT, npy_with_header, rigc, spec
from rigc.api import load
from rigc.errors import SpecError
from rigc.evaluate.op_kinds import OP_MODULES
from rigc.evaluate.program import FORMAT_VERSION, Program

ARM = ROOT / "specs" / "arm_fk.yaml"
OLD = ROOT / "tests" / "data" / "programs" / "format1_arm_fk.rigc"

BRANCHED = """
joints:
  - {name: root, translate: [0, 10, 0], jointOrient: [0, 0, 90]}
  - {name: left, parent: root, translate: [5, 0, 0], rotate: [10, 20, 30], rotateOrder: zxy}
  - {name: right, parent: root, translate: [-5, 0, 0], scale: [2, 1, 1]}
  - {name: left_tip, parent: left, translate: [3, 0, 0], rotateAxis: [0, 45, 0]}
  - {name: right_tip, parent: right, translate: [3, 1, 0], rotate: [0, 0, 40],
     segmentScaleCompensate: false}
transforms:
  - {name: ctrl, type: locator, parent: left_tip, translate: [1, 2, 3],
     attributes: [{name: blend, default: 0.25, min: 0, max: 1}, {name: mode, type: enum,
     enum: [a, b]}]}
  - {name: grp, translate: [0, 0, 7], rotate: [90, 0, 0]}
"""


def _rotation(angles_deg, order: str) -> np.ndarray:
    """Maya's rotate order `order` (x first for xyz) as scipy's extrinsic rotation."""
    values = dict(zip("xyz", angles_deg))
    return Rotation.from_euler(order, [values[a] for a in order], degrees=True).as_matrix()


def test_skeleton_is_depth_first_with_spec_sibling_order_and_spec_values(tmp_path):
    program = spec(tmp_path, BRANCHED)
    sk = program.rig.skeleton
    assert sk.names == ["root", "left", "left_tip", "ctrl", "right", "right_tip", "grp"]
    assert sk.kinds == ["joint", "joint", "joint", "locator", "joint", "joint", "transform"]
    assert sk.parents.tolist() == [-1, 0, 1, 2, 0, 4, -1]
    assert sk.rotate_orders == ["xyz", "zxy", "xyz", "xyz", "xyz", "xyz", "xyz"]
    np.testing.assert_array_equal(sk.translate[1], [5, 0, 0])
    np.testing.assert_array_equal(sk.rotate[1], [10, 20, 30])
    np.testing.assert_array_equal(sk.scale[4], [2, 1, 1])
    np.testing.assert_array_equal(sk.joint_orient[0], [0, 0, 90])
    np.testing.assert_array_equal(sk.rotate_axis[2], [0, 45, 0])
    # compensation applies to joints under a parent, unless switched off
    assert sk.segment_scale_compensate.tolist() == [False, True, True, False, True, False, False]
    attrs = {a.name: a for a in sk.attributes(3)}
    assert (attrs["blend"].default, attrs["blend"].minimum, attrs["blend"].maximum) == (0.25, 0, 1)
    assert attrs["mode"].kind == "enum" and attrs["mode"].minimum is None
    assert "translateX" in attrs and "jointOrientX" not in attrs
    assert sk.problems() == []


def test_rest_channels_compose_to_the_rest_world_matrices(tmp_path):
    """T · IS · JO · R · RA · S from the skeleton's arrays, composed parents first with
    scipy's rotations, is the world matrix rigc evaluates (the spec has no animation)."""
    program = spec(tmp_path, BRANCHED)
    sk = program.rig.skeleton
    world = {}
    for i, name in enumerate(sk.names):
        rot = (_rotation(sk.joint_orient[i], "xyz") @ _rotation(sk.rotate[i], sk.rotate_orders[i])
               @ _rotation(sk.rotate_axis[i], "xyz"))
        lin = rot @ np.diag(sk.scale[i])
        p = sk.parents[i]
        if sk.segment_scale_compensate[i]:
            lin = np.diag(1.0 / sk.scale[p]) @ lin
        local = np.eye(4)
        local[:3, :3], local[:3, 3] = lin, sk.translate[i]
        world[name] = local if p < 0 else world[sk.names[p]] @ local
    got = program.evaluate([1.0]).matrices
    for name in sk.names:
        np.testing.assert_allclose(got[name][0], world[name], atol=1e-12)


def test_deformer_stacks_are_typed_records():
    program = load(ROOT / "specs" / "elbow_corrective.yaml")
    (mesh,) = program.rig.meshes
    assert [(d.kind, d.name, d.export) for d in mesh.deformers] == [
        ("blendShape", "arm_correctives", "morphTargets"),
        ("skinCluster", "arm_skin_skinCluster", "linearSkin")]
    assert mesh.deformers[1].envelope == "arm_skin_skinCluster.envelope"
    assert program.ops[mesh.deformers[1].op].outputs == ("arm_skin.points@2",)
    assert program.ops[mesh.source].outputs == ("arm_skin.points@0",)
    assert mesh.deformers[1].inputs[:2] == ("arm_skin.points@1", "arm_skin_skinCluster.envelope")


def test_a_dual_quaternion_skin_is_not_carried_by_a_linear_skin(tmp_path):
    program = spec(tmp_path, """
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], radius: 1, ringsPerSegment: 2, sides: 4}}
deformers:
  - {type: skinCluster, mesh: m, influences: [a, b], weights: auto, method: dualQuaternion}
""")
    (d,) = program.rig.mesh("m").deformers
    assert (d.kind, d.export) == ("skinCluster", "baked")


def test_the_rig_survives_save_and_load(tmp_path):
    program = load(ROOT / "specs" / "leg_ikfk.yaml")
    program.save(tmp_path / "leg.rigc")
    back = Program.load(tmp_path / "leg.rigc")
    a, b = program.rig.skeleton, back.rig.skeleton
    assert a.names == b.names and a.kinds == b.kinds and a.world_slots == b.world_slots
    for field in ("parents", "translate", "rotate", "scale", "joint_orient", "rotate_axis",
                  "segment_scale_compensate", "computed", "attr_owner"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    np.testing.assert_array_equal(a.attr_values, b.attr_values)  # NaN limits too
    assert back.rig.meshes == program.rig.meshes
    leg_ik = b.names.index("leg_ik")
    assert {x.name: (x.minimum, x.maximum) for x in b.attributes(leg_ik)}["ikBlend"] == (0, 1)


def test_the_kind_table_names_every_op_class_and_files_name_no_module(tmp_path):
    import importlib
    import pkgutil

    import rigc.ops
    from rigc.evaluate.ops import op_classes

    for info in pkgutil.iter_modules(rigc.ops.__path__):  # every op class rigc has
        importlib.import_module(f"rigc.ops.{info.name}")
    rigc_ops = {k: c.__module__ for k, c in op_classes().items()
                if c.__module__.startswith("rigc.")}
    assert rigc_ops == OP_MODULES  # (other tests register op classes of their own)
    load(ARM).save(tmp_path / "arm.rigc")
    with np.load(tmp_path / "arm.rigc") as npz:
        record = json.loads(bytes(npz["program.json"]).decode())
    assert record["format"] == FORMAT_VERSION == 2
    assert all(set(op) >= {"kind"} and "module" not in op for op in record["ops"])


# -- rigc build --print ---------------------------------------------------------------

def test_build_print_lists_the_rig_and_every_op_with_its_slots(tmp_path):
    proc = rigc("build", ARM, "--print", "-o", tmp_path, check=True)
    lines = proc.stdout.splitlines()
    assert lines[0] == "program arm_fk: units cm, 24 fps, frames 1:48, 7 ops"
    assert lines[1] == "skeleton: 4 nodes (depth-first, parents first)"
    assert lines[2] == "  0 shoulder (joint) parent=- t=(0, 140, 0) r=(0, 0, 0) ro=xyz s=(1, 1, 1)"
    assert lines[3] == "  1 elbow (joint) parent=shoulder t=(30, 0, 0) r=(0, 0, 0) ro=xyz s=(1, 1, 1) ssc"
    assert lines[6].startswith("mesh arm_skin: 228 vertices, source op1; deformers: skinCluster "
                               "arm_skin_skinCluster (op6, linearSkin, envelope "
                               "arm_skin_skinCluster.envelope)")
    ops = [line for line in lines if line.startswith("  op")]
    assert len(ops) == 7 and lines[7] == "ops:"
    assert ops[6].startswith(
        "  op6 skinCluster[bind_inverse=f64[4,4,4], index=i64[228,4], weight=f64[228,4], "
        "method=linear, moving_points=False] (arm_skin.points@0, arm_skin_skinCluster.envelope, shoulder.worldMatrix, "
        "elbow.worldMatrix, wrist.worldMatrix, hand.worldMatrix) -> (arm_skin.points@1)  # "
        "skinCluster arm_skin_skinCluster @ ")
    assert ops[3].split(" -> ")[1].startswith("(elbow.worldMatrix)  # joint elbow @ ")
    assert "(shoulder.worldMatrix, elbow.translateX," in ops[3]
    assert list(tmp_path.iterdir()) == []  # --print writes nothing


def test_print_shows_fused_transform_batches(tmp_path):
    from rigc.evaluate.printer import program_text

    program = load(ROOT / "specs" / "creature.yaml")
    text = program_text(program)
    batches = [op for op in program.ops if op.OPCODE == "transformBatch"]
    assert batches and text.count(" transformBatch[") == len(batches)
    line = next(x for x in text.splitlines() if " transformBatch[" in x)
    assert f"rotate_orders=list[{len(batches[0].outputs)}]" in line
    assert "(" + ", ".join(batches[0].outputs) + ")" in line


# -- loading a .rigc ---------------------------------------------------------------------

def test_an_old_format_program_is_exit_2_asking_to_recompile(tmp_path):
    proc = rigc("pose", OLD, "--frame", "1", "-o", tmp_path / "x.obj")
    assert proc.returncode == 2, proc.stderr
    assert "is a compiled program of format 1" in proc.stderr
    assert "this rigc reads format 2: recompile it from its spec with 'rigc build'" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "x.obj").exists()


def _arrays(path) -> dict:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _write(path, arrays, record=None) -> None:
    if record is not None:
        arrays["program.json"] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    path = tmp_path_factory.mktemp("prog") / "arm.rigc"
    load(ARM).save(path)
    return path


def _damage(how: str, src, dst) -> None:
    arrays = _arrays(src)
    record = json.loads(bytes(arrays["program.json"]).decode())
    if how == "parent_after_child":
        arrays["skeleton.parents"] = np.array([1, -1, 1, 2])
    elif how == "unresolved_slot":
        record["ops"][3]["inputs"][0] = "nobody.worldMatrix"
    elif how == "unknown_kind":
        record["ops"][2]["kind"] = "os.system"
    elif how == "shape_mismatch":
        arrays["skeleton.translate"] = np.zeros((3, 3))
    elif how == "face_out_of_range":
        arrays["mesh0.faces"] = arrays["mesh0.faces"] + 1000
    elif how == "skin_index":
        arrays["op6.index"] = arrays["op6.index"] + 4  # arm_fk's skin has 4 influences
    elif how == "rest_points":
        arrays["op1.rest"] = arrays["op1.rest"][:100]
    elif how == "bad_fps":
        record["fps"] = "fast"
    elif how == "missing_rig":
        del record["rig"]
    elif how == "json_garbage":
        arrays["program.json"] = np.frombuffer(b"{not json", dtype=np.uint8)
        record = None
    elif how == "compressed":
        arrays["program.json"] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
        with open(dst, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return
    _write(dst, arrays, record)


DAMAGES = ["parent_after_child", "unresolved_slot", "unknown_kind", "shape_mismatch",
           "face_out_of_range", "skin_index", "rest_points", "bad_fps", "missing_rig", "json_garbage", "compressed"]


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_program_is_a_clear_error(how, compiled, tmp_path):
    bad = tmp_path / "bad.rigc"
    _damage(how, compiled, bad)
    with pytest.raises(SpecError) as err:
        Program.load(bad)
    assert str(bad) in err.value.message and err.value.exit_code == 2


def test_damaged_program_messages_name_what_is_wrong(compiled, tmp_path):
    expect = {"parent_after_child": "skeleton node 'shoulder' comes before its parent",
              "unresolved_slot": "reads 'nobody.worldMatrix', which no op before it writes",
              "unknown_kind": "KeyError 'os.system'",
              "shape_mismatch": "skeleton translate has shape (3, 3), expected (4, 3)",
              "face_out_of_range": "a face names a vertex outside 0..227",
              "skin_index": "op 6 (skinCluster arm_skin_skinCluster): an influence index is "
                            "outside 0..3",
              "rest_points": "mesh 'arm_skin': 100 rest points for 228 vertices"}
    for how, text in expect.items():
        _damage(how, compiled, tmp_path / f"{how}.rigc")
        with pytest.raises(SpecError, match=None) as err:
            Program.load(tmp_path / f"{how}.rigc")
        assert text in err.value.message, (how, err.value.message)


def _capped(args, gib: float = 1.0) -> subprocess.CompletedProcess:
    """The CLI in a process limited to `gib` GiB of address space."""
    limit = int(gib * (1 << 30))

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return subprocess.run([sys.executable, "-m", "rigc.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120,
                          preexec_fn=cap, env=dict(os.environ, RIGC_CACHE_DIR=""))


def _huge_header(src, dst) -> None:
    """A member whose .npy header claims 10^12 float64 values it does not hold."""
    arrays = _arrays(src)
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_STORED) as z:
        for name, value in arrays.items():
            with z.open(name + ".npy", "w") as fh:
                if name == "skeleton.translate":
                    np.lib.format.write_array_header_1_0(
                        fh, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
                    fh.write(b"\0" * 64)
                else:
                    np.lib.format.write_array(fh, value)


@pytest.mark.parametrize("how", ["huge_header", "truncated", "sparse_5gib", "sparse_3gib", "fifo"])
def test_hostile_program_files_fail_fast_with_exit_2_under_1_gib(how, compiled, tmp_path):
    bad = tmp_path / "bad.rigc"
    if how == "huge_header":
        _huge_header(compiled, bad)
    elif how == "truncated":
        bad.write_bytes(compiled.read_bytes()[:5000])
    elif how in ("sparse_5gib", "sparse_3gib"):  # over the 4 GiB limit; under it (and over
        with open(bad, "wb") as fh:  # the process's 1 GiB): never read whole
            fh.truncate((5 if how == "sparse_5gib" else 3) << 30)
    else:
        os.mkfifo(bad)
    proc = _capped(["pose", bad, "--frame", "1", "-o", tmp_path / "x.obj"])
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"{bad}: error: ") and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.obj").exists()


def test_a_program_loads_member_for_member_as_numpy_reads_it(compiled):
    """rigc's own reader of a .rigc (rigc.evaluate.artefact: each member from the file's
    bytes, headers parsed once) gives np.load's arrays: same names, dtypes, shapes, bytes."""
    from rigc.evaluate.artefact import read_arrays

    ours = read_arrays(compiled)
    with np.load(compiled, allow_pickle=False) as theirs:
        assert sorted(ours) == sorted(name for name in theirs.files)
        for name in theirs.files:
            expected = theirs[name]
            assert ours[name].dtype == expected.dtype and ours[name].shape == expected.shape
            assert ours[name].tobytes() == expected.tobytes(), name
            assert ours[name].flags.writeable and ours[name].flags.aligned


def test_every_flipped_byte_of_a_program_is_refused_or_harmless(compiled, tmp_path):
    """One byte of the file changed, at 300 seeded places across it (data, .npy headers,
    local headers, the central directory): loading either fails with a located SpecError
    (exit 2) or, where the byte is one that nothing reads (a timestamp, a version field),
    gives the program's own pose."""
    original = compiled.read_bytes()
    expected = load(ARM).evaluate([7.0]).meshes
    rng = np.random.default_rng(5)
    bad = tmp_path / "flipped.rigc"
    refused = 0
    for at in rng.choice(len(original), size=300, replace=False):
        damaged = bytearray(original)
        damaged[at] ^= 1 << int(rng.integers(8))
        bad.write_bytes(bytes(damaged))
        try:
            meshes = Program.load(bad).evaluate([7.0]).meshes
        except SpecError as err:
            assert err.exit_code == 2 and str(bad) in err.message
            refused += 1
            continue
        assert sorted(meshes) == sorted(expected)
        for name, points in expected.items():
            np.testing.assert_array_equal(meshes[name], points)
    assert refused >= 280, refused  # nearly every byte is data or a header under a CRC


@pytest.mark.parametrize("header", [b"{'descr': '<f8', 'fortran_order': False, 'shape': (3,",
                                    b"{'descr': '<f8', 'fortran_order': False, 'shape': (3,)} ]]",
                                    b"\"\"\"", b"{'descr': 'O', 'fortran_order': False, 'shape': ()}"])
def test_a_member_with_a_hostile_npy_header_is_refused(header, compiled, tmp_path):
    """A member whose .npy header is not a header numpy writes (unclosed, trailing junk, an
    unterminated string, an object dtype), stored with a correct CRC: a located exit-2
    refusal naming the array, whatever numpy's parser raises."""
    bad = tmp_path / "hostile.rigc"
    with zipfile.ZipFile(bad, "w", zipfile.ZIP_STORED) as z:
        for name, value in _arrays(compiled).items():
            with z.open(name + ".npy", "w") as fh:
                if name == "skeleton.translate":
                    fh.write(npy_with_header(header, bytes(96)))
                else:
                    np.lib.format.write_array(fh, value)
    with pytest.raises(SpecError) as err:
        Program.load(bad)
    assert err.value.exit_code == 2 and str(bad) in err.value.message
    assert "skeleton.translate" in err.value.message


def test_a_blend_shape_exports_as_morph_targets_with_its_inbetweens(tmp_path):
    """Target t: (1, 0, 0) on vertex 0 at weight 1, (0, 2, 0) at the inbetween 0.5. By the
    hat functions: weight 0.25 -> (0.5, 0), 0.75 -> (0.5, 0.5), 1.5 -> (-1, 2)."""
    program = spec(tmp_path, """
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], radius: 1, ringsPerSegment: 2, sides: 4}}
deformers:
  - type: blendShape
    name: bs
    mesh: m
    targets:
      - {name: t, deltas: [[0, 1, 0, 0]], inbetweens: [{weight: 0.5, deltas: [[0, 0, 2, 0]]}]}
  - {type: skinCluster, mesh: m, influences: [a, b], weights: auto}
""")
    stack = program.rig.mesh("m").deformers
    assert [(d.kind, d.export) for d in stack] == [("blendShape", "morphTargets"),
                                                    ("skinCluster", "linearSkin")]
    op = program.ops[stack[0].op]
    values = {op.inputs[1]: np.ones(3), op.inputs[2]: np.array([0.25, 0.75, 1.5])}
    names, deltas, weights = op.morph_targets(values)
    assert names == ["t_0.5", "t_1"]
    assert deltas.shape == (2, op.vertex_count, 3)
    np.testing.assert_array_equal(deltas[:, 0], [[0, 2, 0], [1, 0, 0]])
    assert not deltas[:, 1:].any()
    np.testing.assert_allclose(weights, [[0.5, 0.0], [0.5, 0.5], [-1.0, 2.0]], atol=1e-15)
