"""Mesh files (.obj, .ply) with vertex order preserved exactly.

Skin weights, blend-shape deltas and golden files are indexed by vertex, so
a mesh must load with exactly the vertices of the file, in file order: no
merging, no reordering, no splitting, no dropping of unreferenced vertices.

Both readers are our own, small and strict, because trimesh (5.x) does not
keep that promise:
- OBJ: by default it splits vertices along UV seams; with
  `maintain_order=True` it keeps the count but assigns per-vertex UVs from
  the wrong corners.
- PLY: with UVs it unmerges vertices (`fix_texture`) and drops unreferenced
  ones; mixed triangle/quad faces are reordered (triangles first), and a
  binary PLY with mixed polygon sizes does not load at all.

Polygons are fan-triangulated (p0, pi, pi+1), winding kept, faces in file
order. Per-vertex UVs: a vertex used by corners with different UVs (a UV
seam) keeps the FIRST UV seen for it (faces in file order, corners in
polygon order), because a rigger's mesh must not gain vertices; vertices no
UV'd corner uses get (0, 0). `uvs` is None when the file has no UVs.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rigc.errors import EvalError, Mark, SpecError
from rigc.io.atomic import atomic_write_bytes, atomic_write_text
from rigc.regular_files import read_regular

MAX_MESH_BYTES = 2 << 30  # 2 GiB of OBJ/PLY text or binary: far beyond any rig's mesh


@dataclass(frozen=True)
class MeshData:
    """A triangle mesh as stored in a file, vertex order untouched."""

    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (M, 3) int64
    uvs: np.ndarray | None  # (V, 2) float64, or None


class _Unreadable(Exception):
    """Raised by the parsers; read_mesh turns it into a located SpecError."""


# ---------------------------------------------------------------- reading


def read_mesh(path: str | os.PathLike[str], mark: Mark | None = None) -> MeshData:
    """Read a .obj or .ply file; every problem is a SpecError at `mark`."""
    name = str(path)
    p = Path(path)
    parser = _PARSERS.get(p.suffix.lower())
    if parser is None:
        raise SpecError(f"mesh file '{name}' has unsupported format '{p.suffix}' (expected .obj or .ply)", mark)
    if not p.exists():
        raise SpecError(f"mesh file '{name}' not found", mark)
    try:  # regular files only: a FIFO would block, a device never end
        data = read_regular(p, MAX_MESH_BYTES, "mesh file")
    except OSError as exc:
        raise SpecError(f"'{name}' is not a readable mesh: {exc.strerror or exc}", mark) from None
    try:
        vertices, corners, sizes, uvs = parser(data)
    except _Unreadable as exc:
        raise SpecError(f"'{name}' is not a readable mesh: {exc}", mark) from None
    return _finish(name, mark, vertices, corners, sizes, uvs)


def _finish(
    name: str,
    mark: Mark | None,
    vertices: np.ndarray,
    corners: np.ndarray,
    sizes: np.ndarray,
    uvs: np.ndarray | None,
) -> MeshData:
    """Checks shared by both formats, then fan triangulation."""
    if len(vertices) == 0 and len(sizes) == 0:
        raise SpecError(f"'{name}' is not a readable mesh: no vertices or faces found", mark)
    if len(vertices) == 0:
        raise SpecError(f"mesh '{name}' has no vertices", mark)
    if len(sizes) == 0:
        raise SpecError(f"mesh '{name}' has no faces", mark)
    bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if bad.size:
        raise SpecError(f"mesh '{name}' has non-finite vertex coordinates (vertex {bad[0]})", mark)
    if uvs is not None:
        bad = np.flatnonzero(~np.isfinite(uvs).all(axis=1))
        if bad.size:
            raise SpecError(f"mesh '{name}' has non-finite UV coordinates (vertex {bad[0]})", mark)
    return MeshData(vertices=vertices, faces=_fan(corners, sizes), uvs=uvs)


def _fan(corners: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given as flat corner indices and polygon sizes."""
    starts = np.cumsum(sizes) - sizes
    counts = sizes - 2
    first = np.repeat(starts, counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    return np.stack([corners[first], corners[first + k], corners[first + k + 1]], axis=1).astype(np.int64)


def _first_uv_per_vertex(n_vertices: int, corner_v: np.ndarray, corner_uv: np.ndarray) -> np.ndarray:
    """uvs[i] = UV of the first corner that uses vertex i (corners in file order)."""
    uvs = np.zeros((n_vertices, 2))
    used, first = np.unique(corner_v, return_index=True)
    uvs[used] = corner_uv[first]
    return uvs


def _parse_obj(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Strict OBJ: v, vt and f are read; vn and every other statement ignored.

    Face corners are v, v/vt, v/vt/vn or v//vn; negative indices count back
    from the last vertex defined before the face. A positive index may refer
    to a vertex defined later in the file.
    """
    if b"\0" in data:
        raise _Unreadable("binary data, not OBJ text")
    v_rows: list[list[str]] = []
    v_lines: list[int] = []
    vt_rows: list[list[str]] = []
    vt_lines: list[int] = []
    corner_v: list[int] = []
    corner_t: list[int] = []
    sizes: list[int] = []
    v_max = (0, 0)  # (largest positive 1-based vertex index, its line)
    t_max = (0, 0)
    for lineno, raw in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        key = tokens[0]
        if key == "v":
            if len(tokens) < 4:
                raise _Unreadable(f"line {lineno}: 'v' needs 3 coordinates")
            v_rows.append(tokens[1:4])
            v_lines.append(lineno)
        elif key == "vt":
            if len(tokens) < 2:
                raise _Unreadable(f"line {lineno}: 'vt' needs a coordinate")
            vt_rows.append((tokens[1:3] + ["0"])[:2])
            vt_lines.append(lineno)
        elif key == "f":
            if len(tokens) < 4:
                raise _Unreadable(f"line {lineno}: a face needs at least 3 vertices")
            for tok in tokens[1:]:
                parts = tok.split("/")
                if len(parts) > 3:
                    raise _Unreadable(f"line {lineno}: bad face corner '{tok}'")
                vi = _obj_index(parts[0], len(v_rows), "vertex", tok, lineno)
                if vi >= len(v_rows) and vi + 1 > v_max[0]:
                    v_max = (vi + 1, lineno)
                ti = -1
                if len(parts) > 1 and parts[1]:
                    ti = _obj_index(parts[1], len(vt_rows), "texture", tok, lineno)
                    if ti >= len(vt_rows) and ti + 1 > t_max[0]:
                        t_max = (ti + 1, lineno)
                corner_v.append(vi)
                corner_t.append(ti)
            sizes.append(len(tokens) - 1)
    if v_max[0] > len(v_rows):
        raise _Unreadable(f"line {v_max[1]}: face index {v_max[0]} out of range (the file has {len(v_rows)} vertices)")
    if t_max[0] > len(vt_rows):
        raise _Unreadable(
            f"line {t_max[1]}: texture index {t_max[0]} out of range (the file has {len(vt_rows)} 'vt' entries)"
        )
    vertices = _obj_floats(v_rows, v_lines, 3)
    tex = _obj_floats(vt_rows, vt_lines, 2)
    cv = np.asarray(corner_v, dtype=np.int64)
    ct = np.asarray(corner_t, dtype=np.int64)
    has_uv = ct >= 0
    uvs = _first_uv_per_vertex(len(vertices), cv[has_uv], tex[ct[has_uv]]) if has_uv.any() else None
    return vertices, cv, np.asarray(sizes, dtype=np.int64), uvs


def _obj_index(text: str, count: int, what: str, tok: str, lineno: int) -> int:
    """0-based index from an OBJ 1-based (or negative, relative) index."""
    try:
        i = int(text)
    except ValueError:
        raise _Unreadable(f"line {lineno}: bad {what} index in face corner '{tok}'") from None
    if i > 0:
        return i - 1
    if i < 0 and count + i >= 0:
        return count + i
    raise _Unreadable(f"line {lineno}: face {what} index {i} out of range ({count} defined so far)")


def _obj_floats(rows: list[list[str]], lines: list[int], width: int) -> np.ndarray:
    try:
        return np.array(rows, dtype=np.float64).reshape(len(rows), width)
    except ValueError:
        for row, lineno in zip(rows, lines):
            for tok in row:
                try:
                    float(tok)
                except ValueError:
                    raise _Unreadable(f"line {lineno}: bad number '{tok}'") from None
        raise


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_PLY_UV_NAMES = [("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t")]
_PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


@dataclass
class _PlyElement:
    name: str
    count: int
    props: list[tuple[str, str, str | None]]  # (name, value type, list count type or None)


def _parse_ply(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """PLY (ascii, binary little/big endian): 'vertex' x y z [+ UV], 'face' index lists.

    UVs are read from per-vertex properties (s/t, u/v, texture_u/texture_v);
    per-corner 'texcoord' lists and all other elements are ignored.
    """
    fmt, elements, body = _ply_header(data)
    values = _ply_ascii(body, elements) if fmt == "ascii" else _ply_binary(body, elements, fmt)
    vertex = values.get("vertex")
    if vertex is None or not {"x", "y", "z"} <= vertex.keys():
        raise _Unreadable("no 'vertex' element with x, y, z")
    vertices = np.stack([np.asarray(vertex[k], dtype=np.float64) for k in "xyz"], axis=1)
    uvs = None
    for su, sv in _PLY_UV_NAMES:
        if su in vertex and sv in vertex:
            uvs = np.stack([np.asarray(vertex[su], np.float64), np.asarray(vertex[sv], np.float64)], axis=1)
            break
    face = values.get("face", {})
    lists = [face[k] for k in _PLY_FACE_LISTS if k in face]
    polys = lists[0] if lists else []
    if isinstance(polys, np.ndarray):  # uniform binary lists: (M, n)
        sizes = np.full(len(polys), polys.shape[1], dtype=np.int64)
        corners = polys.reshape(-1)
    else:
        sizes = np.array([len(p) for p in polys], dtype=np.int64)
        corners = np.concatenate(polys).astype(np.int64) if polys else np.zeros(0, np.int64)
    small = np.flatnonzero(sizes < 3)
    if small.size:
        raise _Unreadable(f"face {small[0]} has fewer than 3 vertices")
    bad = np.flatnonzero((corners < 0) | (corners >= len(vertices)))
    if bad.size:
        f = int(np.searchsorted(np.cumsum(sizes), bad[0], side="right"))
        raise _Unreadable(
            f"face {f}: face index {corners[bad[0]]} out of range (the file has {len(vertices)} vertices)"
        )
    return vertices, corners, sizes, uvs


def _ply_header(data: bytes) -> tuple[str, list[_PlyElement], bytes]:
    if not (data.startswith(b"ply\n") or data.startswith(b"ply\r\n")):
        raise _Unreadable("not a PLY file (no 'ply' magic line)")
    end = data.find(b"end_header")
    nl = data.find(b"\n", end)
    if end < 0 or nl < 0:
        raise _Unreadable("PLY header has no 'end_header'")
    fmt = ""
    elements: list[_PlyElement] = []
    for line in data[:end].decode("ascii", errors="replace").splitlines()[1:]:
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "format" and len(tok) >= 2:
            fmt = tok[1]
        elif tok[0] == "element" and len(tok) == 3 and tok[2].isdigit():
            elements.append(_PlyElement(tok[1], int(tok[2]), []))
        elif tok[0] == "property" and elements and len(tok) == 5 and tok[1] == "list":
            if tok[2] not in _PLY_TYPES or tok[3] not in _PLY_TYPES:
                raise _Unreadable(f"PLY header: unknown type in '{line.strip()}'")
            elements[-1].props.append((tok[4], _PLY_TYPES[tok[3]], _PLY_TYPES[tok[2]]))
        elif tok[0] == "property" and elements and len(tok) == 3 and tok[1] in _PLY_TYPES:
            elements[-1].props.append((tok[2], _PLY_TYPES[tok[1]], None))
        else:
            raise _Unreadable(f"PLY header: cannot read '{line.strip()}'")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise _Unreadable(f"PLY header: unknown format '{fmt}'")
    return fmt, elements, data[nl + 1 :]


def _ply_ascii(body: bytes, elements: list[_PlyElement]) -> dict[str, dict]:
    """Every element's properties: scalars as arrays, lists as lists of arrays."""
    try:
        tokens = np.array(body.split(), dtype=np.float64)
    except ValueError:
        raise _Unreadable("PLY body has a token that is not a number") from None
    pos = 0
    out: dict[str, dict] = {}
    for el in elements:
        if all(ctype is None for _, _, ctype in el.props):
            n = el.count * len(el.props)
            if pos + n > len(tokens):
                raise _Unreadable(f"PLY data ends inside element '{el.name}'")
            block = tokens[pos : pos + n].reshape(el.count, len(el.props))
            out[el.name] = {name: block[:, j] for j, (name, _, _) in enumerate(el.props)}
            pos += n
            continue
        cols: dict[str, list] = {name: [] for name, _, _ in el.props}
        try:
            for _ in range(el.count):
                for name, _, ctype in el.props:
                    if ctype is None:
                        cols[name].append(tokens[pos])
                        pos += 1
                    else:
                        n = int(tokens[pos])
                        if n < 0 or pos + 1 + n > len(tokens):
                            raise IndexError
                        cols[name].append(tokens[pos + 1 : pos + 1 + n].astype(np.int64))
                        pos += 1 + n
        except IndexError:
            raise _Unreadable(f"PLY data ends inside element '{el.name}'") from None
        out[el.name] = cols
    return out


def _ply_binary(body: bytes, elements: list[_PlyElement], fmt: str) -> dict[str, dict]:
    """Scalar-only elements in one np.frombuffer; elements with lists item by item."""
    endian = "<" if fmt == "binary_little_endian" else ">"
    pos = 0
    out: dict[str, dict] = {}
    try:
        for el in elements:
            if all(ctype is None for _, _, ctype in el.props):
                dtype = np.dtype([(name, endian + vtype) for name, vtype, _ in el.props])
                block = np.frombuffer(body, dtype=dtype, count=el.count, offset=pos)
                out[el.name] = {name: block[name] for name, _, _ in el.props}
                pos += dtype.itemsize * el.count
                continue
            uniform = _ply_uniform_lists(body, el, endian, pos)
            if uniform is not None:
                out[el.name], pos = uniform
                continue
            cols: dict[str, list] = {name: [] for name, _, _ in el.props}
            for _ in range(el.count):
                for name, vtype, ctype in el.props:
                    if ctype is None:
                        cols[name].append(np.frombuffer(body, endian + vtype, 1, pos)[0])
                        pos += np.dtype(vtype).itemsize
                    else:
                        (n,) = struct.unpack_from(endian + np.dtype(ctype).char, body, pos)
                        pos += np.dtype(ctype).itemsize
                        cols[name].append(np.frombuffer(body, endian + vtype, n, pos).astype(np.int64))
                        pos += n * np.dtype(vtype).itemsize
            out[el.name] = cols
    except (ValueError, struct.error):
        raise _Unreadable(f"PLY data ends inside element '{el.name}'") from None
    return out


def _ply_uniform_lists(
    body: bytes, el: _PlyElement, endian: str, pos: int
) -> tuple[dict[str, np.ndarray], int] | None:
    """Fast path: an element that is one list property whose lists all have the
    length of the first (all triangles, all quads). None when it does not apply."""
    if len(el.props) != 1 or el.count == 0:
        return None
    name, vtype, ctype = el.props[0]
    (n,) = np.frombuffer(body, endian + ctype, 1, pos)
    dtype = np.dtype([("n", endian + ctype), ("i", endian + vtype, (int(n),))])
    if n <= 0 or pos + dtype.itemsize * el.count > len(body):
        return None
    block = np.frombuffer(body, dtype=dtype, count=el.count, offset=pos)
    if not (block["n"] == n).all():
        return None
    return {name: block["i"].astype(np.int64)}, pos + dtype.itemsize * el.count


_PARSERS = {".obj": _parse_obj, ".ply": _parse_ply}


# ---------------------------------------------------------------- writing


def write_mesh(
    path: str | os.PathLike[str],
    vertices: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray | None = None,
) -> None:
    """Write a triangle mesh atomically, format by extension.

    .obj is text with '%.9g' numbers (round-trips float32 exactly; float64
    to ~9 significant digits). .ply is binary little-endian with double
    coordinates (round-trips float64 exactly) and UVs as s/t.
    Non-finite values are refused (EvalError); bad shapes are a ValueError.
    """
    name = str(path)
    suffix = Path(path).suffix.lower()
    if suffix not in _PARSERS:
        raise SpecError(f"cannot write mesh '{name}': unsupported format '{suffix}' (expected .obj or .ply)")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"vertices must be (V, 3) with V >= 1, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be (M, 3) integers with M >= 1, got {f.shape} {f.dtype}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"face indices must lie in [0, {len(v)})")
    uv = None if uvs is None else np.asarray(uvs, dtype=np.float64)
    if uv is not None and uv.shape != (len(v), 2):
        raise ValueError(f"uvs must be (V, 2) = ({len(v)}, 2), got {uv.shape}")
    for what, arr in (("vertex", v), ("UV", uv)):
        if arr is not None and not np.isfinite(arr).all():
            first = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
            raise EvalError(f"refusing to write '{name}': non-finite {what} coordinates (vertex {first})")
    if suffix == ".obj":
        atomic_write_text(path, _obj_text(v, f.astype(np.int64), uv))
    else:
        atomic_write_bytes(path, _ply_bytes(v, f.astype(np.int64), uv))


def _obj_text(v: np.ndarray, f: np.ndarray, uv: np.ndarray | None) -> str:
    buf = io.StringIO()
    buf.write("# written by rigc\n")
    np.savetxt(buf, v, fmt="v %.9g %.9g %.9g")
    if uv is None:
        np.savetxt(buf, f + 1, fmt="f %d %d %d")
    else:
        np.savetxt(buf, uv, fmt="vt %.9g %.9g")
        np.savetxt(buf, np.repeat(f + 1, 2, axis=1), fmt="f %d/%d %d/%d %d/%d")
    return buf.getvalue()


def _ply_bytes(v: np.ndarray, f: np.ndarray, uv: np.ndarray | None) -> bytes:
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if uv is not None:
        fields += [("s", "<f8"), ("t", "<f8")]
    vert = np.zeros(len(v), dtype=fields)
    vert["x"], vert["y"], vert["z"] = v.T
    if uv is not None:
        vert["s"], vert["t"] = uv.T
    face = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = f
    props = "".join(f"property double {name}\n" for name, _ in fields)
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment written by rigc\n"
        f"element vertex {len(v)}\n{props}"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    return header.encode("ascii") + vert.tobytes() + face.tobytes()
