"""rigc.kernels.procedural: geometry checked against closed forms and trimesh."""

import numpy as np
import pytest
import trimesh

from rigc.kernels.procedural import capsule, grid, tube


def _tm(m):
    return trimesh.Trimesh(m.vertices, m.faces, process=False)


def _ngon_area(n, r):
    return 0.5 * n * r * r * np.sin(2 * np.pi / n)


BENT = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [14.0, 7.0, 0.0], [14.0, 9.0, 6.0]])
BENT_R = [2.0, 1.5, 1.0, 0.5]


def test_tube_counts_and_params():
    rps, sides = 5, 9
    m = tube(BENT, BENT_R, rings_per_segment=rps, sides=sides)
    n_rings = 3 * rps + 1
    assert m.vertices.shape == (n_rings * sides, 3)
    assert m.faces.shape == ((n_rings - 1) * sides * 2, 3)
    assert m.faces.dtype == np.int64 and m.ring.dtype == np.int64
    np.testing.assert_array_equal(m.ring, np.repeat(np.arange(n_rings), sides))
    # Arc length by hand: segment lengths 10, sqrt(16 + 49), sqrt(4 + 36).
    lengths = [10.0, np.sqrt(65.0), np.sqrt(40.0)]
    joints = np.concatenate([[0.0], np.cumsum(lengths)])
    expected = [joints[i] + k / rps * lengths[i] for i in range(3) for k in range(rps)] + [joints[-1]]
    np.testing.assert_allclose(m.param[::sides], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.uvs[::sides, 1], np.array(expected) / joints[-1], atol=1e-15)
    np.testing.assert_allclose(m.uvs[:sides, 0], np.arange(sides) / sides, atol=0)


def test_tube_vertices_at_radius_from_path():
    rps, sides = 4, 10
    m = tube(BENT, BENT_R, rings_per_segment=rps, sides=sides)
    rings = m.vertices.reshape(-1, sides, 3)
    d = np.diff(BENT, axis=0)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    for i in range(3):
        for k in range(rps):
            t = k / rps
            centre = BENT[i] + t * d[i]
            r = (1 - t) * BENT_R[i] + t * BENT_R[i + 1]
            off = rings[i * rps + k] - centre
            np.testing.assert_allclose(np.linalg.norm(off, axis=1), r, rtol=1e-12)
            # Ring plane: perpendicular to the segment, or to the mitre at a joint.
            normal = u[i] if k else (u[i] + (u[i - 1] if i else u[i]))
            np.testing.assert_allclose(off @ normal, 0.0, atol=1e-12)
            if k:  # interior rings: at radius r from the segment's line too
                dist = np.linalg.norm(np.cross(rings[i * rps + k] - BENT[i], u[i]), axis=1)
                np.testing.assert_allclose(dist, r, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(rings[-1] - BENT[-1], axis=1), BENT_R[-1], rtol=1e-12)


def test_straight_tube_along_x_starts_at_plus_y():
    r, sides = 1.5, 12
    m = tube(np.array([[1.0, 2.0, 3.0], [5.0, 2.0, 3.0]]), r, rings_per_segment=3, sides=sides)
    phi = 2 * np.pi * np.arange(sides) / sides
    for ring in range(4):
        centre = np.array([1.0 + 4.0 * ring / 3, 2.0, 3.0])
        expected = centre + r * np.stack([np.zeros(sides), np.cos(phi), np.sin(phi)], axis=1)
        np.testing.assert_allclose(m.vertices[ring * sides : (ring + 1) * sides], expected, atol=1e-14)


def test_uncapped_tube_faces_point_outward():
    m = tube(np.array([[0.0, 0, 0], [3.0, 0, 0]]), 1.0, rings_per_segment=2, sides=7)
    tm = _tm(m)
    radial = tm.triangles_center.copy()
    radial[:, 0] = 0.0
    assert (np.einsum("ij,ij->i", tm.face_normals, radial) > 0).all()


def test_planar_path_keeps_binormal():
    # In a path in the XY plane the transported frame only turns about Z, so
    # vertex sides/4 (phi = 90 deg) of every ring sits at centre + r * Z.
    path = np.array([[0.0, 0, 0], [4.0, 0, 0], [6.0, 3, 0], [5.0, 6, 0], [1.0, 7, 0]])
    sides, rps = 8, 3
    m = tube(path, 0.5, rings_per_segment=rps, sides=sides)
    rings = m.vertices.reshape(-1, sides, 3)
    centres = [path[i] + k / rps * (path[i + 1] - path[i]) for i in range(4) for k in range(rps)]
    centres = np.vstack(centres + [path[-1]])
    np.testing.assert_allclose(rings[:, sides // 4] - centres, np.tile([0, 0, 0.5], (len(centres), 1)), atol=1e-12)


def test_frame_does_not_twist_within_a_segment():
    m = tube(BENT, 1.0, rings_per_segment=4, sides=6)
    rings = m.vertices.reshape(-1, 6, 3)
    d = np.diff(BENT, axis=0)
    for i in range(3):
        offs = [rings[i * 4 + k] - (BENT[i] + k / 4 * d[i]) for k in range(1, 4)]
        np.testing.assert_allclose(offs[0], offs[1], atol=1e-12)
        np.testing.assert_allclose(offs[0], offs[2], atol=1e-12)


@pytest.mark.parametrize("sides", [3, 5, 12, 64])
def test_capped_straight_tube_volume_is_prism(sides):
    r, length = 1.25, 7.0
    path = np.array([[0.0, 0, 0], [2.0, 0, 0], [length, 0, 0]])  # a straight joint too
    m = tube(path, r, rings_per_segment=3, sides=sides, caps=True)
    tm = _tm(m)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume == pytest.approx(_ngon_area(sides, r) * length, rel=1e-9, abs=1e-9)
    np.testing.assert_array_equal(m.ring[-2:], [-1, -1])
    np.testing.assert_array_equal(m.param[-2:], [0.0, length])
    np.testing.assert_array_equal(m.vertices[-2:], [path[0], path[-1]])


def test_capped_volume_approaches_cylinder():
    r, length = 1.0, 3.0
    errors = []
    for sides in (8, 32, 128):
        vol = _tm(tube(np.array([[0.0, 0, 0], [0, 0, length]]), r, sides=sides, caps=True)).volume
        errors.append(abs(vol - np.pi * r * r * length))
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-2


def test_capped_bent_tube_is_closed_and_outward():
    tm = _tm(tube(BENT, BENT_R, sides=16, caps=True))
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0


def test_vertical_tube_start_frame():
    m = tube(np.array([[0.0, 0, 0], [0, 2.0, 0]]), 1.0, rings_per_segment=1, sides=4)
    # +Y cannot orient a vertical ring: first vertex at +Z, ring towards +X (b = Y x Z).
    np.testing.assert_allclose(m.vertices[:2], [[0, 0, 1], [1, 0, 0]], atol=1e-15)


@pytest.mark.parametrize(
    "path, radius, message",
    [
        ([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]], 1.0, "segment 1 has zero length"),
        ([[0, 0, 0], [1, 0, 0], [0, 0, 0]], 1.0, "folds straight back on itself at point 1"),
        ([[0, 0, 0], [1, 0, 0]], [1.0, 2.0, 3.0], "one value or 2 values"),
        ([[0, 0, 0], [1, 0, 0]], [1.0, 0.0], "radii must be finite and > 0"),
        ([[0, 0, 0]], 1.0, "N >= 2"),
        ([[0, 0, 0], [np.nan, 0, 0]], 1.0, "non-finite"),
    ],
)
def test_tube_errors(path, radius, message):
    with pytest.raises(ValueError, match=message):
        tube(np.array(path, dtype=float), radius)


def test_tube_bad_counts():
    with pytest.raises(ValueError, match="sides must be >= 3"):
        tube(np.array([[0.0, 0, 0], [1, 0, 0]]), 1.0, sides=2)
    with pytest.raises(ValueError, match="rings_per_segment must be an integer"):
        tube(np.array([[0.0, 0, 0], [1, 0, 0]]), 1.0, rings_per_segment=2.5)


def _capsule_volume(r, length, rings, sides, cap_rings):
    """Stack of regular n-gon frusta, each V = h/3 (A1 + A2 + sqrt(A1 A2))."""
    theta = np.arange(cap_rings + 1) * (np.pi / 2 / cap_rings)
    z = r * np.cos(theta)  # pole (theta 0) to equator
    rho = r * np.sin(theta)
    area = _ngon_area(sides, 1.0) * rho**2
    a1, a2 = area[:-1], area[1:]
    cap = np.sum((z[:-1] - z[1:]) / 3 * (a1 + a2 + np.sqrt(a1 * a2)))
    return 2 * cap + _ngon_area(sides, r) * length


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_capsule_closed_with_exact_volume(axis):
    r, length, rings, sides, cap_rings = 0.75, 2.5, 3, 10, 4
    centre = np.array([1.0, -2.0, 0.5])
    m = capsule(r, length, axis=axis, rings=rings, sides=sides, cap_rings=cap_rings, center=centre)
    tm = _tm(m)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume == pytest.approx(_capsule_volume(r, length, rings, sides, cap_rings), rel=1e-12)
    n_rings = rings + 1 + 2 * (cap_rings - 1)
    assert len(m.vertices) == n_rings * sides + 2
    np.testing.assert_array_equal(m.ring[-2:], [-1, -1])
    a = "xyz".index(axis)
    local = m.vertices - centre
    # Every vertex is at distance r from the axis segment [-L/2, L/2].
    along = np.clip(local[:, a], -length / 2, length / 2)
    nearest = np.zeros_like(local)
    nearest[:, a] = along
    np.testing.assert_allclose(np.linalg.norm(local - nearest, axis=1), r, rtol=1e-12)
    # param runs from the -axis pole (0) to the +axis pole (L + 2r), along the axis.
    np.testing.assert_allclose(m.param, local[:, a] + length / 2 + r, atol=1e-12)
    assert m.param.min() == 0.0 and m.param.max() == length + 2 * r


def test_capsule_single_cap_ring_is_cone():
    m = capsule(1.0, 2.0, rings=1, sides=4, cap_rings=1)
    assert len(m.vertices) == 2 * 4 + 2
    assert _tm(m).volume == pytest.approx(_capsule_volume(1.0, 2.0, 1, 4, 1), rel=1e-12)


def test_capsule_errors():
    with pytest.raises(ValueError, match="axis"):
        capsule(1.0, 1.0, axis="w")
    with pytest.raises(ValueError, match="> 0"):
        capsule(1.0, 0.0)


@pytest.mark.parametrize("plane, normal", [("xz", [0, 1, 0]), ("xy", [0, 0, 1]), ("yz", [1, 0, 0])])
def test_grid(plane, normal):
    m = grid(size=(4.0, 2.0), divisions=(4, 2), plane=plane, center=(1.0, 2.0, 3.0))
    assert m.vertices.shape == (15, 3) and m.faces.shape == (16, 3)
    ia, ib = "xyz".index(plane[0]), "xyz".index(plane[1])
    # Vertex (i, j) = index j * 5 + i, at centre + (i - 2) e_a + (j - 1) e_b.
    for j in range(3):
        for i in range(5):
            p = np.array([1.0, 2.0, 3.0])
            p[ia] += i - 2.0
            p[ib] += j - 1.0
            np.testing.assert_allclose(m.vertices[j * 5 + i], p, atol=1e-15)
    tri = m.vertices[m.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    np.testing.assert_allclose(unit, np.tile(normal, (16, 1)), atol=1e-15)
    assert _tm(m).area == pytest.approx(8.0, rel=1e-14)
    np.testing.assert_array_equal(m.ring, np.repeat([0, 1, 2], 5))
    np.testing.assert_allclose(m.param, np.repeat([0.0, 1.0, 2.0], 5))
    np.testing.assert_allclose(m.uvs[:5, 0], np.arange(5) / 4)


def test_deterministic_bit_identical():
    for make in (
        lambda: tube(BENT, BENT_R, sides=13, caps=True),
        lambda: capsule(0.3, 1.7, axis="z", center=(1, 2, 3)),
        lambda: grid((2.0, 3.0), (7, 5), "yz"),
    ):
        a, b = make(), make()
        for field in ("vertices", "faces", "uvs", "ring", "param"):
            assert getattr(a, field).tobytes() == getattr(b, field).tobytes()
        assert np.isfinite(a.vertices).all() and np.isfinite(a.uvs).all()
