"""Flesh kernels: jiggle (damped springs to a goal, volume kept) and skin sliding.

Pure numpy/scipy; they never see the spec. Each kernel advances a chunk of
frames: vectorised over vertices, looping over time only here. The jiggle also
has a compiled (numba) counterpart, rigc.kernels.flesh_jit, for an evaluation on
the compiled path (JiggleKernel.advance(..., compiled=True)); this module is its
float64 reference.

Jiggle: each vertex x follows its goal g (the skinned position) through a
spring and a dashpot acting on the *relative* motion u = x - g (flesh tied
to bone: moving at constant velocity with the body gives no lag):

    u'' + 2 zeta omega u' + omega^2 u = gravity - g'',
    omega^2 = stiffness / mass,  2 zeta omega = damping / mass.

Scheme (exponential integrator): the goal is known at frames and taken as
linear between them, so g'' is zero inside a frame and the relative velocity
takes a kick -(s_new - s_old) at each frame (s = the goal's velocity over the
frame). Inside a frame the linear system is advanced by its exact transition
matrix Phi(h) = expm(A h) (scipy's Pade approximant, to round-off): this is
unconditionally stable (spectral radius exp(-zeta omega h) <= 1, clamped to 1
against round-off) and has no numerical damping or period error. Error:
zero, to round-off, for a goal linear between frames (so for the spring part
substeps change nothing); a goal step between two frames is seen as a
one-frame ramp, whose response is the step response delayed by half a frame
to O((omega dt)^2). The non-linear parts - the per-vertex displacement limit
and the volume projection - are applied after each substep (first-order
operator splitting, O(h) per unit time), which is what substeps refine.
The kicks make |u| <= (sum over frames of |s_new - s_old|) / omega
without limits (the energy sqrt(u'^2 + omega^2 u^2) never grows between
kicks; the limit and the projections only remove energy).

Volume: the enclosed volume of a closed mesh is V = 1/6 sum_f a.(b x c);
the jiggle must not change it. After each substep the displacement is
projected onto the linearised constraint grad V . (u - u_ref) = 0, with
grad V from the last exact evaluation; at the end of every frame the exact
change dV = V(goal + w u) - V(goal) (over the faces touching the region) is
removed by a Newton step along a_i = w_i grad_i V: the minimum-norm normal
offset of the weighted vertices (a second and third step only while |dV|
exceeds 1e-4 of the mesh's volume). The relative velocity loses its
component along that direction (no volume rate, and never more energy).
Vertices at their displacement limit take part only tangentially (they
slide along their limit sphere); a vertex a correction pushes past its
limit is clamped back, so the limit is a hard bound at every frame. Every
correction is at most as large (L2) as the motion it corrects, so a surface
folded by a jiggle far beyond the flesh's thickness keeps finite values
(its volume is then only partly restored).

Sliding: a vertex keeps its (signed) distance h to a surface mesh while its
motion tangent to the surface relaxes toward the goal: each substep it is
carried with the surface (same triangle, barycentric coordinates and
height), moved by alpha = 1 - exp(-h_step / relax_time) of the way to the
goal, and projected back to distance h from its closest point on the
surface. Closest points: a k-d tree over triangle centroids proposes
candidates and an exact bound decides when to fall back to all triangles,
so the result is the true closest point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import scipy.sparse


# -- the damped oscillator -------------------------------------------------
def oscillator_transition(stiffness: float, damping: float, mass: float, h: float) -> np.ndarray:
    """Phi (2,2): (u, u') after h seconds of u'' = -(k/m) u - (c/m) u', exactly.

    The spectral radius is scaled back to 1 if round-off pushes it above (an
    undamped, very stiff spring); for damping > 0 it is exp(-zeta omega h) < 1.
    """
    import scipy.linalg  # imported when a jiggle runs, not with every rig

    a = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    phi = scipy.linalg.expm(a * h)
    rho = float(np.abs(np.linalg.eigvals(phi)).max())
    return phi / rho if rho > 1.0 else phi


def boundary_edges(faces: np.ndarray) -> int:
    """How many directed edges lack exactly one opposite partner (0: closed, oriented)."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(e.max()) + 1 if len(e) else 1
    fwd = e[:, 0] * n + e[:, 1]
    back = e[:, 1] * n + e[:, 0]
    uf, cf = np.unique(fwd, return_counts=True)
    dup = int((cf > 1).sum())
    return dup + int((~np.isin(back, uf)).sum())


def enclosed_volume(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Signed volume of closed meshes: points (..., V, 3) -> (...,) (outward faces: > 0)."""
    a, b, c = (points[..., faces[:, k], :] for k in range(3))
    return np.einsum("...fi,...fi->...", a, np.cross(b, c)) / 6.0


@dataclass
class VolumePatch:
    """The faces touching a vertex region of a closed mesh, in patch-local indices.

    patch: the mesh vertices those faces use (P,); faces: (Fp, 3) into patch;
    region: the region's vertices' positions in patch (R,); incidence: (R, Fp)
    sparse, summing a face's value into its region corners.
    """

    patch: np.ndarray
    faces: np.ndarray
    region: np.ndarray
    incidence: scipy.sparse.csr_matrix

    @classmethod
    def build(cls, faces: np.ndarray, region: np.ndarray, vertex_count: int) -> "VolumePatch":
        faces = np.asarray(faces, dtype=np.int64)
        in_region = np.zeros(vertex_count, dtype=bool)
        in_region[region] = True
        touching = faces[in_region[faces].any(axis=1)]
        patch = np.unique(touching)
        return cls.from_local(patch, np.searchsorted(patch, touching),
                              np.searchsorted(patch, region))

    @classmethod
    def from_local(cls, patch: np.ndarray, faces: np.ndarray, region: np.ndarray) -> "VolumePatch":
        import scipy.sparse  # imported when a volume patch is built, not with every rig

        faces = np.asarray(faces, dtype=np.int64)
        row_of = np.full(len(patch), -1)
        row_of[region] = np.arange(len(region))
        rows = row_of[faces].ravel()
        cols = np.repeat(np.arange(len(faces)), 3)
        keep = rows >= 0
        inc = scipy.sparse.csr_matrix((np.ones(int(keep.sum())), (rows[keep], cols[keep])),
                                      shape=(len(region), len(faces)))
        patch = np.asarray(patch, dtype=np.int64)
        return cls(patch, faces, np.asarray(region, dtype=np.int64), inc)

    def __post_init__(self):
        self._corners = [np.ascontiguousarray(self.faces[:, k]) for k in range(3)]
        self._buf = np.empty((13, len(self.faces)))
        self.full = len(self.region) == len(self.patch) and \
            bool(np.array_equal(self.region, np.arange(len(self.patch))))

    def change(self, p: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray]:
        """(V(p) - V(q), grad V at p for the region (3, R)); p, q: (3, P) patch points.
        The sums run over the patch's faces only: the rest of the closed mesh adds the
        same to both, so the difference is the whole mesh's.

        V = 1/6 sum_f a . ((b - a) x (c - a)) and grad_i V = 1/6 sum over i's faces
        of (b - a) x (c - a), exact for a vertex whose faces close around it
        (every region vertex of a closed mesh).
        """
        vol_p, area = self._faces(p)
        grad = np.stack([self.incidence @ area[k] for k in range(3)]) / 6.0
        vol_q, _ = self._faces(q)
        return (vol_p - vol_q) / 6.0, grad

    def _faces(self, pts: np.ndarray):
        """(6 V, twice the area vectors (3, F) in a scratch buffer) of (3, P) points."""
        b = self._buf
        i0, i1, i2 = self._corners
        a, e1, e2, area, t = b[0:3], b[3:6], b[6:9], b[9:12], b[12]
        for k in range(3):
            np.take(pts[k], i0, out=a[k])
            np.take(pts[k], i1, out=e1[k])
            np.take(pts[k], i2, out=e2[k])
        e1 -= a
        e2 -= a
        for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
            np.multiply(e1[i], e2[j], out=area[k])
            np.multiply(e1[j], e2[i], out=t)
            area[k] -= t
        return float(_inner(a, area)), area


# -- jiggle ------------------------------------------------------------------
@dataclass
class JiggleKernel:
    """Advance the relative displacement u of the region's vertices over frames.

    weights (R,) in (0, 1]: the output is goal + envelope * w * u; u_limit (R,):
    the bound on |u| (inf: none); volume: the patch for volume preservation, or
    None, and volume_scale the closed mesh's (rest) volume; gravity_offset (3,):
    the static sag gravity * mass / stiffness.
    Internally vectors are component-major (3, R), for contiguous arithmetic.
    """

    phi: np.ndarray
    substeps: int
    weights: np.ndarray
    u_limit: np.ndarray
    gravity_offset: np.ndarray
    region: np.ndarray | None  # None: every vertex of the mesh
    volume: VolumePatch | None
    volume_scale: float = 1.0

    STATE = ("u", "du", "u_ref", "a", "g_prev", "s_prev")

    @classmethod
    def initial(cls, n: int) -> dict[str, np.ndarray]:
        """The full state at the start frame for n region vertices (at rest on the goal)."""
        state = {k: np.zeros((n, 3)) for k in cls.STATE}
        state["flags"] = np.zeros(2)  # [start frame seen, goal velocity known]
        return state

    def advance(self, state: dict, goal: np.ndarray, fps: float, compiled: bool = False):
        """goal (C, V, 3): the mesh's goal points at consecutive frames. The first
        call's first frame is the start frame. Returns (u per frame (C, R, 3)
        float32, new state). compiled: run rigc.kernels.flesh_jit (numba) instead of
        this numpy reference; the two agree to round-off, each is deterministic."""
        if compiled:
            return self._advance_compiled(state, goal, fps)
        st = {k: np.ascontiguousarray(np.asarray(state[k], dtype=np.float64).T)
              for k in self.STATE}
        self._u, self._du = st["u"], st["du"]
        self._u_ref, self._a, g_prev, s_prev = st["u_ref"], st["a"], st["g_prev"], st["s_prev"]
        self._aa = _inner(self._a, self._a)
        self._a_ref = _inner(self._a, self._u_ref)
        started, have_s = bool(state["flags"][0]), bool(state["flags"][1])
        out = np.empty((len(goal), len(self.weights), 3), dtype=np.float32)
        for k in range(len(goal)):
            patch_goal, g = self._goal(goal[k])
            if not started:  # the start frame: at rest on the goal
                started = True
                if self.volume is not None:
                    self._exact(patch_goal)
            else:
                s = (g - g_prev) * fps
                if have_s:
                    self._du -= s
                    self._du += s_prev
                have_s = True
                for _ in range(self.substeps):
                    self._substep()
                if self.volume is not None:
                    self._exact(patch_goal)
                s_prev = s
            out[k] = self._u.T
            g_prev = g
        new = {"u": self._u, "du": self._du, "u_ref": self._u_ref, "a": self._a,
               "g_prev": g_prev, "s_prev": s_prev}
        new = {k: np.ascontiguousarray(v.T) for k, v in new.items()}
        new["flags"] = np.array([float(started), float(have_s)])
        return out, new

    def _advance_compiled(self, state: dict, goal: np.ndarray, fps: float):
        """advance through the compiled kernel: one call per chunk, the state copied (the
        caller's arrays stay as they were, as with the reference). Its threads: numba's
        (numba.set_num_threads), at most the cores this process may use (rigc.kernels.
        skin_threads.threads, as the skinning kernels'), so a farm worker pinned to one
        core runs one; the bits do not depend on it."""
        import numba

        from rigc.kernels.flesh_jit import advance  # first: it sets the threads' wait policy
        from rigc.kernels.skin_threads import threads

        new = {k: np.array(state[k], dtype=np.float64, order="C") for k in self.STATE}
        flags = np.array(state["flags"], dtype=np.float64)
        n = len(self.weights)
        vp = self.volume
        if vp is not None:
            patch, faces = vp.patch, vp.faces
            # each region vertex's faces, ascending: the incidence matrix's CSR rows
            ring_start, ring = vp.incidence.indptr, vp.incidence.indices
            take, in_patch = patch[vp.region], vp.region
        else:
            patch, faces = np.zeros(0, np.int64), np.zeros((0, 3), np.int64)
            ring_start = ring = in_patch = np.zeros(0, np.int64)
            take = np.arange(n) if self.region is None else self.region
        # read-only is fine (a broadcast view of the upstream slot): no copy of the chunk
        goal = np.require(goal, np.float32 if goal.dtype == np.float32 else np.float64, ["C"])
        out = np.empty((len(goal), n, 3), dtype=np.float32)
        ints = [np.ascontiguousarray(x, dtype=np.int64) for x in (take, patch, faces,
                                                                  ring_start, ring, in_patch)]
        before = numba.get_num_threads()
        numba.set_num_threads(max(1, min(threads(), before)))
        try:
            advance(new["u"], new["du"], new["u_ref"], new["a"], new["g_prev"], new["s_prev"],
                    flags, goal, *ints, np.ascontiguousarray(self.phi, dtype=np.float64).ravel(),
                    int(self.substeps), np.ascontiguousarray(self.weights, dtype=np.float64),
                    np.ascontiguousarray(self.u_limit, dtype=np.float64),
                    np.ascontiguousarray(self.gravity_offset, dtype=np.float64), float(fps),
                    float(self.volume_scale), out)
        finally:
            numba.set_num_threads(before)
        new["flags"] = flags
        return out, new

    def _goal(self, frame: np.ndarray):
        """(patch goal (3, P) or None, region goal (3, R)), float64, of one frame's (V, 3)
        goal; the goal may be float32 (from the compiled skinning kernels), the
        simulation is float64 throughout."""
        vp = self.volume
        if vp is not None:
            rows = frame if len(vp.patch) == len(frame) else frame[vp.patch]
            q = np.ascontiguousarray(rows.T, dtype=np.float64)
            return q, (q if vp.full else np.ascontiguousarray(q[:, vp.region]))
        rows = frame if self.region is None else frame[self.region]
        return None, np.ascontiguousarray(rows.T, dtype=np.float64)

    def _substep(self) -> None:
        p00, p01, p10, p11 = self.phi.ravel()
        u, du = self._u, self._du
        sag = self.gravity_offset
        if sag.any():
            u -= sag[:, None]
        new_u = p00 * u
        new_u += p01 * du
        du *= p11
        du += p10 * u
        u = self._u = new_u
        if sag.any():
            u += sag[:, None]
        held = self._limit()
        if self.volume is not None:
            d, dd = self._direction(held)
            if dd > 0.0:
                c = _inner(self._a, u) - self._a_ref
                _correct(u, d, c / dd, _norm(u - self._u_ref))
                du -= (_inner(d, du) / dd) * d

    def _exact(self, patch_goal: np.ndarray) -> None:
        """Remove the exact volume change (Newton steps, a second or third only while
        |dV| > 1e-4 of the mesh's volume); refresh the linearised projection."""
        vp, u = self.volume, self._u
        for _ in range(3):
            if vp.full:
                p = self.weights * u
                p += patch_goal
            else:
                p = patch_goal.copy()
                p[:, vp.region] += self.weights * u
            dv, grad = vp.change(p, patch_goal)
            self._a = grad * self.weights
            self._aa = _inner(self._a, self._a)
            d, dd = self._direction(self._at_limit())
            if dd > 0.0:
                _correct(u, d, dv / dd, _norm(u))
            self._limit()  # the limit is a hard bound at every frame
            if not abs(dv) > 1e-4 * self.volume_scale:
                break
        self._u_ref = u.copy()
        self._a_ref = _inner(self._a, u)

    def _direction(self, held: np.ndarray | None) -> tuple[np.ndarray, float]:
        """The volume correction's direction: a, made tangent to the limit sphere for the
        vertices held at their limit (they slide along it; a limit of 0 pins them); and
        its squared norm, which is also its inner product with a."""
        if held is None or not held.any():
            return self._a, self._aa
        r, n = self._radial()
        a = self._a
        d = a - np.where(held, np.einsum("ij,ij->j", a, n), 0.0) * n
        d[:, held & (r == 0)] = 0.0
        return d, _inner(d, d)

    def __post_init__(self):
        self._limited = bool(np.isfinite(self.u_limit).any())

    def _radial(self) -> tuple[np.ndarray, np.ndarray]:
        """(|u| (R,), u / |u| (3, R), 0 where u = 0)."""
        r = np.sqrt(np.einsum("ij,ij->j", self._u, self._u))
        return r, np.divide(self._u, r, out=np.zeros_like(self._u), where=r > 0)

    def _at_limit(self) -> np.ndarray | None:
        if not self._limited:
            return None
        r = np.sqrt(np.einsum("ij,ij->j", self._u, self._u))
        return r >= self.u_limit * (1.0 - 1e-12)

    def _limit(self) -> np.ndarray | None:
        """Clamp |u| to the limit in place: an inelastic stop (outward velocity removed).
        Returns the mask of vertices held at their limit (None: no limits)."""
        if not self._limited:
            return None
        r, n = self._radial()
        over = r > self.u_limit
        if over.any():
            self._u *= np.where(over, np.divide(self.u_limit, r, out=np.ones_like(r),
                                                where=over), 1.0)
            outward = np.where(over, np.maximum(np.einsum("ij,ij->j", self._du, n), 0.0), 0.0)
            self._du -= outward * n
        return over


def _inner(x: np.ndarray, y: np.ndarray) -> float:
    """Sum of x * y over every element, without a temporary (and without BLAS, whose
    threads only add latency at these sizes)."""
    return float(np.einsum("ij,ij->", x, y))


def _norm(x: np.ndarray) -> float:
    return float(np.sqrt(_inner(x, x)))


def _correct(u: np.ndarray, d: np.ndarray, step: float, cap: float) -> None:
    """u -= step * d, the correction's norm capped at `cap` (the motion it corrects): a
    surface folded by a huge jiggle cannot make the volume projection explode."""
    size = abs(step) * _norm(d)
    if size > cap:
        step *= cap / size
    u -= step * d


# -- closest points ----------------------------------------------------------
def closest_point_pairs(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Closest point of triangle (a, b, c) to p, pairwise over a leading axis.

    Returns (closest (N, 3), barycentric (N, 3)). Ericson, Real-Time Collision
    Detection 5.1.5 (Voronoi regions of vertices, edges, face). A degenerate
    triangle falls back to its closest vertex or edge.
    """
    ab, ac, ap = b - a, c - a, p - a
    bp, cp = p - b, p - c
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = np.nan_to_num(d1 / (d1 - d3))
        t_ac = np.nan_to_num(d2 / (d2 - d6))
        t_bc = np.nan_to_num((d4 - d3) / ((d4 - d3) + (d5 - d6)))
        den = va + vb + vc
        v_in = np.nan_to_num(vb / den)
        w_in = np.nan_to_num(vc / den)
    zero, one = np.zeros_like(d1), np.ones_like(d1)
    conds = [
        (d1 <= 0) & (d2 <= 0),
        (d3 >= 0) & (d4 <= d3),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),
        (d6 >= 0) & (d5 <= d6),
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0),
    ]
    bv = np.select(conds, [zero, one, t_ab, zero, zero, 1 - t_bc], v_in)
    bw = np.select(conds, [zero, zero, zero, one, t_ac, t_bc], w_in)
    bary = np.stack([1.0 - bv - bw, bv, bw], axis=-1)
    return a + bv[:, None] * ab + bw[:, None] * ac, bary


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


def closest_on_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                    candidates: int = 8):
    """Exact closest points of a triangle mesh: (closest (N,3), triangle (N,), bary (N,3)).

    The k nearest triangle centroids are tried first. A triangle's distance is at least
    its centroid's distance minus its reach (the largest centroid-to-corner distance),
    so a point whose best distance exceeds (k-th centroid distance - the largest reach)
    is retried against every triangle whose centroid lies within (best + largest reach).
    """
    from scipy.spatial import cKDTree  # imported when sliding runs, not with every rig

    tri = vertices[faces]  # (M, 3, 3)
    centroids = tri.mean(axis=1)
    reach = float(np.sqrt(((tri - centroids[:, None]) ** 2).sum(-1)).max())
    k = min(candidates, len(faces))
    tree = cKDTree(centroids)
    dist_c, idx = tree.query(points, k=k)
    idx = idx.reshape(len(points), k)
    dist_c = dist_c.reshape(len(points), k)
    closest, tri_idx, bary, dist = _best(points, tri, np.repeat(np.arange(len(points)), k),
                                         idx.ravel())
    if k < len(faces):
        redo = np.flatnonzero(dist > dist_c[:, -1] - reach)
        if len(redo):
            balls = tree.query_ball_point(points[redo], dist[redo] + reach * (1 + 1e-9))
            owner = np.repeat(redo, [len(b) for b in balls])
            c2, t2, b2, _ = _best(points, tri, owner, np.concatenate(balls).astype(np.int64))
            closest[redo], tri_idx[redo], bary[redo] = c2, t2, b2
    return closest, tri_idx, bary


def _best(points: np.ndarray, tri: np.ndarray, owner: np.ndarray, cand: np.ndarray):
    """Per point of `owner` (sorted, each listed at least once), its closest candidate."""
    t = tri[cand]
    c, bary = closest_point_pairs(points[owner], t[:, 0], t[:, 1], t[:, 2])
    d = _dot(c - points[owner], c - points[owner])
    order = np.lexsort((d, owner))
    first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
    return c[first], cand[first], bary[first], np.sqrt(d[first])


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (M, 3); a degenerate face gets (0, 0, 0)."""
    v = vertices[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def smooth_normals(vertices: np.ndarray, faces: np.ndarray, tri: np.ndarray,
                   bary: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) at surface points (triangle, barycentrics): area-weighted vertex
    normals interpolated. Why not the triangle's own normal: a point on an edge or corner
    is the closest point of every triangle that shares it, and which one the search
    reports turns on the last bit of its input; interpolated vertex normals agree there.
    A zero interpolation (a degenerate spot) falls back to the triangle's normal."""
    v = vertices[faces]
    area_normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    per_vertex = np.zeros_like(vertices, dtype=np.float64)
    for k in range(3):
        np.add.at(per_vertex, faces[:, k], area_normal)
    n = np.einsum("nk,nki->ni", bary, per_vertex[faces[tri]])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    fallback = face_normals(vertices, faces)[tri]
    return np.divide(n, length, out=fallback, where=length > 1e-300)


# -- sliding -----------------------------------------------------------------
@dataclass
class SlideKernel:
    """Keep the region's vertices at their start-frame distance to a surface.

    faces (M, 3): the surface's triangles; alpha: the fraction of the way to
    the goal per substep (1 - exp(-h / relax_time)). Continuous in its inputs
    (away from the surface's medial axis, where the closest point itself
    jumps): normals are interpolated (smooth_normals), and a point is put back
    along the line to its closest point, outward.
    """

    faces: np.ndarray
    substeps: int
    alpha: float
    region: np.ndarray

    def initial(self, goal: np.ndarray, surface: np.ndarray) -> dict[str, np.ndarray]:
        """goal (V,3), surface (S,3) at the start frame: bind heights, rest on the goal.
        Either may be float32 (the compiled skinning kernels); the state is float64."""
        x = np.asarray(goal[self.region], dtype=np.float64)
        surface = np.asarray(surface, dtype=np.float64)
        c, tri, bary = closest_on_mesh(x, surface, self.faces)
        side = np.sign(_dot(x - c, smooth_normals(surface, self.faces, tri, bary)))
        height = np.where(side < 0, -1.0, 1.0) * np.linalg.norm(x - c, axis=1)
        return {"x": x, "tri": tri.astype(np.float64), "bary": bary, "height": height,
                "g_prev": x.copy(), "s_prev": surface.copy(), "flags": np.zeros(1)}

    def advance(self, state: dict, goal: np.ndarray, surface: np.ndarray):
        """goal (C, V, 3), surface (C, S, 3) at consecutive frames (the first call's
        first frame is the start frame; either may be float32, the simulation is
        float64). Returns (x - goal per frame (C, R, 3) float32, new state)."""
        x = np.array(state["x"], dtype=np.float64)
        tri = np.asarray(state["tri"]).astype(np.int64)
        bary = np.array(state["bary"], dtype=np.float64)
        height = np.asarray(state["height"], dtype=np.float64)
        g_prev = np.array(state["g_prev"], dtype=np.float64)
        s_prev = np.array(state["s_prev"], dtype=np.float64)
        started = bool(state["flags"][0])
        out = np.empty((len(goal), len(self.region), 3), dtype=np.float32)
        for k in range(len(goal)):
            g = np.asarray(goal[k][self.region], dtype=np.float64)
            s = np.asarray(surface[k], dtype=np.float64)
            if started:
                for j in range(1, self.substeps + 1):
                    t = j / self.substeps
                    s_t = s_prev + t * (s - s_prev)
                    g_t = g_prev + t * (g - g_prev)
                    x, tri, bary = self._substep(x, tri, bary, height, g_t, s_t)
            started = True
            out[k] = x - g
            g_prev, s_prev = g, s
        new = {"x": x, "tri": tri.astype(np.float64), "bary": bary, "height": height,
               "g_prev": g_prev, "s_prev": s_prev, "flags": np.ones(1)}
        return out, new

    def _substep(self, x, tri, bary, height, goal, surface):
        corners = surface[self.faces[tri]]  # (R, 3, 3)
        carried = np.einsum("rk,rki->ri", bary, corners) \
            + height[:, None] * smooth_normals(surface, self.faces, tri, bary)
        relaxed = carried + self.alpha * (goal - carried)
        c, tri, bary = closest_on_mesh(relaxed, surface, self.faces)
        e = relaxed - c
        length = np.linalg.norm(e, axis=1)
        n = smooth_normals(surface, self.faces, tri, bary)
        scale = max(1.0, float(np.abs(surface).max()))
        outward = np.where(_dot(e, n) >= 0, 1.0, -1.0)  # inside: away from the point
        unit = np.divide(e, length[:, None], out=np.zeros_like(e), where=length[:, None] > 0)
        direction = np.where((length > 1e-12 * scale)[:, None], outward[:, None] * unit, n)
        return c + height[:, None] * direction, tri, bary


# -- bone proxy ----------------------------------------------------------------
def bone_frames(joint_world: np.ndarray, end_world: np.ndarray):
    """Per frame (origin (F,3), rotation (F,3,3) with X along the bone, length (F,)).

    X points from the joint to the end; Y is the joint's Y axis made
    perpendicular (its Z axis when Y is along the bone). A zero-length bone
    keeps the joint's own X axis.
    """
    origin = joint_world[..., :3, 3]
    axis = end_world[..., :3, 3] - origin
    length = np.linalg.norm(axis, axis=-1)
    joint_x = _unit(joint_world[..., :3, 0])
    x = np.where((length > 1e-12)[..., None], axis / np.maximum(length, 1e-300)[..., None],
                 joint_x)
    y = joint_world[..., :3, 1] - _dot(joint_world[..., :3, 1], x)[..., None] * x
    z_alt = joint_world[..., :3, 2] - _dot(joint_world[..., :3, 2], x)[..., None] * x
    weak = np.linalg.norm(y, axis=-1) < 1e-9 * np.maximum(np.linalg.norm(joint_world[..., :3, 1],
                                                                         axis=-1), 1e-300)
    y = _unit(np.where(weak[..., None], np.cross(z_alt, x), y))
    z = np.cross(x, y)
    return origin, np.stack([x, y, z], axis=-1), length


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def stretch_along_bone(local: np.ndarray, rest_length: float, length: np.ndarray) -> np.ndarray:
    """Bone-local points (S,3) -> (F,S,3): the part 0 <= x <= rest_length scales to the
    current length, the ends (caps) move rigidly with their end of the bone."""
    x = local[:, 0][None]
    length = np.asarray(length, dtype=np.float64)[:, None]
    sx = np.where(x < 0, x, np.where(x > rest_length, x + length - rest_length,
                                     x * length / rest_length))
    out = np.broadcast_to(local, (len(length),) + local.shape).copy()
    out[..., 0] = sx
    return out
