"""glTF 2.0 export (.glb, .gltf with an embedded buffer) with pygltflib.

Layout: the spec's node hierarchy as it is (every transform node: joints,
locators, controls, IK handles; each under its spec parent, the node's kind
in `extras.rigcKind`). A rig with one root node has it at the scene root; a
rig with several (a muscle's node beside the skeleton) gets one identity
node named after the rig above them, `extras.rigcRoot: true`, because glTF
wants a skin's joints to share a root (rigc import drops it). One skinned mesh
node per mesh at the scene root with no transform (its transform is ignored
by glTF skinning anyway); one animation holding every node's local TRS at
every exported frame, frame f at time f / fps, linear interpolation,
quaternion signs continuous. The local TRS is the node's local transform
with jointOrient and rotateAxis folded into the rotation, taken from rigc's
evaluation (rigc.io.local_trs), so IK, constraints, expressions and twist
are all baked into local channels.

Evaluated as the glTF spec says (p' = Σ w · jointWorld · inverseBind · p),
the file reproduces rigc's output at every exported frame, converted to
metres (spec units cm are scaled by 0.01). Morph targets carry blend shapes
(see rigc.io.rigview) or, with bake_deformers, what a linear skin cannot.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_write_bytes
from rigc.io.rigview import MeshExport, RigExport

METRES = {"cm": 0.01, "m": 1.0}
FLOAT, USHORT, UINT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class _Blob:
    """The single binary buffer: 4-byte aligned views, one accessor each."""

    def __init__(self, gltf):
        self.gltf = gltf
        self.data = bytearray()

    def add(self, array: np.ndarray, component: int, target: int | None = None,
            minmax: bool = False, width: int | None = None) -> int:
        import pygltflib as g

        dtype = {FLOAT: "<f4", USHORT: "<u2", UINT: "<u4"}[component]
        arr = np.ascontiguousarray(array, dtype=dtype)
        width = width or (arr.shape[-1] if arr.ndim > 1 else 1)
        count = arr.size // width
        self.data += b"\0" * (-len(self.data) % 4)
        view = g.BufferView(buffer=0, byteOffset=len(self.data), byteLength=arr.nbytes,
                            target=target)
        self.data += arr.tobytes()
        self.gltf.bufferViews.append(view)
        acc = g.Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=component,
                         count=count, type=_TYPES[width])
        if minmax:
            flat = arr.reshape(count, width).astype(np.float64)
            acc.min = flat.min(axis=0).tolist()
            acc.max = flat.max(axis=0).tolist()
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


def export_gltf(rig: RigExport, path: str | Path) -> None:
    """Write `rig` to path (.glb binary or .gltf JSON with a data: URI buffer)."""
    import pygltflib as g

    path = Path(path)
    u = METRES[rig.units]
    gltf = g.GLTF2(asset=g.Asset(generator="rigc", version="2.0"), scene=0)
    blob = _Blob(gltf)
    tops = [n for n in rig.nodes if rig.parents[n] is None]
    wrap = len(tops) > 1
    index = {name: i + wrap for i, name in enumerate(rig.nodes)}
    children: dict[str | None, list[int]] = {}
    for name in rig.nodes:
        children.setdefault(rig.parents[name], []).append(index[name])
    if wrap:
        gltf.nodes.append(g.Node(name=rig.name, children=children[None],
                                 extras={"rigcRoot": True}))
    trs = rig.local_trs()
    for name in rig.nodes:
        t, q, s = trs[name]
        node = g.Node(name=name, children=children.get(name, []),
                      extras={"rigcKind": rig.kinds[name]})
        node.translation = (t[0] * u).tolist()
        node.rotation = (q[0] / np.linalg.norm(q[0])).tolist()
        node.scale = s[0].tolist()
        gltf.nodes.append(node)
    root = 0 if wrap or not tops else index[tops[0]]
    scene_nodes = [root] if rig.nodes else []
    for mesh in rig.meshes:
        scene_nodes.append(_add_mesh(gltf, blob, mesh, index, u, root))
    gltf.scenes.append(g.Scene(name=rig.name, nodes=scene_nodes))
    _add_animation(gltf, blob, rig, trs, index, u)
    gltf.buffers.append(g.Buffer(byteLength=len(blob.data)))
    if path.suffix.lower() == ".glb":
        gltf.set_binary_blob(bytes(blob.data))
        atomic_write_bytes(path, b"".join(gltf.save_to_bytes()))
    elif path.suffix.lower() == ".gltf":
        gltf.buffers[0].uri = ("data:application/octet-stream;base64,"
                               + base64.b64encode(bytes(blob.data)).decode("ascii"))
        atomic_write_bytes(path, gltf.gltf_to_json(separators=(",", ":"), indent=None).encode())
    else:
        raise SpecError(f"'{path}': a glTF file ends in .glb or .gltf", Mark("-o"))


def _normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals; a vertex on no (non-degenerate) face gets +Y."""
    tri = points[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = np.zeros_like(points)
    for k in range(3):
        np.add.at(n, faces[:, k], face_n)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 1e-12, n / np.where(length > 1e-12, length, 1.0), [0.0, 1.0, 0.0])


def _weights32(weight: np.ndarray) -> np.ndarray:
    """float32 weights whose float32 sum is 1: the residue goes to each row's largest."""
    w = weight.astype(np.float32)
    big = np.argmax(w, axis=1)
    rows = np.arange(len(w))
    w[rows, big] = 0.0
    w[rows, big] = np.float32(1.0) - w.sum(axis=1, dtype=np.float32)
    return w


def _add_mesh(gltf, blob: _Blob, mesh: MeshExport, index: dict[str, int], u: float,
              root: int) -> int:
    """`root`: the skeleton's root node (the skin's `skeleton`)."""
    import pygltflib as g

    rest = mesh.rest * u
    attrs = g.Attributes(POSITION=blob.add(rest, FLOAT, ARRAY_BUFFER, minmax=True),
                         NORMAL=blob.add(_normals(mesh.rest, mesh.faces), FLOAT, ARRAY_BUFFER))
    if mesh.uvs is not None:
        uv = np.column_stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]])  # glTF's v points down
        attrs.TEXCOORD_0 = blob.add(uv, FLOAT, ARRAY_BUFFER)
    node = g.Node(name=mesh.name)
    if mesh.skin is not None:
        skin = mesh.skin
        k = -(-skin.index.shape[1] // 4) * 4
        joints = np.zeros((len(rest), k), dtype=np.int64)
        weights = np.zeros((len(rest), k))
        joints[:, :skin.index.shape[1]] = np.where(skin.weight > 0, skin.index, 0)
        weights[:, :skin.weight.shape[1]] = skin.weight
        weights = _weights32(weights)
        comp = USHORT if len(skin.influences) < 65536 else UINT
        for s in range(k // 4):
            setattr(attrs, f"JOINTS_{s}", blob.add(joints[:, 4 * s:4 * s + 4], comp, ARRAY_BUFFER))
            setattr(attrs, f"WEIGHTS_{s}", blob.add(weights[:, 4 * s:4 * s + 4], FLOAT,
                                                    ARRAY_BUFFER))
        ibm = skin.bind_inverse.copy()
        ibm[:, :3, 3] *= u
        ibm[:, 3] = (0.0, 0.0, 0.0, 1.0)
        gltf.skins.append(g.Skin(name=f"{mesh.name}_skin", skeleton=root,
                                 joints=[index[n] for n in skin.influences],
                                 inverseBindMatrices=blob.add(
                                     ibm.transpose(0, 2, 1).reshape(-1, 16), FLOAT, width=16)))
        node.skin = len(gltf.skins) - 1
    comp = USHORT if len(rest) < 65536 else UINT
    prim = g.Primitive(attributes=attrs, mode=4,
                       indices=blob.add(mesh.faces.reshape(-1), comp, ELEMENT_ARRAY_BUFFER))
    gmesh = g.Mesh(name=mesh.name, primitives=[prim])
    if mesh.morph_names:
        prim.targets = [{"POSITION": blob.add(d * u, FLOAT, ARRAY_BUFFER, minmax=True)}
                        for d in mesh.morph_deltas]
        gmesh.weights = mesh.morph_weights[0].tolist()
        gmesh.extras = {"targetNames": list(mesh.morph_names)}
    gltf.meshes.append(gmesh)
    node.mesh = len(gltf.meshes) - 1
    gltf.nodes.append(node)
    return len(gltf.nodes) - 1


def _constant(values: np.ndarray) -> bool:
    return bool(np.all(np.abs(values - values[:1]) <= 1e-12 * max(1.0, np.abs(values).max())))


def _add_animation(gltf, blob: _Blob, rig: RigExport, trs, index, u: float) -> None:
    import pygltflib as g

    if len(rig.frames) < 2:
        return
    times = rig.frames / rig.fps
    if times[0] < 0:
        raise SpecError(f"glTF animation times cannot be negative: frame {rig.frames[0]:g} is "
                        f"at {times[0]:g} s; export frames from 0 on (--frames)", Mark("--frames"))
    anim = g.Animation(name=rig.name)
    time_acc = blob.add(times, FLOAT, minmax=True)

    def channel(node: int, path: str, values: np.ndarray) -> None:
        anim.samplers.append(g.AnimationSampler(input=time_acc, interpolation="LINEAR",
                                                output=blob.add(values, FLOAT)))
        anim.channels.append(g.AnimationChannel(
            sampler=len(anim.samplers) - 1, target=g.AnimationChannelTarget(node=node, path=path)))

    for name in rig.nodes:
        t, q, s = trs[name]
        for path, values in (("translation", t * u), ("rotation", q), ("scale", s)):
            if not _constant(values):
                channel(index[name], path, values)
    for i, mesh in enumerate(rig.meshes):
        if mesh.morph_names and not _constant(mesh.morph_weights):
            node = next(k for k, n in enumerate(gltf.nodes) if n.mesh == i)
            channel(node, "weights", mesh.morph_weights.reshape(-1))
    if anim.channels:
        gltf.animations.append(anim)
