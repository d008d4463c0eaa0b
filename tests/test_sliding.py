"""Skin sliding: exact closest points, bind distance kept, smoother tangential motion,
the bone proxy's geometry, errors, and simulation consistency."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import forget_simulations, spec
from rigc.errors import SpecError
from rigc.kernels import flesh, procedural
from rigc.nodes.sliding import BoneProxyOp, SlidingOp


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))


def distance_to_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray):
    """Brute force with trimesh's point-triangle closest points: (distance, closest)."""
    tri = vertices[faces]
    n, m = len(points), len(tri)
    p = np.repeat(points, m, axis=0)
    c = trimesh.triangles.closest_point(np.tile(tri, (n, 1, 1)), p).reshape(n, m, 3)
    d = np.linalg.norm(c - points[:, None], axis=-1)
    j = d.argmin(axis=1)
    return d[np.arange(n), j], c[np.arange(n), j]


def test_closest_points_are_exact():
    cap = procedural.capsule(2.0, 6.0, "x", rings=5, sides=10)
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(300, 3)) * [6, 3, 3] + [0, 0, 0]
    pts[:20] = cap.vertices[:20] + 1e-9  # on the surface, at vertices
    c, tri, bary = flesh.closest_on_mesh(pts, cap.vertices, cap.faces, candidates=4)
    dist, _ = distance_to_mesh(pts, cap.vertices, cap.faces)
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), dist, atol=1e-9)
    corners = cap.vertices[cap.faces[tri]]
    np.testing.assert_allclose(np.einsum("nk,nki->ni", bary, corners), c, atol=1e-9)
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(axis=1), 1)


ARM = """
    fps: 24
    frames: "1:48"
    joints:
      - {{name: shoulder, translate: [0, 140, 0]}}
      - {{name: elbow, parent: shoulder, translate: [30, 0, 0]}}
      - {{name: wrist, parent: elbow, translate: [26, 0, 0]}}
    transforms:
      - {{name: mid, type: locator, parent: shoulder, translate: [15, 0, 0]}}
    meshes:
      - name: arm
        tube: {{along: [shoulder, elbow, wrist], radius: [5, 4.5, 3.5], ringsPerSegment: 8,
               sides: 12, caps: true}}
      {extra_mesh}
    deformers:
      - {{type: skinCluster, mesh: arm, influences: [shoulder, elbow, wrist]}}
      {extra_deformer}
      - type: skinSliding
        name: slide
        mesh: arm
        surface: {surface}
        weights: {{falloff: {{node: mid, radius: 12, inner: 8}}}}
        relaxTime: {relax}
      {after}
    animation:
      elbow.rotateZ:
        keys: [[1, 0], [4, 40], [7, 10], [10, 60], [13, 0], [16, 70], [19, 20], [22, 80], [25, 0]]
        tangents: linear
        infinity: cycle
"""


def arm(tmp_path, surface="{bone: shoulder, radius: 3}", relax=0.1, extra_mesh="",
        extra_deformer="", after=""):
    return spec(tmp_path, ARM.format(surface=surface, relax=relax, extra_mesh=extra_mesh,
                                     extra_deformer=extra_deformer, after=after))


def sliding(p):
    op = next(o for o in p.ops if isinstance(o, SlidingOp))
    return op, op.region[op.weights >= 1.0 - 1e-12]


def proxy_points(p, frames):
    op = next(o for o in p.ops if isinstance(o, BoneProxyOp))
    return np.broadcast_to(p.evaluate_slots(frames, op.outputs, {})[op.outputs[0]],
                           (len(frames), len(op.local), 3))


def test_bind_distance_to_a_bone_proxy_is_kept(tmp_path):
    p = arm(tmp_path)
    op, full = sliding(p)
    frames = np.arange(1.0, 49.0)
    out = p.evaluate(frames).meshes["arm"]
    surface = proxy_points(p, frames)
    bind, _ = distance_to_mesh(out[0, full], surface[0], op.faces)
    assert len(full) >= 24 and bind.min() > 1.0
    for k in range(0, len(frames), 3):
        d, _ = distance_to_mesh(out[k, full], surface[k], op.faces)
        np.testing.assert_allclose(d, bind, atol=1e-3 * 1e-3)  # 1e-3 of a cm, well inside
    assert np.abs(out - p.evaluate(frames, {"slide.envelope": 0}).meshes["arm"]).max() > 0.2


def test_bind_distance_to_a_mesh_surface_is_kept(tmp_path):
    p = arm(tmp_path, surface="{mesh: bone}",
            extra_mesh="- {name: bone, capsule: {radius: 3, length: 30, center: [15, 140, 0], "
                       "rings: 6, sides: 10}}",
            extra_deformer="- {type: skinCluster, mesh: bone, influences: [shoulder]}")
    op, full = sliding(p)
    frames = np.arange(1.0, 49.0, 4.0)
    res = p.evaluate(frames).meshes
    bind, _ = distance_to_mesh(res["arm"][0, full], res["bone"][0], op.faces)
    for k in range(len(frames)):
        d, _ = distance_to_mesh(res["arm"][k, full], res["bone"][k], op.faces)
        np.testing.assert_allclose(d, bind, atol=1e-6)


def tangential_second_difference(points: np.ndarray) -> float:
    """Sum over frames and vertices of |second difference| tangent to the proxy's cylinder
    (the shoulder does not move: radial directions from the bone axis y = 140, z = 0)."""
    d2 = points[2:] - 2 * points[1:-1] + points[:-2]
    radial = points[1:-1] * [0, 1, 1] - [0, 140, 0]
    n = radial / np.linalg.norm(radial, axis=-1, keepdims=True)
    tangential = d2 - (d2 * n).sum(-1, keepdims=True) * n
    return float(np.linalg.norm(tangential, axis=-1).sum())


def test_tangential_motion_is_smoother_than_the_goal(tmp_path):
    p = arm(tmp_path, relax=0.15)
    _, full = sliding(p)
    frames = np.arange(1.0, 49.0)
    slid = p.evaluate(frames).meshes["arm"][:, full]
    goal = p.evaluate(frames, {"slide.envelope": 0}).meshes["arm"][:, full]
    s, g = tangential_second_difference(slid), tangential_second_difference(goal)
    assert g > 1.0 and s < 0.6 * g, (s, g)


def test_zero_relax_time_projects_the_goal_along_the_normal(tmp_path):
    p = arm(tmp_path, relax=0)
    op, full = sliding(p)
    frames = np.array([1.0, 10.0, 22.0])
    out = p.evaluate(frames).meshes["arm"][:, full]
    goal = p.evaluate(frames, {"slide.envelope": 0}).meshes["arm"][:, full]
    surface = proxy_points(p, frames)
    bind, _ = distance_to_mesh(out[0], surface[0], op.faces)
    for k in range(len(frames)):
        d, c = distance_to_mesh(goal[k], surface[k], op.faces)
        normal = (goal[k] - c) / d[:, None]
        np.testing.assert_allclose(out[k], c + bind[:, None] * normal, atol=1e-6)


def segment_distance(points, a, b):
    ab = b - a
    t = np.clip(((points - a) @ ab) / (ab @ ab), 0, 1)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def test_bone_proxy_follows_and_stretches_with_its_bone(tmp_path):
    p = spec(tmp_path, """
        joints:
          - {name: a, translate: [1, 2, 3], rotate: [10, 20, 30]}
          - {name: b, parent: a, translate: [12, 0, 0]}
        meshes: [{name: m, capsule: {radius: 5, length: 14, center: [6, 0, 0]}}]
        deformers:
          - {type: skinCluster, mesh: m, influences: [a]}
          - {type: skinSliding, name: s, mesh: m, surface: {bone: a, radius: 2.5, sides: 8}}
        """)
    frames = np.array([1.0])
    for sets in ({}, {"a.rotateY": 70, "b.translateX": 20, "b.translateY": 4}):
        slots = {k if "." not in k else p.resolve_override(k): v for k, v in sets.items()}
        op = next(o for o in p.ops if isinstance(o, BoneProxyOp))
        env = p.evaluate_slots(frames, op.outputs + op.inputs, slots)
        a, b = env[op.inputs[0]][0, :3, 3], env[op.inputs[1]][0, :3, 3]
        pts = env[op.outputs[0]][0]
        np.testing.assert_allclose(segment_distance(pts, a, b), 2.5, atol=1e-9)
        along = (pts - a) @ (b - a) / np.linalg.norm(b - a)
        assert along.min() == pytest.approx(-2.5) and along.max() == pytest.approx(
            np.linalg.norm(b - a) + 2.5)


def test_stacked_simulations_pose_equals_batch(tmp_path):
    """Sliding then a jiggle on the same mesh: two stateful ops, one feeding the other."""
    p = arm(tmp_path, after="- {type: jiggle, mesh: arm, stiffness: 300, damping: 5}")
    batch = p.evaluate(np.arange(1.0, 30.0)).meshes["arm"]
    forget_simulations(p)
    single = p.evaluate([23.0]).meshes["arm"]
    np.testing.assert_array_equal(single[0], batch[22])
    forget_simulations(p)
    frac = p.evaluate([22.5]).meshes["arm"][0]
    goal = p.evaluate([22.5], {"slide.envelope": 0, "arm_jiggle.envelope": 0}).meshes["arm"][0]
    assert np.isfinite(frac).all() and np.abs(frac - goal).max() > 0


@pytest.mark.parametrize("surface,extra,message", [
    ("{mesh: arm}", "", "cannot slide over itself"),
    ("{mesh: nope}", "", "unknown mesh 'nope'"),
    ("{bone: wrist, radius: 2}", "", "has no child"),
    ("{bone: shoulder, radius: 2, end: shoulder}", "", "zero length"),
    ("{mesh: bone}", "late", "list it after every deformer of its surface"),
])
def test_bad_sliding_specs_are_located_errors(tmp_path, surface, extra, message):
    mesh = "- {name: bone, capsule: {radius: 3, length: 30, center: [15, 140, 0]}}"
    after = "- {type: skinCluster, mesh: bone, influences: [shoulder]}" if extra else ""
    with pytest.raises(SpecError, match=message) as err:
        arm(tmp_path, surface=surface, extra_mesh=mesh, after=after)
    assert err.value.mark is not None and err.value.mark.line > 0


def test_smooth_normals_agree_across_an_edge():
    """A point on the edge shared by two triangles gets one normal from either of them."""
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    vertices, faces = np.asarray(box.vertices, float), np.asarray(box.faces)
    pairs = [(a, b) for a in range(len(faces)) for b in range(a + 1, len(faces))
             if len(set(faces[a]) & set(faces[b])) == 2]
    for a, b in pairs:
        shared = sorted(set(faces[a]) & set(faces[b]))
        point = 0.3 * vertices[shared[0]] + 0.7 * vertices[shared[1]]
        normals = []
        for t in (a, b):
            bary = np.array([[0.3 if v == shared[0] else 0.7 if v == shared[1] else 0.0
                              for v in faces[t]]])
            np.testing.assert_allclose(bary[0] @ vertices[faces[t]], point, atol=1e-12)
            normals.append(flesh.smooth_normals(vertices, faces, np.array([t]), bary)[0])
        np.testing.assert_allclose(normals[0], normals[1], atol=1e-12)
        assert abs(np.linalg.norm(normals[0]) - 1.0) < 1e-12


def test_sliding_is_continuous_in_its_input():
    """Points sliding over a box's edges and corners: perturbing every closest-point query
    by 1e-11 moves the result by about that much, not by a jump between faces."""
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    surface, faces = np.asarray(box.vertices, float), np.asarray(box.faces)
    rng = np.random.default_rng(5)
    start = rng.normal(size=(200, 3))
    start = 1.3 * start / np.abs(start).max(axis=1, keepdims=True)  # just outside the box
    path = start[None] + np.linspace(0.0, 1.0, 12)[:, None, None] * rng.normal(0, 0.4, (1, 200, 3))
    kernel = flesh.SlideKernel(faces=faces, substeps=3, alpha=0.4, region=np.arange(200))
    runs = []
    for noise in (0.0, 1e-11):
        closest = flesh.closest_on_mesh
        local = np.random.default_rng(1)

        def perturbed(points, v, f, candidates=8, _c=closest, _n=noise):
            return _c(points + local.normal(0.0, _n, points.shape), v, f, candidates)

        flesh.closest_on_mesh = perturbed
        try:
            state = kernel.initial(path[0], surface)
            out, _ = kernel.advance(state, path, np.repeat(surface[None], 12, axis=0))
        finally:
            flesh.closest_on_mesh = closest
        runs.append(out.astype(np.float64) + path)
    assert np.abs(runs[1] - runs[0]).max() < 1e-6
