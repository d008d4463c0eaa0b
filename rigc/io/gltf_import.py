"""glTF 2.0 import: a skinned, animated asset becomes a rigc spec.

Mapping (exact at every key time):
- Every skin joint becomes a rigc joint, every non-joint ancestor of one a
  plain transform (a file rigc exported also brings back every node it wrote,
  with `extras.rigcKind`: joints as joints, locators as locators, the rest
  as transforms; its `rigcRoot` wrapper node is dropped), with `segmentScaleCompensate: false`, so rigc's local
  matrix T · JO · R · S is glTF's T · R · S. A joint's rest rotation goes
  into `jointOrient` (xyz Euler) and its animation into `rotate`
  (R = JO⁻¹ · Q(t), xyz order); a transform keeps its rotation in `rotate`.
- The skinned mesh (one rigc mesh per primitive) is written to an OBJ next
  to the spec in the glTF's vertex order (UV v flipped to OBJ's convention),
  its weights to an npz (`weights`: dense (V, joints) in skin order), and
  each joint's bind matrix (the inverse of its inverse-bind matrix) to
  `bindPose`, so rigc skins exactly as glTF does. The skinned node's own
  transform is ignored, as the glTF spec says.
- One clip (the first, or `clip`) becomes keys: key time t → frame t · fps
  (fractional where it falls between frames). A rotation channel becomes one
  quaternion curve (the node gets `rotateInterpolation: quaternion`) with the
  sampler's interpolation (LINEAR slerp, STEP, CUBICSPLINE with its tangents
  per frame), so it is exact at any time, between keys included; its keys are
  normalised first (hand-rounded files such as SimpleSkin's are not unit
  length; the notes say so). Translations and scales are linear (`step` for
  STEP) curves, a CUBICSPLINE one with each key's slopes (the glTF tangents per
  frame), exact at any time too. `resample=True` keys every channel at every
  whole frame and key time instead, rotations as Euler curves unwrapped key to
  key (each solution nearest the previous key's).
- Units: glTF is in metres; the spec says `units: m` and keeps the numbers.

Tolerated with a note: byteStride on buffer views of non-vertex data (Fox's
inverse-bind matrices and animation samplers; invalid glTF, but readable).
Morph targets become blend shapes before the skin cluster, their weights
curves (rigc.io.gltf_morph_import). A mesh without a skin follows its node, kept
as a transform named `<mesh>_transform`: a skin cluster of that one influence
with an identity bind pose, as glTF moves it by the node's world matrix (noted);
one whose node never moves from identity (rigc's export of a baked mesh) and is
not kept anyway (as an ancestor of a kept node, or a joint) is a plain mesh. A
file whose only meshes have no skin imports too.
Not imported (noted): normals, materials and textures, cameras, nodes outside
the skeletons.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.io.atomic import atomic_save_npz, atomic_write_text
from rigc.io.clobber import refuse_clobbering
from rigc.io.curve_file import SUFFIX as CURVE_FILE_SUFFIX
from rigc.io.curve_file import save_curves
from rigc.io.gltf_morph_import import morph_deformer, unused_name, weight_curves
from rigc.io.rotation_keys import euler_keys, node_rotation
from rigc.kernels.rotation import (decompose_matrix, euler_to_matrix, matrix_to_euler,
                                   quat_conjugate, quat_from_matrix, quat_multiply,
                                   quat_normalize, quat_slerp, quat_to_matrix)
from rigc.regular_files import open_regular, read_regular
from rigc.spec.loader import MAX_FILE_BYTES

MAX_GLTF_BYTES = 2 << 30  # a glTF/GLB file, and each buffer it names
INLINE_MAX_KEYS = 20_000  # a clip's keys written inline (about 600 KB of YAML); more: a curve file
ANIM_KEYS = ("auto", "file", "inline")
_MIN_KEY_BYTES = 10  # the shortest inline key: "[0.0, 0.0]"
_DTYPES = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
# an animation sampler's output accessor type, by its channel's path
_OUTPUT_TYPES = {"translation": ("VEC3",), "rotation": ("VEC4",), "scale": ("VEC3",),
                 "weights": ("SCALAR",)}
_NAME = re.compile(r"[^A-Za-z0-9_]")
_CHANNELS = {"translation": ("translateX", "translateY", "translateZ"),
             "rotation": ("rotateX", "rotateY", "rotateZ"),
             "scale": ("scaleX", "scaleY", "scaleZ")}


@dataclass
class ImportReport:
    spec: Path
    files: list[Path]
    notes: list[str] = field(default_factory=list)


class GltfFile:
    """A parsed glTF/GLB: JSON, decoded buffers, and a tolerant accessor reader.

    Containment (as for a spec's files): a buffer or image URI that is absolute, has a
    scheme other than data:, or leads out of the glTF's folder is refused unless
    `allow_outside`; every file read must be a regular file (a buffer naming /dev/zero
    once exhausted the machine's memory), and a buffer is read up to its declared
    byteLength only."""

    def __init__(self, path: str | Path, allow_outside: bool = False):
        import pygltflib

        self.path = Path(path)
        self.allow_outside = allow_outside
        self.notes: list[str] = []
        where = Mark(str(path))
        if not self.path.exists():
            raise SpecError(f"glTF file '{path}' not found", where)
        try:
            data = read_regular(self.path, MAX_GLTF_BYTES, "glTF file")
        except OSError as exc:
            raise SpecError(f"cannot read '{path}': {exc.strerror or exc}", where) from None
        try:
            if self.path.suffix.lower() == ".glb":
                self.doc = pygltflib.GLTF2.load_from_bytes(data)
            else:
                self.doc = pygltflib.GLTF2.gltf_from_json(data.decode("utf-8"))
        except Exception as exc:  # pygltflib raises many kinds on bad input
            raise SpecError(f"'{path}' is not a readable glTF file ({exc})", where) from None
        if self.doc is None:
            raise SpecError(f"'{path}' is not a readable glTF file", where)
        for ext in self.doc.extensionsRequired or []:
            raise SpecError(f"'{path}' requires the glTF extension {ext}, which rigc cannot "
                            "read", where)
        problem = _reference_problem(self.doc)
        if problem:
            raise SpecError(f"'{path}' is not a readable glTF file ({problem})", where)
        self.files = [self.path]  # every file read: the glTF and its external buffers
        for image in self.doc.images or []:  # not imported, but a file it names must be ours
            if image.uri and not image.uri.startswith("data:"):
                self._contained(image.uri, "image")
        self.buffers = [self._buffer(b) for b in self.doc.buffers]
        self.parent: dict[int, int] = {}
        for i, n in enumerate(self.doc.nodes):
            for c in n.children or []:
                self.parent[c] = i
        self.names = _unique_names(self.doc.nodes)
        self._strided: set[int] = set()

    def _contained(self, uri: str, what: str) -> Path:
        """The file a relative URI names, refused if it leaves the glTF's folder."""
        where = Mark(str(self.path))
        name = unquote(uri)
        root = self.path.parent.resolve()
        target = (root / name).resolve()
        absolute = bool(urlsplit(uri).scheme) or Path(name).is_absolute() or \
            name.startswith(("/", "\\"))
        if self.allow_outside and not urlsplit(uri).scheme:
            return target
        if absolute:
            raise SpecError(f"'{self.path}': {what} URI '{uri}' is absolute; a glTF's files "
                            "must be beside it (rigc import --allow-outside reads it anyway)",
                            where)
        if root not in target.parents:
            raise SpecError(f"'{self.path}': {what} URI '{uri}' escapes the glTF's folder "
                            "(rigc import --allow-outside reads it anyway)", where)
        return target

    def _buffer(self, b) -> bytes:
        where = Mark(str(self.path))
        if b.uri is None:
            return self.doc.binary_blob() or b""
        if b.uri.startswith("data:"):
            try:
                return base64.b64decode(b.uri.split(",", 1)[1])
            except (ValueError, IndexError):
                raise SpecError(f"'{self.path}': a buffer's data URI is not base64", where) from None
        target = self._contained(b.uri, "buffer")
        self.files.append(target)
        size = b.byteLength
        if not isinstance(size, int) or not 0 <= size <= MAX_GLTF_BYTES:
            raise SpecError(f"'{self.path}': buffer '{b.uri}' declares byteLength {size}; rigc "
                            f"reads buffers of at most {MAX_GLTF_BYTES} bytes", where)
        try:
            with open_regular(target) as fh:  # a short file is not read (read(n) allocates n)
                data = fh.read(size) if os.fstat(fh.fileno()).st_size >= size else b""
        except FileNotFoundError:
            raise SpecError(f"'{self.path}': buffer file '{b.uri}' not found", where) from None
        except OSError as exc:
            raise SpecError(f"'{self.path}': cannot read buffer file '{b.uri}': "
                            f"{exc.strerror or exc}", where) from None
        if len(data) < size:
            raise SpecError(f"'{self.path}': buffer file '{b.uri}' holds "
                            f"{target.stat().st_size} bytes, fewer than its byteLength {size}",
                            where)
        return data

    def accessor(self, i: int, what: str, types: tuple[str, ...],
                 vertex: bool = False, rows: int | None = None) -> np.ndarray:
        """(count, width) float64 (normalised integers scaled to [0, 1] / [-1, 1]) of
        accessor `i`, which must be one of `types` ("VEC3", ...: what its use needs) and,
        given `rows` (a primitive's vertex count, for its per-vertex attributes), hold that
        many elements. Every number the accessor and its bufferViews give is checked before
        it is used (an integer of the right sign, the data within its bufferView and
        buffer, sparse indices within the accessor): a damaged file is a SpecError naming
        `what`."""
        where = Mark(str(self.path))
        if i is None:
            raise SpecError(f"'{self.path}': {what}: no accessor given", where)
        a = self.doc.accessors[i]  # in range: _reference_problem
        if a.type not in types or a.componentType not in _DTYPES \
                or not _count(a.count) or not _offset(a.byteOffset):
            raise SpecError(f"'{self.path}': {what}: accessor {i} is not a {' or '.join(types)} "
                            "accessor with a known component type, count and offset", where)
        if rows is not None and a.count != rows:
            raise SpecError(f"'{self.path}': {what} has {a.count} values for {rows} vertices",
                            where)
        width, dtype = _WIDTH[a.type], np.dtype(_DTYPES[a.componentType])
        if a.count * width * 8 > 4 * MAX_GLTF_BYTES:
            raise SpecError(f"'{self.path}': {what}: accessor {i} claims {a.count} elements; "
                            "rigc reads smaller ones", where)
        out = np.zeros((a.count, width))
        if a.bufferView is not None:
            data, start, stride = self._view(a.bufferView, a.byteOffset, what, vertex)
            elem = dtype.itemsize * width
            stride = stride or elem
            end = start + stride * (a.count - 1) + elem if a.count else start
            if end > len(data) or stride < elem:
                raise SpecError(f"'{self.path}': {what}: accessor {i} reads past its buffer",
                                where)
            raw = np.lib.stride_tricks.as_strided(
                np.frombuffer(data, np.uint8, end - start, start), (a.count, elem), (stride, 1))
            out = np.ascontiguousarray(raw).view(dtype.newbyteorder("<")).reshape(a.count, width)
            out = out.astype(np.float64)
        if a.sparse is not None:
            out = self._sparse(i, a, out, dtype, width, what)
        if a.normalized and a.componentType in _NORM:
            out = np.maximum(out / _NORM[a.componentType], -1.0)
        if not np.isfinite(out).all():
            raise SpecError(f"'{self.path}': {what}: accessor {i} holds NaN or infinity", where)
        return out

    def _view(self, view: int, offset, what: str, vertex: bool) -> tuple[bytes, int, int]:
        """(the bytes bufferView `view` lies in, where an accessor `offset` into it starts,
        its byteStride or 0), the view checked to lie within its buffer."""
        bv = self.doc.bufferViews[view]  # in range, and its buffer too: _reference_problem
        data = self.buffers[bv.buffer]
        if not _offset(bv.byteOffset) or not _count(bv.byteLength) \
                or not (bv.byteStride is None or _count(bv.byteStride)) \
                or (bv.byteOffset or 0) + bv.byteLength > len(data):
            raise SpecError(f"'{self.path}': {what}: bufferView {view} does not lie within its "
                            "buffer", Mark(str(self.path)))
        if bv.byteStride and not vertex and view not in self._strided:
            self._strided.add(view)
            self.notes.append(f"tolerated byteStride {bv.byteStride} on bufferView {view} "
                              f"(first read for {what}): invalid glTF (only vertex data may "
                              "have a stride), read with the stride")
        return data, (bv.byteOffset or 0) + (offset or 0), bv.byteStride or 0

    def _sparse(self, i: int, a, out, dtype, width, what: str) -> np.ndarray:
        s, where = a.sparse, Mark(str(self.path))  # its views in range: _reference_problem
        count = s.count
        if not _count(count) or s.indices.componentType not in (5121, 5123, 5125):
            raise SpecError(f"'{self.path}': {what}: accessor {i}'s sparse part is malformed",
                            where)
        idx_data, idx_start, _ = self._view(s.indices.bufferView, s.indices.byteOffset, what,
                                            False)
        val_data, val_start, _ = self._view(s.values.bufferView, s.values.byteOffset, what,
                                            False)
        try:
            idx = np.frombuffer(idx_data, _DTYPES[s.indices.componentType], count,
                                idx_start).astype(np.int64)
            val = np.frombuffer(val_data, dtype, count * width, val_start)
        except ValueError:
            raise SpecError(f"'{self.path}': {what}: accessor {i}'s sparse part reads past its "
                            "buffer", where) from None
        if count and (idx.min() < 0 or idx.max() >= a.count):
            raise SpecError(f"'{self.path}': {what}: accessor {i}'s sparse indices lie outside "
                            f"its {a.count} elements", where)
        out = out.copy()
        out[idx] = val.reshape(count, width)
        return out

    # -- nodes ---------------------------------------------------------------
    def rest(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(translate (3,), rotation (3,3), scale (3,)) of node i's own transform."""
        n = self.doc.nodes[i]
        if n.matrix is not None:
            m = np.array(n.matrix, dtype=np.float64).reshape(4, 4).T
            t, rot, s = decompose_matrix(m)
            if np.max(np.abs(rot * s[None, :] - m[:3, :3])) > 1e-6 * max(1.0, np.abs(s).max()):
                raise SpecError(f"node '{self.names[i]}' has a matrix with shear, which rigc "
                                "joints cannot hold", Mark(str(self.path)))
            return t, rot, s
        t = np.array(n.translation or (0, 0, 0), dtype=np.float64)
        q = quat_normalize(np.array(n.rotation or (0, 0, 0, 1), dtype=np.float64))
        s = np.array(n.scale or (1, 1, 1), dtype=np.float64)
        return t, quat_to_matrix(q), s

    def ancestors(self, i: int) -> list[int]:
        out = []
        while i in self.parent:
            i = self.parent[i]
            out.append(i)
        return out

    def clip(self, name: str | None) -> int | None:
        anims = self.doc.animations or []
        if not anims:
            return None
        if name is None:
            return 0
        for k, a in enumerate(anims):
            if a.name == name:
                return k
        have = ", ".join(repr(a.name) for a in anims)
        raise SpecError(f"'{self.path}' has no animation '{name}' (it has {have})", Mark("--clip"))

    def interpolation(self, sampler, what: str) -> str:
        """A sampler's interpolation, LINEAR when it gives none; one glTF does not define
        is refused rather than read as LINEAR."""
        interp = sampler.interpolation or "LINEAR"
        if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
            raise SpecError(f"'{self.path}': {what}: interpolation {interp!r} is not LINEAR, STEP "
                            "or CUBICSPLINE", Mark(str(self.path)))
        return interp

    def channels(self, clip: int) -> dict[int, dict[str, tuple[np.ndarray, np.ndarray, str]]]:
        """node -> path -> (times (K,), values (K, w) or (3K, w) for CUBICSPLINE, interpolation)."""
        anim = self.doc.animations[clip]
        out: dict[int, dict] = {}
        for ch in anim.channels:
            if ch.target.node is None or ch.target.path not in _CHANNELS:
                continue  # weights: rigc.io.gltf_morph_import
            smp = anim.samplers[ch.sampler]
            what = f"animation channel {ch.target.path} of '{self.names[ch.target.node]}'"
            interp = self.interpolation(smp, what)
            times = self.accessor(smp.input, what, ("SCALAR",))[:, 0]
            values = self.accessor(smp.output, what, _OUTPUT_TYPES[ch.target.path])
            if len(times) == 0 or np.any(np.diff(times) <= 0):
                raise SpecError(f"'{self.path}': {what}: key times must increase",
                                Mark(str(self.path)))
            rows = len(times) * (3 if interp == "CUBICSPLINE" else 1)
            if len(values) != rows:
                raise SpecError(f"'{self.path}': {what} has {len(values)} values; its "
                                f"{len(times)} {interp} keys need {rows}", Mark(str(self.path)))
            out.setdefault(ch.target.node, {})[ch.target.path] = (times, values, interp)
        return out


def _count(value) -> bool:
    """Whether `value` is a glTF count or length: an integer (not a bool), 0 or more."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _offset(value) -> bool:
    """Whether `value` is a glTF byte offset: absent (0) or a count."""
    return value is None or _count(value)


def _reference_problem(doc) -> str | None:
    """The first reference of the document that names nothing (an index out of range or of
    the wrong type, a channel with no target, a node two nodes claim as a child or one
    that is its own ancestor), or None. pygltflib loads such a file as it is, and every
    reader here indexes by these numbers: checked once, here, so that each reader may
    trust them."""
    counts = {kind: len(getattr(doc, kind) or []) for kind in
              ("nodes", "meshes", "skins", "accessors", "bufferViews", "buffers")}

    def bad(value, kind: str, optional: bool = True) -> bool:
        if value is None:
            return not optional
        return not isinstance(value, int) or isinstance(value, bool) \
            or not 0 <= value < counts[kind]

    for i, view in enumerate(doc.bufferViews or []):
        if bad(view.buffer, "buffers", optional=False):
            return f"bufferView {i} names no buffer"
    for i, accessor in enumerate(doc.accessors or []):
        if bad(accessor.bufferView, "bufferViews"):
            return f"accessor {i} names no bufferView"
        sparse = accessor.sparse
        if sparse is not None and (
                getattr(sparse, "indices", None) is None or getattr(sparse, "values", None) is None
                or bad(sparse.indices.bufferView, "bufferViews", optional=False)
                or bad(sparse.values.bufferView, "bufferViews", optional=False)):
            return f"accessor {i}'s sparse part names no indices or values bufferView"
    for i, mesh in enumerate(doc.meshes or []):
        for prim in mesh.primitives or []:
            fields = [v for v in vars(prim.attributes).values() if v is not None]
            fields += [prim.indices] if prim.indices is not None else []
            for target in prim.targets or []:
                target = target if isinstance(target, dict) else getattr(target, "__dict__", None)
                if not isinstance(target, dict):
                    return f"a morph target of mesh {i} is not an object"
                fields += [v for v in target.values() if v is not None]
            if any(bad(v, "accessors") for v in fields):
                return f"a primitive of mesh {i} names no accessor"
    for i, skin in enumerate(doc.skins or []):
        if any(bad(j, "nodes", optional=False) for j in skin.joints or []) \
                or bad(skin.inverseBindMatrices, "accessors"):
            return f"skin {i} names a joint or accessor that does not exist"
    parent: dict[int, int] = {}
    for i, node in enumerate(doc.nodes or []):
        if bad(node.mesh, "meshes") or bad(node.skin, "skins"):
            return f"node {i} names no mesh or skin"
        for child in node.children or []:
            if bad(child, "nodes", optional=False) or child in parent:
                return f"node {i} has a child that is no node, or another node's"
            parent[child] = i
    for start in parent:
        seen, node = set(), start
        while node in parent:
            if node in seen:
                return f"node {start} is its own ancestor"
            seen.add(node)
            node = parent[node]
    for k, anim in enumerate(doc.animations or []):
        samplers = anim.samplers or []
        for sampler in samplers:
            if bad(sampler.input, "accessors", optional=False) \
                    or bad(sampler.output, "accessors", optional=False):
                return f"a sampler of animation {k} names no accessor"
        for channel in anim.channels or []:
            target = channel.target
            if target is None or bad(target.node, "nodes") \
                    or not isinstance(channel.sampler, int) \
                    or not 0 <= channel.sampler < len(samplers):
                return f"a channel of animation {k} has no target node or sampler"
    return None


def _unique_names(nodes) -> list[str]:
    out, taken = [], set()
    for i, n in enumerate(nodes):
        base = _NAME.sub("_", n.name) if n.name else f"node{i}"
        if not base or base[0].isdigit():
            base = f"n_{base}"
        out.append(unused_name(base, taken))
    return out


# -- sampling (the glTF rules) ---------------------------------------------------

def sample(times: np.ndarray, values: np.ndarray, interp: str, path: str,
           at: np.ndarray) -> np.ndarray:
    """A glTF sampler at times `at` (clamped to the keyed range), vectorised."""
    cubic = interp == "CUBICSPLINE"
    v = values[1::3] if cubic else values
    if path == "rotation":
        v = quat_normalize(v)
    at = np.clip(at, times[0], times[-1])
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, max(len(times) - 2, 0))
    if len(times) == 1:
        return np.repeat(v[:1], len(at), axis=0)
    d = times[k + 1] - times[k]
    s = ((at - times[k]) / d)[:, None]
    if interp == "STEP":
        return np.where(s >= 1.0, v[k + 1], v[k])
    if cubic:
        a, b = values[0::3], values[2::3]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        out = h00 * v[k] + h10 * d[:, None] * b[k] + h01 * v[k + 1] + h11 * d[:, None] * a[k + 1]
        return quat_normalize(out) if path == "rotation" else out
    if path == "rotation":
        return quat_slerp(v[k], v[k + 1], s[:, 0])
    return (1 - s) * v[k] + s * v[k + 1]


def channel_curves(times, values, interp: str, path: str, fps: float, resample: bool,
                   orient: np.ndarray, after: np.ndarray, order: str, unit: float,
                   notes: list[str], label: str,
                   quaternion: bool = True) -> dict[str, tuple[np.ndarray, dict]]:
    """One glTF channel -> rigc curves {attribute: (keys, rules)}.

    Rotation (if `quaternion`, unless `resample`): one quaternion curve on `rotate`,
    keys (K, 5) rows [frame, x, y, z, w] or (K, 13) for CUBICSPLINE (plus in and out
    tangents per frame), rules {"interpolation": linear | step | cubicSpline}: rotate =
    orient⁻¹ · Q · after⁻¹ (orient = joint orient, after = rotate axis), which
    commutes with slerp and with the normalised Hermite, so the curve is exact at
    any time. Otherwise scalar curves, keys (K, 2) [frame, value] or, for a
    CUBICSPLINE translation or scale, (K, 4) [frame, value, in slope, out slope] (the
    glTF tangents per frame: the same Hermite, exact at any time), rules
    {"tangents": ...}; rotations as Euler angles in `order`, unwrapped key to key
    (exact at key times only: rigc interpolates the angles, glTF slerps); translation
    scaled by `unit` (metres -> rig units). `resample` (and an Euler CUBICSPLINE
    rotation) keys every whole frame and every key time.
    """
    cubic = interp == "CUBICSPLINE"
    if path == "rotation" and quaternion and not resample:
        return {"rotate": _rotation_curve(times, values, interp, fps, orient, after, notes,
                                          label)}
    if cubic and path != "rotation" and not resample:
        scale = unit if path == "translation" else 1.0
        frames = times * fps
        parts = [values[1::3] * scale, values[0::3] * scale / fps, values[2::3] * scale / fps]
        return {attr: (np.column_stack([frames] + [p[:, axis] for p in parts]),
                       {"tangents": "linear"})
                for axis, attr in enumerate(_CHANNELS[path])}
    if resample or cubic:
        whole = np.arange(math.ceil(times[0] * fps - 1e-9), math.floor(times[-1] * fps + 1e-9) + 1)
        at = np.union1d(times, whole / fps)
        at = at[np.concatenate([[True], np.diff(at) > 1e-9])]
        vals, key_times, tangent = sample(times, values, interp, path, at), at, "linear"
        if interp == "STEP":
            tangent = "step"
    else:
        vals, key_times = values, times
        tangent = "step" if interp == "STEP" else "linear"
    if path == "rotation":
        _note_normalised(values[1::3] if cubic else values, notes, label)
        q = quat_normalize(vals)
        mats = orient.T @ quat_to_matrix(q) @ after.T
        channels = euler_keys(mats, order)
    elif path == "translation":
        channels = vals * unit
    else:
        channels = vals
    frames = key_times * fps
    return {attr: (np.column_stack([frames, channels[:, axis]]), {"tangents": tangent})
            for axis, attr in enumerate(_CHANNELS[path])}


_INTERPOLATION = {"LINEAR": "linear", "STEP": "step", "CUBICSPLINE": "cubicSpline"}


def _note_normalised(keys: np.ndarray, notes: list[str], label: str) -> None:
    """Say so when a channel's (K, 4) key quaternions are not unit length (they are
    normalised before use)."""
    norms = np.linalg.norm(keys, axis=1)
    if float(np.max(np.abs(norms - 1.0))) > 1e-6:
        notes.append(f"{label}: rotation keys normalised (|q| was {norms.min():.6g} to "
                     f"{norms.max():.6g})")


def _rotation_curve(times, values, interp: str, fps: float, orient: np.ndarray,
                    after: np.ndarray, notes: list[str], label: str) -> tuple[np.ndarray, dict]:
    """A glTF rotation channel as one quaternion curve's keys (see channel_curves)."""
    cubic = interp == "CUBICSPLINE"
    raw = values[1::3] if cubic else values
    _note_normalised(raw, notes, label)
    left = quat_conjugate(quat_from_matrix(orient))
    right = quat_conjugate(quat_from_matrix(after))

    def through(q):  # orient⁻¹ · q · after⁻¹, linear in q's components
        return quat_multiply(quat_multiply(left, q), right)

    columns = [times[:, None] * fps, through(quat_normalize(raw))]
    if cubic:
        columns += [through(values[0::3]) / fps, through(values[2::3]) / fps]
    return np.hstack(columns), {"interpolation": _INTERPOLATION[interp]}


# -- the spec ------------------------------------------------------------------------

def _num(x: float) -> str:
    r = repr(float(x))
    if "e" in r and "." not in r:
        mant, exp = r.split("e")
        r = f"{mant}.0e{exp}"
    return r


def _flow(value) -> str:
    """YAML flow text rigc's loader reads back exactly (floats keep a '.')."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return _num(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return value if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", value) and value not in (
            "true", "false", "null", "yes", "no", "on", "off") else json.dumps(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    return "[" + ", ".join(_flow(v) for v in value) + "]"


def _spec_text(header: dict, sections: dict[str, object]) -> str:
    lines = [f"# imported by rigc from {header.pop('source')}"]
    lines += [f"{k}: {_flow(v)}" for k, v in header.items()]
    for name, items in sections.items():
        if not items:
            continue
        lines.append(f"{name}:")
        if isinstance(items, dict):
            lines += [f"  {k}: {_flow(v)}" for k, v in items.items()]
        else:
            lines += [f"  - {_flow(v)}" for v in items]
    return "\n".join(lines) + "\n"


def _clean(v: np.ndarray) -> list[float]:
    return [float(x) + 0.0 for x in v]


def import_gltf(path: str | Path, out: str | Path, clip: str | None = None, fps: float = 24.0,
                resample: bool = False, allow_outside: bool = False,
                anim_keys: str = "auto") -> ImportReport:
    """Write a rigc spec (plus OBJ and weights npz per mesh, and a curve file for a long
    clip) for a skinned glTF (`allow_outside`: read buffers that lie outside the glTF's
    folder; `anim_keys`: "auto", "file" or "inline", where the clip's keys go)."""
    if anim_keys not in ANIM_KEYS:
        raise ValueError(f"anim_keys must be one of {ANIM_KEYS}, got {anim_keys!r}")
    g = GltfFile(path, allow_outside=allow_outside)
    out = Path(out)
    if out.suffix not in (".yaml", ".yml"):
        raise SpecError(f"import output '{out}' must end in .yaml", Mark("-o"))
    if not fps > 0:
        raise SpecError("--fps must be positive", Mark("--fps"))
    skinned = [i for i, n in enumerate(g.doc.nodes) if n.mesh is not None and n.skin is not None]
    rigid = [i for i, n in enumerate(g.doc.nodes) if n.mesh is not None and n.skin is None]
    ours = any(isinstance(_rigc_extra(n, "rigcKind"), str) for n in g.doc.nodes)
    if not skinned and not rigid and not ours:
        raise SpecError(f"'{path}' has no mesh and no rigc nodes: nothing to import",
                        Mark(str(path)))
    joint_set = {j for i in skinned for j in g.doc.skins[g.doc.nodes[i].skin].joints}
    kinds = {i: _rigc_extra(n, "rigcKind") for i, n in enumerate(g.doc.nodes)}
    joint_set |= {i for i, k in kinds.items() if k == "joint"}
    clip_index = g.clip(clip)
    channels = g.channels(clip_index) if clip_index is not None else {}
    mesh_names = {i: g.names[i] for i in skinned + rigid}
    # a rigid mesh whose node and ancestors never move from identity (rigc's own export of
    # a baked or computed mesh) is a plain mesh, unless its node is kept anyway (the
    # ancestor of a kept node, or a joint); any other follows its node, which stays,
    # renamed so that the mesh keeps its name
    moving = [i for i in rigid if any(a in channels or not _identity(g.rest(a))
                                      for a in [i] + g.ancestors(i))]
    keep = joint_set | set(moving) | {i for i, k in kinds.items() if isinstance(k, str)}
    for j in list(keep):
        keep.update(g.ancestors(j))
    moving = [i for i in rigid if i in keep]
    taken = set(g.names)
    for i in moving:
        g.names[i] = unused_name(f"{g.names[i]}_transform", taken)
    wrappers = {i for i in keep if _rigc_extra(g.doc.nodes[i], "rigcRoot") is True
                and _identity(g.rest(i))}
    keep -= wrappers
    order = sorted(keep, key=lambda i: (len(g.ancestors(i)), i))
    report = ImportReport(spec=out, files=[])
    notes = report.notes
    joints, transforms, orients = [], [], {}
    for i in order:
        t, rot, s = g.rest(i)
        entry = {"name": g.names[i]}
        if i in g.parent and g.parent[i] not in wrappers:
            entry["parent"] = g.names[g.parent[i]]
        entry["translate"] = _clean(t)
        euler = np.degrees(matrix_to_euler(rot, "xyz"))
        if i in joint_set:
            entry["jointOrient"] = _clean(euler)
            orients[i] = euler_to_matrix(np.radians(euler), "xyz")
        else:
            entry["type"] = "locator" if kinds[i] == "locator" else "transform"
            entry["rotate"] = _clean(euler)
            orients[i] = np.eye(3)
        entry["scale"] = _clean(s)
        if i in joint_set:
            entry["segmentScaleCompensate"] = False
            joints.append(entry)
        else:
            transforms.append(entry)
    stem = out.stem
    if not skinned and not rigid:
        notes.append("no mesh: imported the skeleton and its animation only")
    if moving:
        notes.append("rigid meshes follow their node, as a skin cluster of one influence: "
                     + ", ".join(f"'{mesh_names[i]}' on '{g.names[i]}'" for i in moving))
    meshes, deformers, writes, morphed = [], [], [], {}
    for i in skinned + rigid:
        m, d, w = _mesh(g, i, out.parent, stem, notes, mesh_names[i], i in skinned + moving)
        meshes += m
        deformers += d
        writes += w
        morphed[i] = [x for x in d if x["type"] == "blendShape"]
    animation, frames, rotating = {}, None, set()
    k = clip_index
    if k is not None:
        ignored = sorted(g.names[n] for n in channels if n not in keep)
        if ignored:
            notes.append(f"animation of nodes outside the skeleton not imported: "
                         f"{', '.join(ignored)}")
        lo, hi = math.inf, -math.inf
        for n in order:
            for p, (times, values, interp) in channels.get(n, {}).items():
                lo, hi = min(lo, times[0]), max(hi, times[-1])
                label = f"'{g.names[n]}' {p}"
                curves = channel_curves(times, values, interp, p, fps, resample,
                                        orients[n], np.eye(3), "xyz", 1.0, notes, label)
                for attr, c in curves.items():
                    animation[f"{g.names[n]}.{attr}"] = c
                if "rotate" in curves:
                    rotating.add(n)
        weights, (first, last) = weight_curves(g, k, fps, morphed, notes)
        animation.update(weights)
        lo, hi = min(lo, first), max(hi, last)
        if animation:
            frames = f"{math.floor(lo * fps + 1e-4)}:{math.ceil(hi * fps - 1e-4)}"
        name = g.doc.animations[k].name
        notes.append(f"clip {k}" + (f" '{name}'" if name else "") + f" imported at {fps:g} fps"
                     + (f" ({len(g.doc.animations)} clips in the file)"
                        if len(g.doc.animations) > 1 else ""))
    rotating_names = {g.names[n] for n in rotating}
    for entry in joints + transforms:
        if entry["name"] in rotating_names:
            entry["rotateInterpolation"] = "quaternion"
    skipped = [w for w, hit in (("materials/textures", g.doc.materials or g.doc.images),
                                ("cameras", g.doc.cameras)) if hit]
    if skipped:
        notes.append(f"not imported: {', '.join(skipped)}")
    header = {"source": g.path.name, "rigc": 1, "name": _spec_name(stem),
              "units": "m", "fps": float(fps)}
    if frames:
        header["frames"] = frames
    sections = {"joints": joints, "transforms": transforms, "meshes": meshes,
                "deformers": deformers}
    text, anim_write = _spec_with_animation(header, sections, animation, anim_keys,
                                            out.parent / f"{stem}{CURVE_FILE_SUFFIX}")
    writes += anim_write
    refuse_clobbering([("-o", out)] + [(f"-o ({what})", f) for f, what, _ in writes],
                      [("the glTF it imports", g.path)]
                      + [(f"a buffer file the glTF reads ({f.name})", f) for f in g.files[1:]])
    for file, _, write in writes:
        write()
        report.files.append(file)
    atomic_write_text(out, text)
    notes[:0] = g.notes
    report.files.insert(0, out)
    return report


def _spec_with_animation(header: dict, sections: dict, animation: dict, anim_keys: str,
                         anim_file: Path) -> tuple[str, list]:
    """(spec text, [(curve file, what, write it)] or []) with the clip's keys inline or in
    `anim_file`: inline up to INLINE_MAX_KEYS keys unless `anim_keys` forces either.

    Refuses (before anything is written) a spec larger than rigc reads back."""
    total = sum(len(keys) for keys, _ in animation.values())
    inline = anim_keys == "inline" or (anim_keys == "auto" and total <= INLINE_MAX_KEYS)
    if inline and total * _MIN_KEY_BYTES > MAX_FILE_BYTES:  # refused without writing it out
        raise SpecError(f"the clip's {total} keys inline would make the spec more than the "
                        f"{MAX_FILE_BYTES} bytes rigc reads; import without --inline-anim to "
                        "put the keys in a curve file; nothing was written", Mark("--inline-anim"))
    if inline or not animation:
        entries = {a: {"keys": _inline_keys(keys, rules), **rules}
                   for a, (keys, rules) in animation.items()}
        writes = []
    else:
        entries = {a: {"file": anim_file.name,
                       ("curve" if "tangents" in rules else "quaternionCurve"): a, **rules}
                   for a, (keys, rules) in animation.items()}
        arrays = {a: keys for a, (keys, _) in animation.items()}
        writes = [(anim_file, "animation curves", partial(save_curves, anim_file, arrays))]
    text = _spec_text(header, {**sections, "animation": entries})
    size = len(text.encode("utf-8"))
    if size > MAX_FILE_BYTES:
        hint = ("; import without --inline-anim to put the keys in a curve file"
                if inline and animation else " even with the animation in a curve file")
        raise SpecError(f"the imported spec would be {size} bytes, more than the "
                        f"{MAX_FILE_BYTES} bytes rigc reads{hint}; nothing was written",
                        Mark("-o"))
    return text, writes


def _inline_keys(keys: np.ndarray, rules: dict) -> list:
    """A curve's key rows as the spec writes them: [frame, value(, in, out slope)] for a
    scalar curve (rules with "tangents"), [frame, [x, y, z, w]] (CUBICSPLINE: and [in],
    [out] tangents) for a rotation."""
    if "tangents" in rules:
        return keys.tolist()
    rows = keys.tolist()
    return [[r[0]] + [r[i:i + 4] for i in range(1, len(r), 4)] for r in rows]


def _rigc_extra(node, key: str):
    """A value rigc's own exporter wrote in a node's extras (None for other files)."""
    extras = node.extras if isinstance(node.extras, dict) else {}
    return extras.get(key)


def _identity(rest) -> bool:
    t, rot, s = rest
    return bool(np.all(t == 0.0) and np.allclose(rot, np.eye(3), atol=1e-12)
                and np.all(s == 1.0))


def _spec_name(stem: str) -> str:
    name = _NAME.sub("_", stem) or "imported"
    return name if not name[0].isdigit() else f"n_{name}"


def _mesh(g: GltfFile, node: int, folder: Path, stem: str, notes: list[str], mesh: str,
          bound: bool = True):
    """(mesh entries, deformer entries, (file, what, write it)) for one mesh node named
    `mesh`: nothing is written until the import has checked every file it will write.

    A node without a skin moves its mesh by its own world matrix (glTF): that is a skin
    cluster of one influence, the node, with an identity bind pose; `bound=False` (a node
    that never moves from identity) gives the mesh no skin cluster at all."""
    from rigc.io.meshio import write_mesh

    n = g.doc.nodes[node]
    if n.skin is None:
        names, ibm = [g.names[node]], np.eye(4)[None]
    else:
        skin = g.doc.skins[n.skin]
        names = [g.names[j] for j in skin.joints]
        if skin.inverseBindMatrices is not None:
            ibm = g.accessor(skin.inverseBindMatrices, "inverse bind matrices", ("MAT4",))
            ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)
            if len(ibm) < len(names):
                raise SpecError(f"'{g.path}': skin {n.skin} has {len(ibm)} inverse bind "
                                f"matrices for {len(names)} joints", Mark(str(g.path)))
            ibm = ibm[:len(names)]
        else:
            ibm = np.repeat(np.eye(4)[None], len(names), axis=0)
    try:
        bind = np.linalg.inv(ibm)
    except np.linalg.LinAlgError:
        bind = np.full_like(ibm, np.nan)
    if not np.isfinite(bind).all():
        singular = next((j for j in range(len(ibm)) if np.linalg.matrix_rank(ibm[j]) < 4), 0)
        raise SpecError(f"'{g.path}': the inverse bind matrix of joint '{names[singular]}' "
                        "cannot be inverted", Mark(str(g.path)))
    prims = g.doc.meshes[n.mesh].primitives
    meshes, deformers, files = [], [], []
    for p, prim in enumerate(prims):
        name = mesh if len(prims) == 1 else f"{mesh}_{p}"
        what = f"mesh '{name}'"
        if (prim.mode if prim.mode is not None else 4) != 4:
            raise SpecError(f"'{g.path}': {what} is not a triangle list (mode {prim.mode}); "
                            "rigc imports triangles only", Mark(str(g.path)))
        pos = g.accessor(prim.attributes.POSITION, f"{what} POSITION", ("VEC3",), vertex=True)
        count = len(pos)
        faces = _triangles(g, prim, count, what)
        uvs = None
        if prim.attributes.TEXCOORD_0 is not None:
            uv = g.accessor(prim.attributes.TEXCOORD_0, f"{what} TEXCOORD_0", ("VEC2",),
                            vertex=True, rows=count)
            uvs = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])
        dense = np.zeros((count, len(names)))
        if n.skin is None:
            dense[:] = 1.0
        s = 0
        while n.skin is not None and getattr(prim.attributes, f"JOINTS_{s}", None) is not None:
            j = g.accessor(getattr(prim.attributes, f"JOINTS_{s}"), f"{what} JOINTS_{s}",
                           ("VEC4",), vertex=True, rows=count)
            w = g.accessor(getattr(prim.attributes, f"WEIGHTS_{s}"), f"{what} WEIGHTS_{s}",
                           ("VEC4",), vertex=True, rows=count)
            j = j.astype(np.int64)
            if j.size and (j.min() < 0 or j.max() >= len(names)):
                raise SpecError(f"'{g.path}': {what}: a joint index is out of range",
                                Mark(str(g.path)))
            np.add.at(dense, (np.repeat(np.arange(count), j.shape[1]), j.reshape(-1)),
                      w.reshape(-1))
            s += 1
        if s == 0 and n.skin is not None:
            raise SpecError(f"'{g.path}': {what} has no JOINTS_0/WEIGHTS_0", Mark(str(g.path)))
        sums = dense.sum(axis=1)
        empty = int((sums <= 0).sum())
        if empty:
            raise SpecError(f"'{g.path}': {empty} of {count} vertices of {what} have no skin "
                            "weight", Mark(str(g.path)))
        off = float(np.max(np.abs(sums - 1.0)))
        if off > 1e-6:
            notes.append(f"{what}: weights renormalised (sums were up to {off:.2g} from 1)")
        obj = folder / f"{stem}.{name}.obj"
        npz = folder / f"{stem}.{name}.weights.npz"
        files.append((obj, "mesh", partial(write_mesh, obj, pos, faces, uvs)))
        if bound:
            files.append((npz, "weights", partial(atomic_save_npz, npz, {"weights": dense})))
        used = int(max(1, (dense > 0).sum(axis=1).max()))
        meshes.append({"name": name, "file": obj.name})
        morph, morph_files = morph_deformer(g, node, prim, name, count, folder, stem, notes)
        deformers += morph  # before the skin cluster: glTF morphs in bind space
        files += morph_files
        if not bound:
            continue
        deformers.append({"type": "skinCluster", "mesh": name, "influences": names,
                          "weights": {"file": npz.name}, "maxInfluences": min(16, used),
                          "bindPose": {nm: [_clean(r) for r in m] for nm, m in zip(names, bind)}})
        if used > 16:
            notes.append(f"{what}: vertices with {used} influences kept to rigc's 16 strongest")
    return meshes, deformers, files


UNITS_PER_METRE = {"m": 1.0, "cm": 100.0}


def _triangles(g: GltfFile, prim, count: int, what: str) -> np.ndarray:
    """(F, 3) int64 faces of a triangle-list primitive of `count` vertices: its indices, or
    the vertices in threes when it has none; refused (located) unless they make whole
    triangles naming its own vertices."""
    if prim.indices is not None:
        indices = g.accessor(prim.indices, f"{what} indices", ("SCALAR",)).astype(np.int64)
    else:
        indices = np.arange(count, dtype=np.int64)
    if indices.size == 0 or indices.size % 3:
        raise SpecError(f"'{g.path}': {what}: {indices.size} triangle indices do not make "
                        "whole triangles", Mark(str(g.path)))
    if indices.min() < 0 or indices.max() >= count:
        raise SpecError(f"'{g.path}': {what}: a triangle names a vertex outside 0..{count - 1}",
                        Mark(str(g.path)))
    return indices.reshape(-1, 3)


def clip_layer(path: str | Path, clip: str | None = None):
    """An AnimationLayer: a glTF clip's channels onto the rig's nodes of the same names.

    A node's glTF local rotation Q(t) maps to rotate = JO⁻¹ · Q · RA⁻¹ in the
    node's rotate order (exact at key times; exact at any time on a node with
    rotateInterpolation: quaternion, which gets one quaternion curve), translations
    are converted from metres to the rig's units, scales kept. Names are
    matched after the import's clean-up (e.g. 'Bone.001' -> 'Bone_001').
    """
    from rigc.nodes.animation import AnimationLayer
    from rigc.nodes.transforms import QUATERNION_NODES

    g = GltfFile(path)
    k = g.clip(clip)
    if k is None:
        raise SpecError(f"'{path}' has no animation", Mark(str(path)))
    channels = g.channels(k)
    morph_notes = [f"morph-target weight animation of '{g.names[ch.target.node]}' not layered"
                   for ch in g.doc.animations[k].channels
                   if ch.target.path == "weights" and ch.target.node is not None]
    layer = AnimationLayer(source=Path(path), curves=lambda b: [])

    def curves(b):
        mark = Mark(str(path))
        unit = UNITS_PER_METRE[b.spec.units]
        found, missing = [], []
        notes: list[str] = []
        for n, paths in channels.items():
            name = _layer_target(g, n, b.nodes)
            node = b.nodes.get(name)
            if node is None or not node.is_transform:
                missing.append(name)
                continue
            quaternion = name in b.state.get(QUATERNION_NODES, {})
            for p, (times, values, interp) in paths.items():
                c = channel_curves(times, values, interp, p, b.spec.fps, False,
                                   node_rotation(node, "jointOrient"),
                                   node_rotation(node, "rotateAxis"), node.rotate_order, unit,
                                   notes, f"'{name}' {p}", quaternion=quaternion)
                found += [(f"{name}.{a}", _layer_curve(keys, rules), mark)
                          for a, (keys, rules) in c.items()]
        layer.notes[:] = g.notes + notes + morph_notes + (
            [f"glTF nodes not in the rig (ignored): {', '.join(missing)}"] if missing else [])
        if not found:
            raise SpecError(f"no animated node of '{path}' is a node of the rig", mark)
        return found

    layer.curves = curves
    return layer


def _layer_target(g: GltfFile, n: int, nodes: dict) -> str:
    """The rig node glTF node n animates: the node of its name, or, for a mesh without a
    skin, the `<name>_transform` its import kept (the mesh took the node's name)."""
    name = g.names[n]
    info = nodes.get(name)
    rigid = g.doc.nodes[n].mesh is not None and g.doc.nodes[n].skin is None
    if rigid and (info is None or not info.is_transform) and f"{name}_transform" in nodes:
        return f"{name}_transform"
    return name


def _layer_curve(keys: np.ndarray, rules: dict):
    """A curve of channel_curves as the spec model an animation layer carries."""
    from rigc.nodes.animation import CurveSpec, QuatCurveSpec

    if "tangents" in rules:
        return CurveSpec(keys=keys.tolist(), **rules)
    return QuatCurveSpec(keys=_inline_keys(keys, rules), **rules)
