"""Deterministic procedural meshes: tubes along joint paths, capsules, grids.

Scenario rigs build their meshes here instead of shipping files, so every
vertex index (and thus every weight and golden value) is fixed by the
parameters alone. Pure numpy; the same arguments give bit-identical arrays.

Ring layout (tube and capsule): vertices are ring-major, vertex
`r * sides + j` is vertex j of ring r, at
    centre_r + radius_r * (cos(phi_j) * n_r + sin(phi_j) * b_r),
    phi_j = 2 pi j / sides,  b_r = t_r x n_r,
where t_r is the path tangent at the ring and n_r the frame normal. For a
path along +X, n = +Y and b = +Z: the first vertex of each ring is at +Y
and the ring goes towards +Z (counter-clockwise seen from the +X end).
Cap centre vertices (ring -1) come after all ring vertices, start then end.
UVs: u = j / sides, v = param / total length; there is no duplicated seam
column (that would break watertightness), so the last strip's u wraps from
(sides-1)/sides back to 0.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# Below this sine of the angle between the tangent and +Y, +Y cannot orient
# the first ring and +Z is used instead.
_PARALLEL_EPS = 1e-6


@dataclass(frozen=True)
class ProceduralMesh:
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (M, 3) int64, counter-clockwise seen from outside
    uvs: np.ndarray  # (V, 2) float64
    ring: np.ndarray  # (V,) int64 ring index along the axis, -1 for cap centres
    param: np.ndarray  # (V,) float64 arc length along the path, in [0, total]


def _count(value: int, name: str, minimum: int) -> int:
    try:
        n = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if n < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {n}")
    return n


def _initial_normal(t: np.ndarray) -> np.ndarray:
    """Frame normal of the first ring: the part of +Y perpendicular to t.

    When t is within ~1e-6 rad of +-Y, the part of +Z is used instead (so a
    tube along +Y starts at +Z, ring towards +X).
    """
    n = np.array([0.0, 1.0, 0.0]) - t[1] * t
    if np.linalg.norm(n) <= _PARALLEL_EPS:
        n = np.array([0.0, 0.0, 1.0]) - t[2] * t
    return n / np.linalg.norm(n)


def _transport(n: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Carry normal n from unit tangent a to unit tangent b by the minimal rotation.

    R = c I + [w]x + w w^T / (1 + c) with w = a x b, c = a . b (requires
    c > -1, guaranteed by the callers: consecutive tangents are < 90 deg apart).
    Re-orthonormalised against b so round-off cannot accumulate.
    """
    w = np.cross(a, b)
    c = a @ b
    m = c * n + np.cross(w, n) + w * (w @ n) / (1.0 + c)
    m = m - (m @ b) * b
    return m / np.linalg.norm(m)


def _assemble(
    centres: np.ndarray,
    tangents: np.ndarray,
    normals: np.ndarray,
    radii: np.ndarray,
    params: np.ndarray,
    total: float,
    sides: int,
    caps: tuple[np.ndarray, np.ndarray] | None,
) -> ProceduralMesh:
    """Rings of `sides` vertices, quads split into two triangles, optional fan caps.

    `caps` is (start point, end point), with params 0 and `total`.
    """
    n_rings = len(centres)
    phi = 2.0 * np.pi * np.arange(sides) / sides
    binormals = np.cross(tangents, normals)
    offsets = np.cos(phi)[None, :, None] * normals[:, None, :] + np.sin(phi)[None, :, None] * binormals[:, None, :]
    vertices = (centres[:, None, :] + radii[:, None, None] * offsets).reshape(-1, 3)
    ring = np.repeat(np.arange(n_rings, dtype=np.int64), sides)
    param = np.repeat(params, sides)

    j = np.arange(sides)
    r = np.arange(n_rings - 1)[:, None]
    a = r * sides + j
    b = r * sides + (j + 1) % sides
    c = b + sides
    d = a + sides
    # The two triangles of each quad are adjacent, quads in ring order.
    faces = [np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=2).reshape(-1, 3)]

    if caps is not None:
        start, end = n_rings * sides, n_rings * sides + 1
        last = (n_rings - 1) * sides
        faces.append(np.stack([np.full(sides, start), (j + 1) % sides, j], -1))
        faces.append(np.stack([np.full(sides, end), last + j, last + (j + 1) % sides], -1))
        vertices = np.vstack([vertices, caps[0], caps[1]])
        ring = np.concatenate([ring, [-1, -1]])
        param = np.concatenate([param, [0.0, total]])
    uvs = np.stack([np.tile(j / sides, n_rings), param[: n_rings * sides] / total], axis=1)
    if caps is not None:
        uvs = np.vstack([uvs, [[0.5, 0.0], [0.5, 1.0]]])
    return ProceduralMesh(
        vertices=vertices,
        faces=np.concatenate(faces).astype(np.int64),
        uvs=uvs,
        ring=ring,
        param=param,
    )


def tube(
    path_points: np.ndarray,
    radius: float | Sequence[float],
    rings_per_segment: int = 8,
    sides: int = 12,
    caps: bool = False,
) -> ProceduralMesh:
    """A tube of circular rings along a polyline (N >= 2 points).

    Segment i gets `rings_per_segment` evenly spaced rings starting at point
    i, plus one final ring at the last point: (N-1) * rings_per_segment + 1
    rings. `radius` is one value or N values (one per point), interpolated
    linearly along arc length. Ring planes are perpendicular to the segment,
    except at interior points, where they are perpendicular to the mitre
    direction (the normalised sum of the two unit segment tangents); a ring
    there is a circle of the point's radius, so across a bend of angle a the
    cross-section narrows by cos(a/2) in the bend plane. Frames are
    parallel-transported (rotation minimising) from the first ring (see the
    module docstring for the start frame); a planar path keeps b constant.
    With caps=True each end gets a centre vertex and a triangle fan: the mesh
    is closed, with outward normals.

    Raises ValueError for zero-length segments, a path that folds straight
    back on itself, or non-positive radii.
    """
    rps = _count(rings_per_segment, "rings_per_segment", 1)
    sides = _count(sides, "sides", 3)
    p = np.asarray(path_points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise ValueError(f"tube path must be (N, 3) with N >= 2 points, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("tube path has non-finite coordinates")
    radii = np.asarray(radius, dtype=np.float64)
    if radii.ndim == 0:
        radii = np.full(len(p), float(radii))
    if radii.shape != (len(p),):
        raise ValueError(f"tube radius must be one value or {len(p)} values (one per path point), got {radii.shape}")
    if not (np.isfinite(radii).all() and (radii > 0).all()):
        raise ValueError(f"tube radii must be finite and > 0, got {radii.tolist()}")

    seg = np.diff(p, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    tiny = np.finfo(np.float64).eps * max(1.0, float(np.abs(p).max()))
    bad = np.flatnonzero(lengths <= tiny)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"tube path segment {i} has zero length (points {i} and {i + 1} coincide)")
    d = seg / lengths[:, None]
    mitre = d[:-1] + d[1:]
    mitre_len = np.linalg.norm(mitre, axis=1)
    bad = np.flatnonzero(mitre_len <= 1e-9)
    if bad.size:
        raise ValueError(f"tube path folds straight back on itself at point {int(bad[0]) + 1}")
    joint_t = np.vstack([d[:1], mitre / mitre_len[:, None], d[-1:]])

    # Parallel transport: joint 0 -> segment 0 -> joint 1 -> segment 1 -> ...
    # (a loop over path points, not frames: N is the number of joints).
    joint_n = [_initial_normal(d[0])]
    seg_n = []
    for i in range(len(d)):
        seg_n.append(_transport(joint_n[i], joint_t[i], d[i]))
        joint_n.append(_transport(seg_n[i], d[i], joint_t[i + 1]))
    joint_n_arr, seg_n_arr = np.array(joint_n), np.array(seg_n)

    seg_idx = np.repeat(np.arange(len(d)), rps)
    k = np.tile(np.arange(rps), len(d))
    frac = k / rps
    at_joint = k == 0
    centres = np.vstack([p[seg_idx] + frac[:, None] * seg[seg_idx], p[-1:]])
    tangents = np.vstack([np.where(at_joint[:, None], joint_t[seg_idx], d[seg_idx]), joint_t[-1:]])
    normals = np.vstack([np.where(at_joint[:, None], joint_n_arr[seg_idx], seg_n_arr[seg_idx]), joint_n_arr[-1:]])
    ring_r = np.concatenate([radii[seg_idx] * (1.0 - frac) + radii[seg_idx + 1] * frac, radii[-1:]])
    s_joint = np.concatenate([[0.0], np.cumsum(lengths)])
    params = np.concatenate([s_joint[seg_idx] + frac * lengths[seg_idx], s_joint[-1:]])
    return _assemble(centres, tangents, normals, ring_r, params, params[-1], sides, (p[0], p[-1]) if caps else None)


_AXES = {"x": 0, "y": 1, "z": 2}


def capsule(
    radius: float,
    length: float,
    axis: str = "x",
    rings: int = 8,
    sides: int = 12,
    cap_rings: int = 4,
    center: Sequence[float] = (0.0, 0.0, 0.0),
) -> ProceduralMesh:
    """A closed capsule: a cylinder of `length` between two hemispheres of `radius`.

    `length` is the distance between the hemisphere centres (as in
    trimesh.creation.capsule); the tip-to-tip extent is length + 2 * radius,
    and `param` runs from 0 at the -axis pole to that extent. The cylinder
    has `rings` + 1 rings; each hemisphere adds cap_rings - 1 latitude rings
    (evenly spaced in polar angle) and a pole vertex (ring -1). Ring frame as
    for a tube along +axis. Raises ValueError unless radius > 0 and length > 0.
    """
    if axis not in _AXES:
        raise ValueError(f"capsule axis must be one of 'x', 'y', 'z', got {axis!r}")
    rings = _count(rings, "rings", 1)
    sides = _count(sides, "sides", 3)
    cap_rings = _count(cap_rings, "cap_rings", 1)
    if not (np.isfinite(radius) and radius > 0 and np.isfinite(length) and length > 0):
        raise ValueError(f"capsule radius and length must be finite and > 0, got {radius}, {length}")
    o = np.asarray(center, dtype=np.float64)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise ValueError(f"capsule center must be 3 finite numbers, got {center!r}")
    t = np.zeros(3)
    t[_AXES[axis]] = 1.0

    theta = np.arange(1, cap_rings) * (0.5 * np.pi / cap_rings)  # polar angle from the pole
    half = 0.5 * length
    cap_axial, cap_r = radius * np.cos(theta), radius * np.sin(theta)
    axial = np.concatenate([-half - cap_axial, np.linspace(-half, half, rings + 1), half + cap_axial[::-1]])
    ring_r = np.concatenate([cap_r, np.full(rings + 1, float(radius)), cap_r[::-1]])
    n = len(axial)
    centres = o + axial[:, None] * t
    tangents = np.tile(t, (n, 1))
    normals = np.tile(_initial_normal(t), (n, 1))
    tip = half + radius
    return _assemble(centres, tangents, normals, ring_r, axial + tip, 2.0 * tip, sides, (o - tip * t, o + tip * t))


def grid(
    size: Sequence[float] = (1.0, 1.0),
    divisions: Sequence[int] = (10, 10),
    plane: str = "xz",
    center: Sequence[float] = (0.0, 0.0, 0.0),
) -> ProceduralMesh:
    """A flat grid in `plane` ("xy", "xz" or "yz"), facing +Z, +Y or +X respectively.

    With plane "ab", vertex (i, j) (i along a, j along b) has index
    j * (divisions[0] + 1) + i. `ring` is j and `param` the distance along
    b from the grid's edge, so grid weights can be built like tube weights.
    UVs: u = i / divisions[0], v = j / divisions[1].
    """
    if plane not in ("xy", "xz", "yz"):
        raise ValueError(f"grid plane must be 'xy', 'xz' or 'yz', got {plane!r}")
    da = _count(divisions[0], "divisions[0]", 1)
    db = _count(divisions[1], "divisions[1]", 1)
    sa, sb = (float(s) for s in size)
    if not (np.isfinite([sa, sb]).all() and sa > 0 and sb > 0):
        raise ValueError(f"grid size must be finite and > 0, got {tuple(size)}")
    o = np.asarray(center, dtype=np.float64)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise ValueError(f"grid center must be 3 finite numbers, got {center!r}")
    ia, ib = _AXES[plane[0]], _AXES[plane[1]]
    ua = np.linspace(0.0, sa, da + 1)
    vb = np.linspace(0.0, sb, db + 1)
    jj, ii = np.meshgrid(np.arange(db + 1), np.arange(da + 1), indexing="ij")
    vertices = np.tile(o, ((da + 1) * (db + 1), 1))
    vertices[:, ia] += ua[ii.ravel()] - 0.5 * sa
    vertices[:, ib] += vb[jj.ravel()] - 0.5 * sb

    i = np.arange(da)[None, :]
    j = np.arange(db)[:, None]
    v00 = j * (da + 1) + i
    v10, v01 = v00 + 1, v00 + da + 1
    v11 = v01 + 1
    tris = np.stack([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)], axis=2).reshape(-1, 3)
    if plane == "xz":  # X x Z = -Y: flip so the grid faces +Y
        tris = tris[:, ::-1]
    uvs = np.stack([ii.ravel() / da, jj.ravel() / db], axis=1)
    return ProceduralMesh(
        vertices=vertices,
        faces=np.ascontiguousarray(tris, dtype=np.int64),
        uvs=uvs,
        ring=jj.ravel().astype(np.int64),
        param=vb[jj.ravel()],
    )
