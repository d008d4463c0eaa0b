"""Includes, components, forEach, mirroring and `rigc build --expand` (rigc.spec.components)."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from helpers import rigc
from rigc.api import load
from rigc.errors import Mark, SpecError
from rigc.nodes.mirroring import kind_mirror
from rigc.spec.components import expand_document
from rigc.spec.loader import load_yaml_file


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def expanded(path: Path):
    return expand_document(load_yaml_file(path), path, kind_mirror())


def error(path: Path) -> SpecError:
    with pytest.raises(SpecError) as info:
        load(path)
    return info.value


# -- includes -------------------------------------------------------------------

def test_include_merges_lists_in_order_and_mappings(tmp_path):
    write(tmp_path, "parts/base.yaml", """\
        joints: [{name: a}]
        animation: {a.rx: {keys: [[1, 0], [5, 10]]}}
        """)
    write(tmp_path, "parts/more.yaml", """\
        include: [parts/base.yaml]          # relative to the top-level spec's folder
        description: helper file
        joints: [{name: b, parent: a, translate: [0, 1, 0]}]
        """)
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        include: [parts/more.yaml, parts/base.yaml]   # base is read once
        joints: [{name: c, parent: b, translate: [2, 0, 0]}]
        animation: {c.ry: {keys: [[1, 0], [5, 20]]}}
        """)
    doc = expanded(top)
    assert [j["name"] for j in doc.data["joints"]] == ["a", "b", "c"]
    assert list(doc.data["animation"]) == ["a.rx", "c.ry"]
    assert "include" not in doc.data and "description" not in doc.data
    # marks point into the file each value came from
    assert doc.mark(("joints", 0, "name")) == Mark(str(tmp_path / "parts/base.yaml"), 1, 17)
    assert doc.mark(("joints", 2)).file == str(top)
    c = load(top).evaluate([5]).matrices["c"][0][:3, 3]  # the included key: a.rx = 10 at frame 5
    np.testing.assert_allclose(c, [2, np.cos(np.radians(10)), np.sin(np.radians(10))], atol=1e-12)


def test_include_key_given_twice_names_both_places(tmp_path):
    write(tmp_path, "parts/p.yaml", "joints: [{name: a}]\nanimation: {a.rx: {keys: [[1, 0]]}}\n")
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        include: [parts/p.yaml]
        animation: {a.rx: {keys: [[1, 5]]}}
        """)
    e = error(top)
    assert e.mark == Mark(str(top), 4, 13)
    assert f"'a.rx' is given twice in 'animation' (first at {tmp_path / 'parts/p.yaml'}:2:13)" \
        in e.message


def test_include_cycle_names_the_chain(tmp_path):
    write(tmp_path, "parts/a.yaml", "include: [parts/b.yaml]\n")
    write(tmp_path, "parts/b.yaml", "include: parts/a.yaml\n")
    top = write(tmp_path, "top.yaml", "rigc: 1\nname: top\ninclude: [parts/a.yaml]\n")
    e = error(top)
    a, b = tmp_path / "parts/a.yaml", tmp_path / "parts/b.yaml"
    assert e.message == f"include cycle: {top} -> {a} -> {b} -> {a} (closed at {b}:1:10)"
    assert e.mark == Mark(str(top), 3, 11)


@pytest.mark.parametrize("ref, message", [
    ("/etc/passwd", "is absolute"),
    ("../outside.yaml", "escapes the spec's folder"),
    ("parts/../../outside.yaml", "escapes the spec's folder"),
    ("link.yaml", "escapes the spec's folder"),
    ("missing.yaml", "included file 'missing.yaml' not found"),
])
def test_include_must_stay_inside_the_folder(tmp_path, ref, message):
    spec_dir = tmp_path / "spec"
    write(tmp_path, "outside.yaml", "joints: [{name: x}]\n")
    spec_dir.mkdir()
    os.symlink(tmp_path / "outside.yaml", spec_dir / "link.yaml")
    top = write(spec_dir, "top.yaml", f"rigc: 1\nname: top\ninclude: ['{ref}']\n")
    e = error(top)
    assert message in e.message and e.mark == Mark(str(top), 3, 11)


def test_included_file_may_not_hold_a_header(tmp_path):
    write(tmp_path, "parts/p.yaml", "fps: 30\njoints: [{name: a}]\n")
    top = write(tmp_path, "top.yaml", "rigc: 1\nname: top\ninclude: [parts/p.yaml]\n")
    e = error(top)
    assert "'fps' belongs in the top-level spec" in e.message
    assert e.mark == Mark(str(tmp_path / "parts/p.yaml"), 1, 1)


def test_spec_hash_covers_included_files(tmp_path):
    part = write(tmp_path, "parts/p.yaml", "joints: [{name: a, translate: [1, 0, 0]}]\n")
    top = write(tmp_path, "top.yaml", "rigc: 1\nname: top\ninclude: [parts/p.yaml]\n")
    first = load(top).spec_hash
    part.write_text("joints: [{name: a, translate: [2, 0, 0]}]\n")
    assert load(top).spec_hash != first


# -- components, parameters, substitution -------------------------------------------

LIMB = """\
    components:
      limb:
        params:
          length: {type: float, default: 10, min: 1, max: 100}
          count: {type: int, default: 2, min: 1}
          tag: {type: str, default: x}
          flag: {type: bool, default: false}
          offset: {type: list, default: [0, 1, 2]}
        body:
          joints:
            - {name: "${prefix}root${suffix}", translate: [0, "${length / 2}", 0]}
            - forEach: i
              range: [1, "${count}"]
              item: {name: "${prefix}seg_${i}${suffix}",
                     parent: "${prefix}root${suffix}",
                     translate: ["${length * i}", 0, 0],
                     segmentScaleCompensate: "${flag}"}
          transforms:
            - {name: "${name}_${tag}_loc", translate: "${offset}"}
    """


def test_parameters_defaults_types_and_loops(tmp_path):
    top = write(tmp_path, "top.yaml", "rigc: 1\nname: top\n" + textwrap.dedent(LIMB)
                + textwrap.dedent("""\
        instances:
          - {component: limb, prefix: a_}
          - {component: limb, name: leg, suffix: _L, parent: hip,
             params: {length: 4, count: 3, tag: "t${1 + 1}", flag: true}}
        joints: [{name: hip}]
        """))
    data = expanded(top).data
    joints = {j["name"]: j for j in data["joints"]}
    assert list(joints) == ["a_root", "a_seg_1", "a_seg_2", "root_L", "seg_1_L", "seg_2_L",
                            "seg_3_L", "hip"]
    assert joints["a_root"]["translate"] == [0, 5.0, 0]  # float param, int arithmetic kept typed
    assert joints["seg_3_L"]["translate"] == [12.0, 0, 0]
    assert joints["a_seg_1"]["segmentScaleCompensate"] is False
    assert joints["seg_1_L"]["segmentScaleCompensate"] is True
    assert joints["root_L"]["parent"] == "hip" and "parent" not in joints["a_root"]
    assert [t["name"] for t in data["transforms"]] == ["limb_x_loc", "leg_t2_loc"]
    assert data["transforms"][0]["translate"] == [0, 1, 2]  # a list parameter, whole
    load(top)  # and it compiles


def test_foreach_in_items_and_nesting(tmp_path):
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        joints:
          - forEach: side
            in: [L, R]
            items:
              - {name: "a_${side}"}
              - forEach: k
                range: [1, 2]
                item: {name: "b_${side}${k}", parent: "a_${side}", translate: ["${k ** 2}", 0, 0]}
          - forEach: k
            range: [3, 2]          # empty
            item: {name: never}
          - {name: "literal_$${x}"}
        """)
    data = expanded(top).data
    names = [j["name"] for j in data["joints"]]
    assert names == ["a_L", "b_L1", "b_L2", "a_R", "b_R1", "b_R2", "literal_${x}"]
    assert data["joints"][2]["translate"] == [4, 0, 0]


@pytest.mark.parametrize("params, message, col", [
    ("{length: abc}", "parameter 'length' of component 'limb' must be a float, got str 'abc'", 40),
    ("{length: 0.5}", "is 0.5, below its minimum 1", 40),
    ("{count: 2.0}", "parameter 'count' of component 'limb' must be a int, got float 2.0", 39),
    ("{flag: 1}", "must be a bool, got int 1", 38),
    ("{lenght: 3}", "component 'limb' has no parameter 'lenght' (did you mean 'length'?)", 32),
])
def test_parameter_errors_are_located_at_the_instance(tmp_path, params, message, col):
    top = write(tmp_path, "top.yaml", "rigc: 1\nname: top\n" + textwrap.dedent(LIMB)
                + f"instances:\n  - {{component: limb, params: {params}}}\n")
    line = 2 + len(textwrap.dedent(LIMB).splitlines()) + 2
    e = error(top)
    assert message in e.message
    assert (e.mark.line, e.mark.col) == (line, col) and e.mark.via is None


def test_missing_parameter_and_unknown_component(tmp_path):
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        components:
          c: {params: {n: {type: int}}, body: {joints: [{name: "j${n}"}]}}
        instances: [{component: c}]
        """)
    assert "component 'c' needs parameter 'n' (int)" in error(top).message
    top.write_text(top.read_text().replace("{component: c}", "{component: cc}"))
    e = error(top)
    assert e.message == "unknown component 'cc' (did you mean 'c'?); known: c"
    assert e.mark == Mark(str(top), 5, 25)


NESTED = """\
    rigc: 1
    name: top
    components:
      finger:
        params:
          n: {type: int}
        body:
          joints:
            - {name: "f${n}${suffix}", parent: "${parent}", translate: [1, 0, 0], rotat: [0, 0, 0]}
      hand:
        body:
          joints:
            - {name: "hand${suffix}"}
          instances:
            - {component: finger, suffix: "${suffix}", parent: "hand${suffix}", params: {n: 1}}
    instances:
      - {component: hand, suffix: _L}
    """


def test_error_inside_nested_instances_prints_definition_and_both_instantiations(tmp_path):
    top = write(tmp_path, "top.yaml", NESTED)
    proc = rigc("build", top, "-o", tmp_path / "out")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.splitlines() == [
        f"{top}:9:79: error: joints[0] (f1_L): unknown key 'rotat' (did you mean 'rotate'?)",
        f"{top}:15:11: note: instantiated here",
        f"{top}:17:5: note: instantiated here",
    ]


def test_expression_error_in_a_component_maps_into_its_definition(tmp_path):
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        components:
          c:
            body:
              joints: [{name: "a${suffix}"}, {name: "b${suffix}"}]
              expressions: |
                b${suffix}.rx = a${suffix}.ry * 2;
                b${suffix}.ry = sine(a${suffix}.rz);
        instances:
          - {component: c, suffix: _long_suffix}
        """)
    assert error(top).format().splitlines() == [  # what the CLI prints
        f"{top}:9:25: error: unknown function 'sine' (did you mean 'sin'?)",
        f"{top}:11:5: note: instantiated here",
    ]


def test_component_cycle_and_template_errors(tmp_path):
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        components:
          a: {body: {instances: [{component: b}]}}
          b: {body: {use: [{component: a}]}}
        instances: [{component: a}]
        """)
    assert error(top).message == "component instantiates itself: a -> b -> a"
    top = write(tmp_path, "t2.yaml", """\
        rigc: 1
        name: top
        components:
          a: {params: {n: {type: int, default: 2}}, body: {joints: [{name: "j${n / 0}"}]}}
        instances: [{component: a}]
        """)
    e = error(top)
    assert e.message == "in '${n / 0}': division by zero" and e.mark.via == Mark(str(top), 5, 13)


# -- mirroring ----------------------------------------------------------------------

M4 = np.diag([-1.0, 1.0, 1.0, 1.0])  # the YZ reflection
N4 = np.diag([-1.0, -1.0, -1.0, 1.0])  # behaviour mirroring reverses all three axes

ARM = """\
    rigc: 1
    name: arms
    frames: "1:12"
    joints:
      - {name: pelvis, translate: [0, 100, 0]}
      - {name: chest, parent: pelvis, translate: [0, 30, 0]}
      - {name: spine_x, parent: pelvis, translate: [0, 30, 0], jointOrient: [0, 0, 90]}
    components:
      arm:
        params:
          upper: {type: float, default: 28}
          fore: {type: float, default: 25}
          twists: {type: int, default: 3, min: 1}
        body:
          joints:
            - {name: "clav${suffix}", translate: [2, 6, 4], jointOrient: [-6.8, 19.2, 12.1]}
            - {name: "clav_end${suffix}", parent: "clav${suffix}", translate: [15, 0, 0]}
            - {name: "shoulder${suffix}", translate: [16, 9, -1], jointOrient: [3, -7, -25]}
            - {name: "elbow${suffix}", parent: "shoulder${suffix}", translate: ["${upper}", 0, 0],
               jointOrient: [0, -12, 0]}
            - {name: "wrist${suffix}", parent: "elbow${suffix}", translate: ["${fore}", 0, 0]}
            - {name: "hand${suffix}", parent: "wrist${suffix}", translate: [8, 0, 0]}
            - {name: "half${suffix}", parent: "elbow${suffix}", translate: ["${fore}", 0, 0]}
            - {name: "rest${suffix}", parent: "elbow${suffix}", translate: ["${fore}", 0, 0]}
            - forEach: i
              range: [1, "${twists}"]
              item: {name: "twist_${i}${suffix}", parent: "elbow${suffix}",
                     translate: ["${fore * i / (twists + 1)}", 0, 0]}
            - {name: "eye${suffix}", translate: [4, 20, 6]}
          transforms:
            - {name: "pole${suffix}", type: locator, translate: [30, 120, -30]}
            - {name: "clav_pole${suffix}", type: locator, translate: [4, 18, 1]}
            - {name: "ctrl${suffix}", translate: [60, 125, 10], rotate: [10, 20, 30]}
            - {name: "look${suffix}", translate: [20, 160, 40]}
          ik:
            - {type: rotatePlane, name: "arm_ik${suffix}", startJoint: "shoulder${suffix}",
               endJoint: "wrist${suffix}", poleVector: "pole${suffix}", parent: "ctrl${suffix}",
               translate: [0, 0, 0], twist: 5}
            - {type: rotatePlane, name: "clav_ik${suffix}", startJoint: "clav${suffix}",
               endJoint: "clav_end${suffix}", poleVector: "clav_pole${suffix}",
               parent: "shoulder${suffix}", translate: [0, 0, 0]}
          constraints:
            - {type: orient, driven: "half${suffix}", targets: ["wrist${suffix}", "rest${suffix}"],
               axes: [x]}
            - {type: aim, driven: "eye${suffix}", targets: ["look${suffix}"], upVector: [0, 0, 1],
               worldUpType: vector, worldUpVector: [1, 1, 0]}
          twist:
            - {name: "fore_twist${suffix}", driver: "wrist${suffix}", falloff: linear,
               joints: [{forEach: i, range: [1, "${twists}"], item: "twist_${i}${suffix}"}]}
          expressions: |
            hand${suffix}.rotateZ = half${suffix}.rotateX * .5;
          animation:
            ctrl${suffix}.ty: {keys: [[1, 125], [12, 110]]}
            ctrl${suffix}.rz: {keys: [[1, 30], [12, 70]]}
            arm_ik${suffix}.twist: {keys: [[1, 5], [12, 40]]}
            wrist${suffix}.rx: {keys: [[1, 0], [12, 150]]}
          meshes:
            - name: "arm${suffix}"
              tube: {along: ["shoulder${suffix}", "elbow${suffix}", "wrist${suffix}",
                             "hand${suffix}"], radius: [5, 4, 3, 2.5], ringsPerSegment: 4, sides: 10}
          deformers:
            - type: skinCluster
              mesh: "arm${suffix}"
              influences: ["shoulder${suffix}", "elbow${suffix}", "wrist${suffix}", "hand${suffix}",
                           {forEach: i, range: [1, "${twists}"], item: "twist_${i}${suffix}"}]
              method: dualQuaternion
    instances:
      - {component: arm, suffix: _L, parent: PARENT, mirror: {plane: yz, replace: [_L, _R]}}
    """


def mirror_errors(program, overrides, frames):
    """Largest |W_R - M·W_L·N| over every _L transform, and the mesh mirror error.

    The meshes are rebuilt from the mirrored joints, so their vertices correspond by
    position: the match is found at rest (exact to rounding) and then checked posed.
    """
    r = program.evaluate(frames, overrides)
    rest = program.evaluate([1.0])
    worst = 0.0
    for name in program.transforms:
        if name.endswith("_L"):
            L, R = r.matrices[name], r.matrices[name[:-2] + "_R"]
            if "_ik" in name:  # IK handles carry positions only
                worst = max(worst, np.abs((M4 @ L)[..., :3, 3] - R[..., :3, 3]).max())
            else:
                worst = max(worst, np.abs(M4 @ L @ N4 - R).max())
    mesh_L, mesh_R = rest.meshes["arm_L"][0], rest.meshes["arm_R"][0]
    dist, match = cKDTree(mesh_R).query(mesh_L * [-1, 1, 1])
    assert dist.max() < 1e-9 and len(set(match)) == len(mesh_L)
    mesh = np.abs(r.meshes["arm_L"] * [-1, 1, 1] - r.meshes["arm_R"][:, match]).max()
    return worst, mesh


@pytest.mark.parametrize("parent", ["chest", "spine_x"])
def test_mirrored_rig_posed_with_mirrored_values_is_the_mirror_image(tmp_path, parent):
    """spine_x has X up (not symmetric about the plane): roots use G = W^-1 M W."""
    top = write(tmp_path, "arms.yaml", ARM.replace("PARENT", parent))
    program = load(top)
    pose_L = {"shoulder_L.rotateZ": 25, "clav_L.rotateY": 8, "ctrl_L.translateX": 55,
              "elbow_L.rotateY": -30}
    # mirrored values: rotations the same, translate x of a root control negated
    pose = {**pose_L, **{k.replace("_L", "_R"): v for k, v in pose_L.items()}}
    pose["ctrl_R.translateX"] = -55
    worst, mesh = mirror_errors(program, pose, np.arange(1.0, 13.0))
    assert worst < 1e-9 and mesh < 1e-9
    # the IK really moved the arm away from its rest pose
    moved = program.evaluate([12.0], pose).matrices["wrist_R"][0] - \
        program.evaluate([1.0]).matrices["wrist_R"][0]
    assert np.abs(moved[:3, 3]).max() > 5


def test_behaviour_mirror_channels_closed_form(tmp_path):
    """The derived rules: children keep rotations and negate translate; a root under a
    symmetric parent gets (-tx, ty, tz) and jointOrient' = Rx(180°)·JO."""
    top = write(tmp_path, "arms.yaml", ARM.replace("PARENT", "chest"))
    joints = {j["name"]: j for j in expanded(top).data["joints"]}
    assert joints["elbow_R"]["translate"] == [-28.0, 0, 0]
    assert joints["elbow_R"]["jointOrient"] == [0, -12, 0]
    assert joints["clav_R"]["translate"] == [-2, 6, 4]
    jo = Rotation.from_euler("xyz", joints["clav_R"]["jointOrient"], degrees=True).as_matrix()
    expected = np.diag([1.0, -1, -1]) @ Rotation.from_euler(
        "xyz", [-6.8, 19.2, 12.1], degrees=True).as_matrix()
    np.testing.assert_allclose(jo, expected, atol=1e-12)
    ik = {h["name"]: h for h in expanded(top).data["ik"]}
    assert ik["arm_ik_R"]["twist"] == -5   # two bones: the roll turns the other way
    assert ik["clav_ik_R"]["twist"] == 180  # one bone with a pole: Y aims away from it
    aim = expanded(top).data["constraints"][3]
    assert aim["upVector"] == [0, 0, -1] and aim["aimVector"] == [-1, 0, 0]  # driven frame
    assert aim["worldUpVector"] == [-1, 1, 0]
    anim = expanded(top).data["animation"]
    assert anim["ctrl_R.rz"]["keys"] == [[1, -30], [12, -70]]
    assert anim["ctrl_R.ty"]["keys"] == [[1, 125], [12, 110]]
    assert anim["arm_ik_R.twist"]["keys"] == [[1, -5], [12, -40]]


def test_mirror_refusals_are_located(tmp_path):
    top = write(tmp_path, "top.yaml", """\
        rigc: 1
        name: top
        components:
          c:
            body:
              joints: [{name: "j${suffix}"}, {name: centre}]
        instances:
          - {component: c, suffix: _L, mirror: true}
        """)
    e = error(top)
    assert e.message.startswith("the mirrored copy of 'centre' would have the same name")
    assert e.mark.line == 6 and e.mark.via == Mark(str(top), 8, 5)
    write(tmp_path, "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    top.write_text(top.read_text().replace(", {name: centre}", "").replace(
        "joints:", 'meshes: [{name: "m${suffix}", file: m.obj}]\n      joints:'))
    assert "a mesh file cannot be mirrored yet" in error(top).message
    top.write_text(top.read_text().replace('meshes: [{name: "m${suffix}", file: m.obj}]\n', "")
                   .replace('{name: "j${suffix}"}', '{name: "j${suffix}", position: [1, 0, 0]}'))
    e = error(top)
    assert e.message.startswith("cannot mirror joint 'j_R': position is not mirrored yet")


# -- --expand ---------------------------------------------------------------------

def test_expand_output_round_trips(tmp_path):
    top = write(tmp_path, "arms.yaml", ARM.replace("PARENT", "spine_x"))
    proc = rigc("build", top, "--expand")
    assert proc.returncode == 0, proc.stderr
    assert "components" not in proc.stdout and "${" not in proc.stdout
    flat = tmp_path / "arms_expanded.yaml"
    flat.write_text(proc.stdout)
    assert not (tmp_path / "out").exists()
    a, b = load(top), load(flat)
    frames = np.array([1.0, 4.5, 12.0])
    pose = {"shoulder_R.rotateZ": 20, "ctrl_L.tx": 50}
    ra, rb = a.evaluate(frames, pose), b.evaluate(frames, pose)
    for mesh in ra.meshes:
        np.testing.assert_array_equal(ra.meshes[mesh], rb.meshes[mesh])
    for node in ra.matrices:
        np.testing.assert_array_equal(ra.matrices[node], rb.matrices[node])
    assert a.summary == b.summary


def test_plain_specs_are_not_touched():
    path = Path(__file__).resolve().parent.parent / "specs" / "arm_fk.yaml"
    doc = load_yaml_file(path)
    assert expand_document(doc, path) is doc


def test_mirrored_muscle_is_the_mirror_image_vertex_for_vertex(tmp_path):
    top = write(tmp_path, "m.yaml", """\
        rigc: 1
        name: m
        joints: [{name: chest, translate: [0, 130, 0]}]
        components:
          arm:
            body:
              joints:
                - {name: "shoulder${suffix}", translate: [10, 10, 0], jointOrient: [0, 10, -20]}
                - {name: "elbow${suffix}", parent: "shoulder${suffix}", translate: [30, 0, 0]}
                - {name: "wrist${suffix}", parent: "elbow${suffix}", translate: [26, 0, 0]}
              muscles:
                - name: "bicep${suffix}"
                  tessellation: {u: 6, v: 8}
                  sections:
                    - {parent: "shoulder${suffix}", translate: [6, 0, 2.2], circle: {radius: 1.2}}
                    - {parent: "shoulder${suffix}", translate: [17, 0, 2.1], rotate: [0, 10, 0],
                       points: [[0, 1, 0], [0, 0, 1.5], [0, -1, 0], [0, 0, -1], [0, 0.5, -0.5]]}
                    - {parent: "elbow${suffix}", translate: [5, 0, 1.6], circle: {radius: 0.9}}
              meshes:
                - {name: "arm${suffix}", tube: {along: ["shoulder${suffix}", "elbow${suffix}",
                                                        "wrist${suffix}"], radius: 4}}
              deformers:
                - {type: skinCluster, mesh: "arm${suffix}", influences: ["shoulder${suffix}",
                   "elbow${suffix}", "wrist${suffix}", "bicep${suffix}"]}
        instances: [{component: arm, suffix: _L, parent: chest, mirror: true}]
        """)
    program = load(top)
    pose = {f"elbow{s}.rotateY": -100 for s in ("_L", "_R")} | {
        f"shoulder{s}.rotateZ": 30 for s in ("_L", "_R")}
    r, rest = program.evaluate([1.0, 2.0], pose), program.evaluate([1.0])
    np.testing.assert_allclose(r.meshes["bicep_L_mesh"] * [-1, 1, 1], r.meshes["bicep_R_mesh"],
                               rtol=0, atol=1e-9)
    assert np.abs(r.meshes["bicep_L_mesh"][1] - rest.meshes["bicep_L_mesh"][0]).max() > 1
    dist, match = cKDTree(rest.meshes["arm_R"][0]).query(rest.meshes["arm_L"][0] * [-1, 1, 1])
    assert dist.max() < 1e-9
    np.testing.assert_allclose(r.meshes["arm_L"] * [-1, 1, 1], r.meshes["arm_R"][:, match],
                               rtol=0, atol=1e-9)
