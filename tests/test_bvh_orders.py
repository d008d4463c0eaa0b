"""A hand-written BVH (tests/data/bvh/orders.bvh: ZXY and YXZ channel orders, offsets
that are not whole numbers, angles near gimbal lock and past 90°) layered onto a rig of
the same joints: every joint's world matrix equals BVH forward kinematics written out by
hand (rotation matrices from cos/sin) to 1e-9."""

from __future__ import annotations

from math import cos, radians, sin
from pathlib import Path

import numpy as np

from rigc.api import load

BVH = Path(__file__).parent / "data" / "bvh" / "orders.bvh"

# The rig: the BVH's joints, each translated by its BVH offset, no orients (rest world
# rotations are the identity, so a BVH joint's world rotation is the rig joint's).
RIG = """rigc: 1
name: orders
fps: 25
frames: "0:3"
joints:
  - {name: hips, translate: [1.5, 90.25, -2.0]}
  - {name: spine, parent: hips, translate: [0.3, 12.7, 1.1], rotateOrder: zxy}
  - {name: head, parent: spine, translate: [-0.4, 8.9, 0.6]}
  - {name: leg, parent: hips, translate: [7.1, -3.3, 0.2], rotateOrder: yxz}
"""

OFFSETS = {"spine": (0.3, 12.7, 1.1), "head": (-0.4, 8.9, 0.6), "leg": (7.1, -3.3, 0.2)}
PARENT = {"spine": "hips", "head": "spine", "leg": "hips"}
ORDER = {"hips": "zxy", "spine": "yxz", "head": "zxy", "leg": "yxz"}  # as the file lists them


def rx(deg):
    c, s = cos(radians(deg)), sin(radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(deg):
    c, s = cos(radians(deg)), sin(radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(deg):
    c, s = cos(radians(deg)), sin(radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


AXIS = {"x": rx, "y": ry, "z": rz}


def closed_form(line: list[float]) -> dict[str, np.ndarray]:
    """World 4x4 of each joint for one motion line: W = W_parent · [R | offset], where R is
    the joint's channel rotations multiplied in the order listed (rotations about the
    joint's own moving axes), the root's translation its position channels."""
    values = {"hips": line[3:6], "spine": line[6:9], "head": line[9:12], "leg": line[12:15]}
    world = {}
    for name in ("hips", "spine", "head", "leg"):
        a, b, c = (AXIS[axis] for axis in ORDER[name])
        local = np.eye(4)
        local[:3, :3] = a(values[name][0]) @ b(values[name][1]) @ c(values[name][2])
        local[:3, 3] = line[0:3] if name == "hips" else OFFSETS[name]
        world[name] = local if name == "hips" else world[PARENT[name]] @ local
    return world


def test_bvh_channel_orders_give_the_closed_form_world_matrices(tmp_path):
    spec = tmp_path / "orders.yaml"
    spec.write_text(RIG)
    lines = BVH.read_text().split("Frame Time: 0.04\n")[1].strip().splitlines()
    motion = [[float(x) for x in ln.split()] for ln in lines]
    got = load(spec, anim=BVH).evaluate([0.0, 1.0, 2.0, 3.0]).matrices  # frame k at k · 0.04 s
    for k, line in enumerate(motion):
        expect = closed_form(line)
        for name, m in expect.items():
            np.testing.assert_allclose(got[name][k], m, rtol=0, atol=1e-9, err_msg=f"{name} {k}")


def test_bvh_numbers_are_read_in_float64():
    """bvhio keeps them in float32 (an offset of 12.7 becomes 12.699999809...)."""
    from rigc.io.bvh import read_bvh

    motion = read_bvh(BVH)
    assert motion.names == ["hips", "spine", "head", "leg"]
    assert motion.offsets[1].tolist() == [0.3, 12.7, 1.1]
    np.testing.assert_allclose(motion.rotations[1, 1], ry(17.1) @ rx(41.3) @ rz(-8.6), atol=1e-15)
