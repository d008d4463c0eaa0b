"""An independent glTF 2.0 evaluator for tests: the glTF spec's rules, written plainly.

It shares no code with rigc: pygltflib only parses the JSON and decodes the
buffers; accessors (byteStride, normalised integers), the node hierarchy,
animation sampling (LINEAR with scipy's Slerp for rotations, STEP,
CUBICSPLINE) and skinning (p' = Σ w · jointWorld · inverseBind · p, the
skinned node's own transform ignored; morph targets added first) are here.
Rotation keys are normalised before interpolating.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pygltflib
from scipy.spatial.transform import Rotation, Slerp

_DTYPES = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


class Gltf:
    def __init__(self, path: str | Path):
        self.doc = pygltflib.GLTF2().load(str(path))
        self.buffers = []
        for i, b in enumerate(self.doc.buffers):
            if b.uri is None:
                self.buffers.append(self.doc.binary_blob())
            elif b.uri.startswith("data:"):
                self.buffers.append(base64.b64decode(b.uri.split(",", 1)[1]))
            else:
                self.buffers.append((Path(path).parent / b.uri).read_bytes())
        self._cache: dict[int, np.ndarray] = {}
        self.parent = {}
        for i, n in enumerate(self.doc.nodes):
            for c in n.children or []:
                self.parent[c] = i

    def accessor(self, i: int) -> np.ndarray:
        if i not in self._cache:
            self._cache[i] = self._read(i)
        return self._cache[i]

    def _read(self, i: int) -> np.ndarray:
        a = self.doc.accessors[i]
        width = _WIDTH[a.type]
        dtype = np.dtype(_DTYPES[a.componentType])
        bv = self.doc.bufferViews[a.bufferView]
        data = self.buffers[bv.buffer]
        start = (bv.byteOffset or 0) + (a.byteOffset or 0)
        stride = bv.byteStride or dtype.itemsize * width
        rows = [np.frombuffer(data, dtype, width, start + k * stride) for k in range(a.count)]
        out = np.array(rows, dtype=np.float64)
        if a.normalized:
            out = np.maximum(out / _NORM[a.componentType], -1.0)
        return out

    # -- nodes ---------------------------------------------------------------
    def rest_trs(self, i: int):
        n = self.doc.nodes[i]
        if n.matrix is not None:
            return np.array(n.matrix, dtype=np.float64).reshape(4, 4).T
        t = np.array(n.translation or [0, 0, 0], dtype=np.float64)
        q = np.array(n.rotation or [0, 0, 0, 1], dtype=np.float64)
        s = np.array(n.scale or [1, 1, 1], dtype=np.float64)
        return t, q / np.linalg.norm(q), s

    def locals_at(self, t: float, animation: int | None) -> list:
        trs = [self.rest_trs(i) for i in range(len(self.doc.nodes))]
        weights = {}
        if animation is not None:
            anim = self.doc.animations[animation]
            for ch in anim.channels:
                value = self.sample(anim.samplers[ch.sampler], t, ch.target.path)
                if ch.target.path == "weights":
                    weights[ch.target.node] = value
                    continue
                tt, qq, ss = trs[ch.target.node]
                k = {"translation": 0, "rotation": 1, "scale": 2}[ch.target.path]
                parts = [tt, qq, ss]
                parts[k] = value
                trs[ch.target.node] = tuple(parts)
        mats = []
        for x in trs:
            if isinstance(x, np.ndarray):
                mats.append(x)
                continue
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(x[1]).as_matrix() * x[2][None, :]
            m[:3, 3] = x[0]
            mats.append(m)
        return mats, weights

    def sample(self, sampler, t: float, path: str) -> np.ndarray:
        times = self.accessor(sampler.input)[:, 0]
        out = self.accessor(sampler.output)
        n = len(times)
        if path == "weights":
            out = out.reshape(n * (3 if sampler.interpolation == "CUBICSPLINE" else 1), -1)
        if sampler.interpolation == "CUBICSPLINE":
            a, v, b = out[0::3], out[1::3], out[2::3]
        else:
            v = out
        if path == "rotation":
            v = v / np.linalg.norm(v, axis=1, keepdims=True)
        if t <= times[0]:
            return v[0]
        if t >= times[-1]:
            return v[-1]
        k = int(np.searchsorted(times, t, side="right") - 1)
        d = times[k + 1] - times[k]
        s = (t - times[k]) / d
        if sampler.interpolation == "STEP":
            return v[k]
        if sampler.interpolation == "CUBICSPLINE":
            h = (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2)
            r = h[0] * v[k] + h[1] * d * b[k] + h[2] * v[k + 1] + h[3] * d * a[k + 1]
            return r / np.linalg.norm(r) if path == "rotation" else r
        if path == "rotation":
            return Slerp([0.0, 1.0], Rotation.from_quat(v[k:k + 2]))([s]).as_quat()[0]
        return (1 - s) * v[k] + s * v[k + 1]

    def worlds(self, mats: list) -> list:
        out = [None] * len(mats)

        def world(i):
            if out[i] is None:
                p = self.parent.get(i)
                out[i] = mats[i] if p is None else world(p) @ mats[i]
            return out[i]

        for i in range(len(mats)):
            world(i)
        return out

    # -- skinning --------------------------------------------------------------
    def skinned_nodes(self) -> list[int]:
        return [i for i, n in enumerate(self.doc.nodes) if n.mesh is not None and n.skin is not None]

    def rigid_points(self, node: int, t: float, animation: int | None) -> list[np.ndarray]:
        """Per primitive (V, 3) world positions of a mesh without a skin at time t: its
        morphed positions moved by its node's world matrix (glTF 2.0, 3.7.3)."""
        mats, weights = self.locals_at(t, animation)
        world = self.worlds(mats)[node]
        mesh = self.doc.meshes[self.doc.nodes[node].mesh]
        w_morph = weights.get(node, np.array(mesh.weights or [], dtype=np.float64))
        out = []
        for prim in mesh.primitives:
            p = self.accessor(prim.attributes.POSITION)
            for k, target in enumerate(prim.targets or []):
                if k < len(w_morph):
                    p = p + w_morph[k] * self.accessor(target["POSITION"])
            out.append(p @ world[:3, :3].T + world[:3, 3])
        return out

    def skinned_points(self, node: int, t: float, animation: int | None,
                       morphs: bool = True) -> list[np.ndarray]:
        """Per primitive (V, 3) world positions at time t (`morphs=False`: skin only)."""
        mats, weights = self.locals_at(t, animation)
        worlds = self.worlds(mats)
        n = self.doc.nodes[node]
        skin = self.doc.skins[n.skin]
        ibm = self.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        joint_mats = np.array([worlds[j] for j in skin.joints]) @ ibm
        mesh = self.doc.meshes[n.mesh]
        w_morph = weights.get(node, np.array(mesh.weights or [], dtype=np.float64))
        out = []
        for prim in mesh.primitives:
            p = self.accessor(prim.attributes.POSITION)
            for k, target in enumerate(prim.targets if morphs and prim.targets else []):
                if k < len(w_morph):
                    p = p + w_morph[k] * self.accessor(target["POSITION"])
            total = np.zeros((len(p), 4, 4))
            s = 0
            while getattr(prim.attributes, f"JOINTS_{s}", None) is not None:
                j = self.accessor(getattr(prim.attributes, f"JOINTS_{s}")).astype(np.int64)
                w = self.accessor(getattr(prim.attributes, f"WEIGHTS_{s}"))
                total += np.einsum("vk,vkij->vij", w, joint_mats[j])
                s += 1
            hom = np.concatenate([p, np.ones((len(p), 1))], axis=1)
            out.append(np.einsum("vij,vj->vi", total, hom)[:, :3])
        return out


class SparseGltf(Gltf):
    """Gltf that also reads sparse accessors (glTF 2.0, 3.6.2.3 "Sparse Accessors"): the
    base values come from the accessor's bufferView, or are zeros when it has none, and
    `sparse.count` elements, at the positions `sparse.indices` lists, are replaced by
    `sparse.values` (tightly packed, the accessor's component type and width)."""

    def _read(self, i: int) -> np.ndarray:
        a = self.doc.accessors[i]
        width = _WIDTH[a.type]
        if a.bufferView is None:
            out = np.zeros((a.count, width))
        else:
            out = super()._read(i)
        if a.sparse is None:
            return out
        s = a.sparse
        iv, vv = self.doc.bufferViews[s.indices.bufferView], self.doc.bufferViews[s.values.bufferView]
        at = np.frombuffer(self.buffers[iv.buffer], _DTYPES[s.indices.componentType], s.count,
                           (iv.byteOffset or 0) + (s.indices.byteOffset or 0))
        values = np.frombuffer(self.buffers[vv.buffer], _DTYPES[a.componentType], s.count * width,
                               (vv.byteOffset or 0) + (s.values.byteOffset or 0))
        out = out.copy()
        for k, row in enumerate(at):
            out[int(row)] = values[k * width:(k + 1) * width]
        return out
