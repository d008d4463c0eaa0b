"""Rest-pose world matrices (rigc.compile.hierarchy): the batched computation gives, bit
for bit, what local_matrix and compose give node by node (the computation it replaced,
written out here again); an IK handle placed on its end joint moves itself and what hangs
below it, and nothing else."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rigc.compile.compiler as compiler
from helpers import spec
from rigc.compile.builder import Builder, NodeInfo
from rigc.compile.hierarchy import CHANNELS, refresh_rest_world, resolve_hierarchy, transform_attrs
from rigc.kernels.xform import compose, local_matrix

ORDERS = ("xyz", "yzx", "zxy", "xzy", "yxz", "zyx")


def reference(b: Builder, order: list[str]) -> dict[str, np.ndarray]:
    """One local_matrix and one compose per node, parents first."""
    def vec(n: NodeInfo, v: str) -> np.ndarray:
        return np.array([n.attrs[c].default for c in CHANNELS[v]], dtype=np.float64)

    out: dict[str, np.ndarray] = {}
    for name in order:
        n = b.nodes[name]
        jo = vec(n, "jointOrient") if "jointOrientX" in n.attrs else None
        ips = vec(b.nodes[n.parent], "scale") \
            if n.segment_scale_compensate and n.parent is not None else None
        local = local_matrix(vec(n, "translate"), vec(n, "rotate"), vec(n, "scale"),
                             n.rotate_order, jo, vec(n, "rotateAxis"), ips)
        out[name] = compose(out[n.parent] if n.parent is not None else None, local)
    return out


def assert_same_bits(got: dict, expected: dict) -> None:
    assert list(got) == list(expected)
    for name, m in expected.items():
        g = np.asarray(got[name])
        assert g.shape == m.shape == (4, 4), name
        assert np.abs(g - m).max() == 0, name
        assert np.array_equal(g.view(np.uint64), m.view(np.uint64)), name  # signed zeros too


def _vec(rng, zero_p: float, scale: float, ones: bool = False) -> tuple[float, float, float]:
    """A random channel vector: sometimes exactly neutral (with a -0.0 at times)."""
    if rng.random() < zero_p:
        base = [1.0, 1.0, 1.0] if ones else [0.0, -0.0 if rng.random() < 0.5 else 0.0, 0.0]
        return tuple(base)
    return tuple(float(v) for v in rng.normal(size=3) * scale + (1.0 if ones else 0.0))


def random_builder(seed: int, count: int = 300) -> Builder:
    """Joints and transforms in random order: several roots, every rotate order, zero
    and nonzero joint orient and rotate axis, segment scale compensation on and off."""
    rng = np.random.default_rng(seed)
    b = Builder(None, None, Path("."))
    parents = [None if i == 0 or rng.random() < 0.05 else f"n{int(rng.integers(0, i))}"
               for i in range(count)]
    for i in rng.permutation(count):
        joint = rng.random() < 0.7
        values = {"translate": _vec(rng, 0.1, 3.0), "rotate": _vec(rng, 0.2, 60.0),
                  "scale": _vec(rng, 0.6, 0.3, ones=True), "rotateAxis": _vec(rng, 0.7, 30.0)}
        if joint:
            values["jointOrient"] = _vec(rng, 0.5, 40.0)
        attrs, aliases = transform_attrs(values)
        b.add_node(NodeInfo(name=f"n{i}", kind="joint" if joint else "transform", mark=None,
                            attrs=attrs, aliases=aliases, parent=parents[i], is_transform=True,
                            rotate_order=ORDERS[int(rng.integers(0, 6))],
                            segment_scale_compensate=joint and rng.random() < 0.6,
                            extra_marks={"parent": None}))
    return b


@pytest.mark.parametrize("seed", range(4))
def test_rest_world_is_bit_for_bit_the_per_node_computation(seed):
    b = random_builder(seed)
    order = resolve_hierarchy(b)
    assert sorted(order) == sorted(b.nodes)
    assert_same_bits(b.rest_world, reference(b, order))


def test_rest_world_closed_form():
    """Scale 2 at the root, compensated below: the child sits 2 units out, unscaled;
    a joint orient of 90 about Z turns its child's offset onto Y."""
    b = Builder(None, None, Path("."))
    for name, parent, values, ssc in (
            ("root", None, {"scale": (2.0, 2.0, 2.0)}, False),
            ("mid", "root", {"translate": (1.0, 0.0, 0.0), "jointOrient": (0.0, 0.0, 90.0)}, True),
            ("tip", "mid", {"translate": (3.0, 0.0, 0.0), "jointOrient": (0.0, 0.0, 0.0)}, True)):
        full = {"translate": (0.0, 0.0, 0.0), "rotate": (0.0, 0.0, 0.0), "scale": (1.0, 1.0, 1.0),
                "rotateAxis": (0.0, 0.0, 0.0)} | values
        attrs, aliases = transform_attrs(full)
        b.add_node(NodeInfo(name=name, kind="joint", mark=None, attrs=attrs, aliases=aliases,
                            parent=parent, is_transform=True, segment_scale_compensate=ssc,
                            extra_marks={"parent": None}))
    resolve_hierarchy(b)
    np.testing.assert_allclose(b.rest_world["mid"][:3, 3], [2.0, 0.0, 0.0])
    np.testing.assert_allclose(b.rest_world["mid"][:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]],
                               atol=1e-15)
    np.testing.assert_allclose(b.rest_world["tip"][:3, 3], [2.0, 3.0, 0.0], atol=1e-15)


def test_refresh_recomputes_the_subtree_only():
    b = random_builder(7)
    order = resolve_hierarchy(b)
    children = {}
    for name in order:
        children.setdefault(b.nodes[name].parent, []).append(name)
    moved = max((n for n in order if b.nodes[n].parent is not None),
                key=lambda n: len(children.get(n, ())))
    below = {moved}
    for name in order:
        if b.nodes[name].parent in below:
            below.add(name)
    assert len(below) > 2
    before = dict(b.rest_world)
    for c, v in zip(CHANNELS["translate"], (0.25, -7.5, 3.0)):
        b.nodes[moved].attrs[c].default = v
    refresh_rest_world(b, moved)
    assert_same_bits(b.rest_world, reference(b, order))
    for name in order:
        assert (b.rest_world[name] is before[name]) == (name not in below), name
    assert not np.array_equal(b.rest_world[moved], before[moved])


@pytest.fixture
def builders(monkeypatch):
    """The Builder of every compile in the test."""
    made = []

    class Capturing(compiler.Builder):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(compiler, "Builder", Capturing)
    return made


def test_ik_handles_placed_on_their_end_joints(tmp_path, builders):
    """Handles without `translate` sit on their end joint; a locator under one moves with
    it (by its own offset in the handle's parent's frame, the handle being unrotated)."""
    spec(tmp_path, """
        joints:
          - {name: hip, translate: [0.5, 10, -0.3], rotate: [5, 10, -80]}
          - {name: knee, parent: hip, translate: [4, 0, 0], jointOrient: [0, 0, 12]}
          - {name: ankle, parent: knee, translate: [3.5, 0, 0], jointOrient: [0, 0, -30]}
          - {name: ball, parent: ankle, translate: [1, 0, 0], rotateOrder: zxy, rotate: [0, 40, 0]}
          - {name: toe, parent: ball, translate: [1, 0, 0]}
        transforms:
          - {name: ctrl, translate: [1, 2, 3], rotate: [0, 90, 0], scale: [2, 2, 2]}
          - {name: follower, type: locator, parent: leg_ik, translate: [1, 0, 0]}
          - {name: below, type: locator, parent: follower, translate: [0, 1, 0]}
        ik:
          - {type: rotatePlane, name: leg_ik, startJoint: hip, endJoint: ankle, parent: ctrl}
          - {type: singleChain, name: toe_ik, startJoint: ball, endJoint: toe}
        """)
    b = builders[0]
    rw = b.rest_world
    np.testing.assert_allclose(rw["leg_ik"][:3, 3], rw["ankle"][:3, 3], atol=1e-12)
    np.testing.assert_allclose(rw["toe_ik"][:3, 3], rw["toe"][:3, 3], atol=1e-12)
    ctrl_linear = rw["ctrl"][:3, :3]  # Ry(90) scaled by 2: X goes to -2 Z
    np.testing.assert_allclose(ctrl_linear @ [1, 0, 0], [0, 0, -2], atol=1e-12)
    np.testing.assert_allclose(rw["follower"][:3, 3], rw["ankle"][:3, 3] + [0, 0, -2], atol=1e-12)
    np.testing.assert_allclose(rw["below"][:3, 3], rw["ankle"][:3, 3] + [0, 2, -2], atol=1e-12)
    order = [n for n in rw if b.nodes[n].is_transform]
    assert_same_bits(rw, reference(b, order))
