"""Blend shapes (issue 6): full and sparse targets, inbetweens, order, drivers, errors."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import rigc, spec
from rigc.errors import SpecError
from rigc.kernels.blendshape import inbetween_coefficients
from rigc.kernels.procedural import grid

REST = grid((4, 2), (4, 2), "xz", (0, 0, 0))  # 15 vertices
V = len(REST.vertices)


def write_obj(path, vertices, faces=REST.faces) -> None:
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices]
    path.write_text("\n".join(lines + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]) + "\n")


def shape(seed: int) -> np.ndarray:
    return REST.vertices + np.random.default_rng(seed).normal(size=(V, 3))


MESH = """
meshes:
  - {name: m, grid: {size: [4, 2], divisions: [4, 2]}}
"""


def rig(tmp_path, *parts: str):
    """Compile a spec made of separately indented parts."""
    return spec(tmp_path, "".join(textwrap.dedent(part) for part in parts))


def test_full_shape_and_sparse_targets_add_their_weighted_deltas(tmp_path):
    write_obj(tmp_path / "a.obj", shape(1))
    np.savez(tmp_path / "dense.npz", delta=np.full((V, 3), 0.5))
    np.savez(tmp_path / "sparse.npz", index=np.array([2, 9]), delta=np.array([[1, 2, 3], [4, 5, 6.0]]))
    p = rig(tmp_path, MESH, """
        deformers:
          - type: blendShape
            name: bs
            mesh: m
            targets:
              - {name: a, file: a.obj}
              - {name: b, deltas: [[3, 0, 1, 0], [7, 2, 0, -1]], weight: 0.25}
              - {name: c, deltas: {file: dense.npz}}
              - {name: d, deltas: {file: sparse.npz}}
        animation:
          bs.a: {keys: [[1, 0], [11, 1]], tangents: linear}
        """)
    frames = np.array([1.0, 3.5, 11.0, 16.0])
    out = p.evaluate(frames, {"bs.c": -2.0, "bs.d": 0.5}).meshes["m"]
    wa = np.clip((frames - 1) / 10, 0, 1)
    expected = REST.vertices + wa[:, None, None] * (shape(1) - REST.vertices)
    expected[:, 3] += 0.25 * np.array([0, 1, 0])
    expected[:, 7] += 0.25 * np.array([2, 0, -1])
    expected += -2.0 * 0.5
    expected[:, 2] += 0.5 * np.array([1, 2, 3])
    expected[:, 9] += 0.5 * np.array([4, 5, 6])
    np.testing.assert_allclose(out, expected, atol=1e-12)


def test_inbetweens_interpolate_piecewise_and_extrapolate(tmp_path):
    half, full = shape(2), shape(3)
    write_obj(tmp_path / "half.obj", half)
    write_obj(tmp_path / "full.obj", full)
    p = rig(tmp_path, MESH, """
        deformers:
          - type: blendShape
            name: bs
            mesh: m
            targets:
              - {name: t, file: full.obj, inbetweens: [{weight: 0.5, file: half.obj}]}
        """)
    dh, df = half - REST.vertices, full - REST.vertices
    by_hand = {0.25: 0.5 * dh, 0.5: dh, 0.75: 0.5 * dh + 0.5 * df, 1.0: df,
               1.5: df + (df - dh), -0.5: -dh, 0.0: 0 * dh}
    for w, delta in by_hand.items():
        out = p.evaluate([1], {"bs.t": w}).meshes["m"][0]
        np.testing.assert_allclose(out, REST.vertices + delta, atol=1e-12, err_msg=str(w))


def test_blend_shapes_stack_in_order_before_the_skin_in_bind_space(tmp_path):
    p = rig(tmp_path, """
        joints:
          - {name: j, translate: [1, 2, 3]}
        """, MESH, """
        deformers:
          - {type: blendShape, name: first, mesh: m, targets: [{name: up, deltas: [[0, 0, 1, 0]]}]}
          - {type: blendShape, name: second, mesh: m, envelope: 0.5,
             targets: [{name: side, deltas: [[0, 1, 0, 0], [1, 0, 0, 2]]}]}
          - {type: skinCluster, mesh: m, influences: [j], weights: {j: 1.0}}
        """)
    out = p.evaluate([1], {"first.up": 2, "second.side": 1, "j.rotateY": 90,
                           "j.translateX": 5}).meshes["m"][0]
    bind = REST.vertices.copy()
    bind[0] += [0.5, 2, 0]
    bind[1] += [0, 0, 1]
    rot = Rotation.from_euler("xyz", [0, 90, 0], degrees=True).as_matrix()
    expected = (bind - [1, 2, 3]) @ rot.T + [5, 2, 3]  # bind pose at (1,2,3), posed at (5,2,3)
    np.testing.assert_allclose(out, expected, atol=1e-12)


def test_weights_are_driven_by_expressions_and_driven_keys(tmp_path):
    p = rig(tmp_path, """
        joints:
          - {name: j}
        """, MESH, """
        deformers:
          - type: blendShape
            name: bs
            mesh: m
            targets:
              - {name: e, deltas: [[0, 1, 0, 0]]}
              - {name: k, deltas: [[1, 0, 1, 0]]}
        expressions: |
          bs.e = j.translateX * 2;
        drivenKeys:
          - driven: bs.k
            curves: [{driver: j.rotateZ, keys: [[0, 0], [90, 1]], tangents: linear}]
        """)
    out = p.evaluate([1], {"j.translateX": 0.25, "j.rotateZ": 30}).meshes["m"][0]
    np.testing.assert_allclose(out[0] - REST.vertices[0], [0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(out[1] - REST.vertices[1], [0, 1 / 3, 0], atol=1e-12)


def test_coefficients_match_linear_interpolation_inside_the_knots():
    knots = np.array([-1.0, 0.4, 1.0])
    w = np.linspace(-1, 1, 41)
    coeffs = inbetween_coefficients(w, knots)
    xs = np.array([-1.0, 0.0, 0.4, 1.0])
    for k, column in zip([0, 2, 3], coeffs.T):
        np.testing.assert_allclose(column, np.interp(w, xs, np.eye(4)[k]), atol=1e-15)


def test_a_vertex_count_mismatch_names_the_target_and_the_mesh(tmp_path):
    small = grid((1, 1), (1, 1), "xz", (0, 0, 0))
    write_obj(tmp_path / "small.obj", small.vertices, small.faces)
    (tmp_path / "t.yaml").write_text("rigc: 1\nname: t\n" + MESH.strip() + """
deformers:
  - {type: blendShape, mesh: m, targets: [{name: s, file: small.obj}]}
""")
    proc = rigc("build", tmp_path / "t.yaml", "-o", tmp_path / "out")
    assert proc.returncode == 2
    assert "'small.obj' has 4 vertices but mesh 'm' has 15" in proc.stderr
    assert "t.yaml:6:" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("body,message", [
    ("targets: [{name: a, deltas: [[15, 1, 0, 0]]}]", "vertex 15 is out of range"),
    ("targets: [{name: a, deltas: [[2, 1, 0, 0], [2, 0, 1, 0]]}]", "vertex 2 is listed twice"),
    ("targets: [{name: envelope, deltas: [[2, 1, 0, 0]]}]", "reserved"),
    ("targets: [{name: a}]", "needs 'file', 'deltas' or 'inbetweens'"),
    ("targets: [{name: a, deltas: [[1, 1, 0, 0]], inbetweens: [{weight: 1, deltas: [[1, 0, 0, 0]]}]}]",
     "two shapes at the same weight"),
    ("targets: [{name: a, deltas: {file: missing.npz}}]", "not found"),
])
def test_bad_targets_are_located_errors(tmp_path, body, message):
    with pytest.raises(SpecError, match=message):
        rig(tmp_path, MESH, f"""
            deformers:
              - {{type: blendShape, mesh: m, {body}}}
            """)


def test_a_blend_shape_after_the_skin_cluster_is_an_error(tmp_path):
    with pytest.raises(SpecError, match="comes after skinCluster m_skinCluster"):
        rig(tmp_path, """
            joints: [{name: j}]
            """, MESH, """
            deformers:
              - {type: skinCluster, mesh: m, influences: [j], weights: {j: 1.0}}
              - {type: blendShape, mesh: m, targets: [{name: a, deltas: [[0, 1, 0, 0]]}]}
            """)


def test_op_coefficients_of_plain_and_inbetween_targets_in_one_op():
    """Plain targets (one shape at 1) take their weight as it is, inbetweens the hat
    functions (by hand here: weight 0.25 is halfway from the base to the 0.5 shape; 0.75
    halfway between the 0.5 and 1 shapes), all times the envelope."""
    from rigc.ops.blend_shape import BlendShapeOp

    op = BlendShapeOp(label="b", inputs=("p", "env", "w0", "w1", "w2"), outputs=("o",),
                      origin=("", 0, 0), index=np.arange(4), delta=np.ones((4, 3)),
                      ptr=np.arange(5), knots=np.array([1.0, 0.5, 1.0, 1.0]),
                      target_ptr=np.array([0, 1, 3, 4]), vertex_count=4,
                      target_names=["a", "b", "c"])
    env = {"env": np.array([2.0]), "w0": np.array([0.3, -0.4]), "w1": np.array([0.25, 0.75]),
           "w2": np.array([1.5])}
    expected = 2.0 * np.array([[0.3, 0.5, 0.0, 1.5], [-0.4, 0.5, 0.5, 1.5]])
    np.testing.assert_allclose(op.coefficients(env), expected, rtol=0, atol=1e-15)
