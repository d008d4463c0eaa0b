"""rigc.io.meshio: vertex order and count exactly as in the file, UVs carried, errors located."""

import struct

import numpy as np
import pytest
import trimesh

from rigc.errors import EvalError, Mark, SpecError
from rigc.io.meshio import read_mesh, write_mesh

MARK = Mark("rig.yaml", 7, 3)

# Quad, UV seam (vertex 2 is used with vt 2 and vt 5), negative v and vt
# indices, a v//vn pentagon, an unreferenced vertex, and statements to ignore.
SEAM_OBJ = """\
# hand-written test mesh
mtllib none.mtl
o thing
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0 1.0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.25 0.75
vn 0 0 1
g group
usemtl m
s off
f 1/1/1 2/2/1 3/3/1 4/4/1
v 2 0 0
v 2 1 0
f -5/-1 -2/2 -1/1
f 3//1 2//1 5//1 6//1 4//1   # trailing comment
l 1 2
v 9 9 9
"""
SEAM_VERTICES = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0], [9, 9, 9]]
# Fan triangulation (p0, pi, pi+1) of each polygon, in file order.
SEAM_FACES = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [2, 1, 4], [2, 4, 5], [2, 5, 3]]
# Vertex 1 keeps its first UV (1, 0), not the later (0.25, 0.75); vertex 6 has none.
SEAM_UVS = [[0, 0], [1, 0], [1, 1], [0, 1], [1, 0], [0, 0], [0, 0]]


def _write(tmp_path, name, content):
    p = tmp_path / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    return p


def test_obj_seams_quads_negative_indices(tmp_path):
    m = read_mesh(_write(tmp_path, "seam.obj", SEAM_OBJ))
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64
    np.testing.assert_array_equal(m.vertices, SEAM_VERTICES)
    np.testing.assert_array_equal(m.faces, SEAM_FACES)
    np.testing.assert_array_equal(m.uvs, SEAM_UVS)


def test_obj_roundtrip_keeps_order(tmp_path):
    m = read_mesh(_write(tmp_path, "seam.obj", SEAM_OBJ))
    out = tmp_path / "out" / "again.obj"
    write_mesh(out, m.vertices, m.faces, m.uvs)
    m2 = read_mesh(out)
    np.testing.assert_array_equal(m2.vertices, SEAM_VERTICES)
    np.testing.assert_array_equal(m2.faces, SEAM_FACES)
    np.testing.assert_array_equal(m2.uvs, SEAM_UVS)


def test_obj_roundtrip_float32_exact_and_no_uvs(tmp_path):
    rng = np.random.default_rng(1)
    v32 = (rng.normal(size=(50, 3)) * 100).astype(np.float32)
    f = rng.integers(0, 50, size=(80, 3))
    write_mesh(tmp_path / "r.obj", v32, f)
    m = read_mesh(tmp_path / "r.obj")
    # 9 significant digits identify every float32 (and are within 5e-9 relative of float64).
    np.testing.assert_array_equal(m.vertices.astype(np.float32), v32)
    np.testing.assert_allclose(m.vertices, v32, rtol=6e-9, atol=0)
    np.testing.assert_array_equal(m.faces, f)
    assert m.uvs is None


def test_obj_matches_trimesh_without_uvs(tmp_path):
    # Without UVs trimesh keeps order too: an independent reader to compare with.
    rng = np.random.default_rng(2)
    v = rng.normal(size=(30, 3))
    f = rng.integers(0, 30, size=(40, 3))
    write_mesh(tmp_path / "t.obj", v, f)
    ours = read_mesh(tmp_path / "t.obj")
    theirs = trimesh.load(tmp_path / "t.obj", process=False, maintain_order=True)
    np.testing.assert_array_equal(ours.vertices, theirs.vertices)
    np.testing.assert_array_equal(ours.faces, theirs.faces)


PLY_ASCII = """\
ply
format ascii 1.0
comment quad + triangle + an unreferenced vertex, an extra face property
element vertex 6
property float x
property float y
property float z
property float u
property float v
element face 2
property list uchar int vertex_indices
property uchar flags
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 0 0
1 0 0 1 0
1 1 0 1 1
0 1 0 0 1
2 0 0 .5 .5
9 9 9 .25 .25
4 0 1 2 3 7
3 1 4 2 0
0 1
"""


def test_ply_ascii_polygons_unreferenced_vertex_uvs(tmp_path):
    m = read_mesh(_write(tmp_path, "q.ply", PLY_ASCII))
    np.testing.assert_array_equal(m.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [9, 9, 9]])
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    np.testing.assert_array_equal(m.uvs, [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.25, 0.25]])


def _binary_ply(endian, polys, vertices):
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    head = (
        f"ply\nformat {fmt} 1.0\nelement vertex {len(vertices)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {len(polys)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    body = b"".join(struct.pack(endian + "3f", *v) for v in vertices)
    body += b"".join(struct.pack(f"{endian}B{len(p)}i", len(p), *p) for p in polys)
    return head + body


@pytest.mark.parametrize("endian", ["<", ">"])
def test_ply_binary_mixed_polygons(tmp_path, endian):
    verts = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, -0.25]]
    p = _write(tmp_path, "b.ply", _binary_ply(endian, [[0, 1, 2, 3], [1, 4, 2]], verts))
    m = read_mesh(p)
    np.testing.assert_array_equal(m.vertices, verts)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    assert m.uvs is None


def test_ply_binary_uniform_quads(tmp_path):
    verts = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]]
    m = read_mesh(_write(tmp_path, "q.ply", _binary_ply("<", [[0, 1, 2, 3], [1, 4, 5, 2]], verts)))
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])


def test_ply_roundtrip_float64_exact_and_trimesh_reads_it(tmp_path):
    rng = np.random.default_rng(3)
    v = rng.normal(size=(40, 3))
    f = rng.integers(0, 40, size=(60, 3))
    uv = rng.random((40, 2))
    write_mesh(tmp_path / "r.ply", v, f, uv)
    m = read_mesh(tmp_path / "r.ply")
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_array_equal(m.faces, f)
    np.testing.assert_array_equal(m.uvs, uv)
    # trimesh (an independent reader) unmerges vertices when UVs are present,
    # so cross-check it on the same mesh without UVs.
    write_mesh(tmp_path / "r.ply", v, f)
    other = trimesh.load(tmp_path / "r.ply", process=False)
    np.testing.assert_array_equal(other.vertices, v)
    np.testing.assert_array_equal(other.faces, f)


def test_ply_written_by_trimesh(tmp_path):
    rng = np.random.default_rng(4)
    tm = trimesh.Trimesh(rng.normal(size=(20, 3)), rng.integers(0, 20, size=(30, 3)), process=False)
    for encoding in ("binary", "ascii"):
        p = _write(tmp_path, f"{encoding}.ply", trimesh.exchange.ply.export_ply(tm, encoding=encoding))
        m = read_mesh(p)
        # trimesh writes float32 coordinates.
        np.testing.assert_allclose(m.vertices, tm.vertices, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(m.faces, tm.faces)


# ------------------------------------------------------------------ errors


def _spec_error(path) -> SpecError:
    with pytest.raises(SpecError) as info:
        read_mesh(path, MARK)
    assert info.value.mark == MARK
    assert info.value.exit_code == 2
    return info.value


def test_missing_file(tmp_path):
    err = _spec_error(tmp_path / "x.obj")
    assert err.message == f"mesh file '{tmp_path / 'x.obj'}' not found"


@pytest.mark.parametrize("name", ["x.obj", "x.ply"])
def test_text_and_binary_garbage(tmp_path, name):
    garbage = bytes(np.random.default_rng(0).integers(0, 256, 600, np.uint8))
    for content in [b"hello world\nthis is not a mesh\n", garbage]:
        err = _spec_error(_write(tmp_path, name, content))
        assert err.message.startswith(f"'{tmp_path / name}' is not a readable mesh: ")


def test_directory_is_not_readable(tmp_path):
    (tmp_path / "d.obj").mkdir()
    assert "is not a readable mesh" in _spec_error(tmp_path / "d.obj").message


def test_non_finite_vertex(tmp_path):
    for bad in ["nan", "inf", "-inf"]:
        p = _write(tmp_path, "n.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 {bad} 0\nf 1 2 3\n")
        assert _spec_error(p).message == f"mesh '{p}' has non-finite vertex coordinates (vertex 3)"


def test_non_finite_ply_vertex(tmp_path):
    p = _write(tmp_path, "n.ply", _binary_ply("<", [[0, 1, 2]], [[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]))
    assert "non-finite vertex coordinates (vertex 1)" in _spec_error(p).message


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "line 4: face index 9 out of range (the file has 3 vertices)"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: face vertex index 0 out of range"),
        ("v 0 0 0\nv 1 0 0\nf -3 1 2\nv 0 1 0\n", "line 3: face vertex index -3 out of range"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/2 2/1 3/1\n", "texture index 2 out of range"),
        ("v 0 0 0\nv 1 a 0\n", "line 2: bad number 'a'"),
        ("v 0 0\n", "line 1: 'v' needs 3 coordinates"),
        ("v 0 0 0\nv 1 0 0\nf 1 2\n", "line 3: a face needs at least 3 vertices"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/x 2 3\n", "line 4: bad texture index"),
    ],
)
def test_obj_bad_content(tmp_path, text, fragment):
    assert fragment in _spec_error(_write(tmp_path, "bad.obj", text)).message


def test_no_faces(tmp_path):
    p = _write(tmp_path, "pts.obj", "v 0 0 0\nv 1 0 0\n")
    assert _spec_error(p).message == f"mesh '{p}' has no faces"


def test_ply_index_out_of_range_and_truncated(tmp_path):
    data = _binary_ply("<", [[0, 1, 5]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    p = _write(tmp_path, "r.ply", data)
    assert "face 0: face index 5 out of range (the file has 3 vertices)" in _spec_error(p).message
    p = _write(tmp_path, "t.ply", data[:-3])
    assert "is not a readable mesh: PLY data ends inside element 'face'" in _spec_error(p).message


def test_unsupported_extension(tmp_path):
    p = _write(tmp_path, "x.stl", "solid x\n")
    assert "unsupported format '.stl'" in _spec_error(p).message
    with pytest.raises(SpecError, match="unsupported format"):
        write_mesh(tmp_path / "y.fbx", np.zeros((3, 3)), [[0, 1, 2]])


def test_write_refuses_non_finite(tmp_path):
    v = np.array([[0, 0, 0], [1, np.nan, 0], [0, 1, 0]])
    with pytest.raises(EvalError, match=r"non-finite vertex coordinates \(vertex 1\)"):
        write_mesh(tmp_path / "n.obj", v, [[0, 1, 2]])
    assert not (tmp_path / "n.obj").exists()
    with pytest.raises(ValueError, match="face indices"):
        write_mesh(tmp_path / "i.ply", np.zeros((3, 3)), [[0, 1, 3]])
