"""The issue-22 benchmark rig as a GLB: a skinned grid, a joint tree, a random clip.

`write_glb(path, vertices=50_000, joints=100, influences=4, frames=480)` writes a
deterministic (seeded) binary glTF, as a user would bring one into rigc with
`rigc import`:

- mesh: a `side × side` grid in the xz plane, ±1 m, with a little random height,
  in row order (spatially coherent, as real meshes are), triangulated;
- skeleton: `joints` joints in a tree (joint j's parent is (j - 1) // 3), rest
  positions scattered over the grid; a joint's rest translation is relative to
  its parent, rest rotation identity;
- skin: each vertex's `influences` nearest joints (in rest position), inverse
  squared-distance weights, normalised (what JOINTS_0 / WEIGHTS_0 hold);
- clip: every joint rotates by a random smooth rotation (a sum of two random
  sinusoids per axis, up to ~0.4 rad) and the root translates, keyed at every
  frame of `frames` at 24 fps (LINEAR), so every frame of a bake differs.

`python -m benchmarks.glb_rig OUT.glb [vertices]` writes one.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

FPS = 24.0


def _skin_tables(points: np.ndarray, joints: np.ndarray, influences: int):
    """(V, K) uint16 joint indices and float32 weights: nearest joints, 1/(d² + ε)."""
    index = np.empty((len(points), influences), np.uint16)
    weight = np.empty((len(points), influences), np.float64)
    for s in range(0, len(points), 20_000):  # bounded temporaries
        d = np.linalg.norm(points[s:s + 20_000, None] - joints[None], axis=-1)
        near = np.argsort(d, axis=1, kind="stable")[:, :influences]
        index[s:s + 20_000] = near
        weight[s:s + 20_000] = 1.0 / (np.take_along_axis(d, near, 1) ** 2 + 1e-3)
    weight /= weight.sum(axis=1, keepdims=True)
    return index, weight.astype(np.float32)


def _quat_xyz(angles: np.ndarray) -> np.ndarray:
    """(F, 3) xyz Euler angles -> (F, 4) xyzw unit quaternions."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", angles).as_quat()


def rig_arrays(vertices: int, joints: int, influences: int, frames: int, seed: int = 22):
    """Everything the GLB holds, as numpy arrays (a dict)."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(vertices)))
    u = np.linspace(-1.0, 1.0, side)
    grid = np.stack(np.meshgrid(u, u, indexing="ij"), -1).reshape(-1, 2)[:vertices]
    points = np.c_[grid[:, 0], rng.uniform(-0.02, 0.02, vertices), grid[:, 1]]
    parent = np.array([-1] + [(j - 1) // 3 for j in range(1, joints)])
    rest_world = np.c_[rng.uniform(-1, 1, joints), np.zeros(joints), rng.uniform(-1, 1, joints)]
    rest_local = rest_world - np.where(parent[:, None] >= 0, rest_world[parent], 0.0)
    index, weight = _skin_tables(points, rest_world, influences)
    t = np.arange(frames) / FPS
    amp, freq, phase = (rng.uniform(0.05, 0.2, (joints, 2, 3)),
                        rng.uniform(0.3, 2.0, (joints, 2, 3)), rng.uniform(0, 2 * np.pi, (joints, 2, 3)))
    angles = (amp[None] * np.sin(2 * np.pi * freq[None] * t[:, None, None, None]
                                 + phase[None])).sum(axis=2)  # (F, J, 3)
    rotation = np.stack([_quat_xyz(angles[:, j]) for j in range(joints)])  # (J, F, 4)
    move = np.c_[0.2 * np.sin(t), 0.05 * t, 0.2 * np.cos(t)]
    faces = []
    for r in range(side - 1):
        a = np.arange(r * side, r * side + side - 1)
        b, c, d = a + 1, a + side, a + side + 1
        quad = np.stack([a, c, b, b, c, d], axis=1).reshape(-1, 3)
        faces.append(quad[(quad < vertices).all(axis=1)])
    return {"points": points.astype(np.float32), "faces": np.concatenate(faces).astype(np.uint32),
            "parent": parent, "rest_local": rest_local, "rest_world": rest_world,
            "index": index, "weight": weight, "times": t.astype(np.float32),
            "rotation": rotation.astype(np.float32), "move": move.astype(np.float32)}


def write_glb(path: str | Path, vertices: int = 50_000, joints: int = 100, influences: int = 4,
              frames: int = 480, seed: int = 22) -> dict:
    """Write the rig to `path` (.glb); returns rig_arrays' dict."""
    import pygltflib

    data = rig_arrays(vertices, joints, influences, frames, seed)
    blob, views, accessors = bytearray(), [], []

    def add(array, kind, component, target=None, bounds=False):
        while len(blob) % 4:
            blob.append(0)
        raw = np.ascontiguousarray(array).tobytes()
        views.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(raw),
                                          target=target))
        blob.extend(raw)
        extra = {}
        if bounds:
            flat = np.asarray(array).reshape(len(array), -1)
            extra = {"min": flat.min(axis=0).tolist(), "max": flat.max(axis=0).tolist()}
        accessors.append(pygltflib.Accessor(bufferView=len(views) - 1, componentType=component,
                                            count=len(array), type=kind, **extra))
        return len(accessors) - 1

    pos = add(data["points"], "VEC3", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER, bounds=True)
    idx = add(data["faces"].reshape(-1), "SCALAR", pygltflib.UNSIGNED_INT,
              pygltflib.ELEMENT_ARRAY_BUFFER)
    jnt = add(data["index"], "VEC4", pygltflib.UNSIGNED_SHORT, pygltflib.ARRAY_BUFFER)
    wgt = add(data["weight"], "VEC4", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER)
    ibm = np.zeros((joints, 4, 4), np.float32)  # column-major inverse binds: translation -rest
    ibm[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
    ibm[:, 3, :3] = -data["rest_world"]
    inv = add(ibm.reshape(joints, 16), "MAT4", pygltflib.FLOAT)
    time_acc = add(data["times"], "SCALAR", pygltflib.FLOAT, bounds=True)
    samplers = [pygltflib.AnimationSampler(input=time_acc, output=add(q, "VEC4", pygltflib.FLOAT))
                for q in data["rotation"]]
    samplers.append(pygltflib.AnimationSampler(
        input=time_acc, output=add(data["move"] + data["rest_local"][0].astype(np.float32),
                                   "VEC3", pygltflib.FLOAT)))
    channels = [pygltflib.AnimationChannel(sampler=j, target=pygltflib.AnimationChannelTarget(
        node=j, path="rotation")) for j in range(joints)]
    channels.append(pygltflib.AnimationChannel(sampler=joints, target=pygltflib.AnimationChannelTarget(
        node=0, path="translation")))
    children = [[int(c) for c in np.flatnonzero(data["parent"] == j)] for j in range(joints)]
    nodes = [pygltflib.Node(name=f"joint{j}", translation=data["rest_local"][j].tolist(),
                            children=children[j]) for j in range(joints)]
    nodes.append(pygltflib.Node(name="grid", mesh=0, skin=0))
    prim = pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=pos, JOINTS_0=jnt,
                                                               WEIGHTS_0=wgt), indices=idx)
    doc = pygltflib.GLTF2(
        scene=0, scenes=[pygltflib.Scene(nodes=[0, joints])], nodes=nodes,
        meshes=[pygltflib.Mesh(name="grid", primitives=[prim])],
        skins=[pygltflib.Skin(joints=list(range(joints)), inverseBindMatrices=inv)],
        animations=[pygltflib.Animation(name="random", samplers=samplers, channels=channels)],
        accessors=accessors, bufferViews=views, buffers=[pygltflib.Buffer(byteLength=len(blob))])
    doc.set_binary_blob(bytes(blob))
    doc.save(str(path))
    return data


if __name__ == "__main__":
    write_glb(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 50_000)
