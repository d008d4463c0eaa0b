"""Dynamic curves: strands of points kept at their segment lengths (XPBD), pure numpy.

Each of S strands has N points (all strands of a set have the same N). Positions
are float64, internally point-major (N, S, 3) so that a loop along the strand
works on contiguous (S, 3) rows vectorised over the strands.

One frame of dt seconds is `substeps` substeps of h = dt / substeps. The rest
shape r (the animated curve: joints, parented points or mesh-rooted strands) is
known at frames and taken as linear between them, as are the colliders. A substep
(extended position-based dynamics, Macklin, Mueller & Chentanez 2016, "XPBD:
position-based simulation of compliant constrained dynamics"):

1. velocities: v += h g; then the velocity relative to the rest shape's motion
   decays by exp(-damping h) and the velocity relative to still air by
   exp(-drag h) (both exact exponential decays: unconditionally stable, and never
   adding energy);
2. prediction p = x + h v, then startCurveAttract a in [0, 1]: p += a_h (r - p) with
   a_h = 1 - (1 - a)^(1 / substeps) (so a is the fraction per frame whatever the
   substeps, and a = 1 puts the curve on its rest shape exactly, with no lag);
   locked points are put on their rest position (inverse mass 0);
3. `iterations` times: bending, then the segment lengths:
   - bending (XPBD, compliance alpha = 1 / stiffness): for each interior point
     the constraint C_i = p_{i-1} - 2 p_i + p_{i+1} - (r_{i-1} - 2 r_i + r_{i+1}),
     the curve's second difference against the rest shape's, with the energy
     U = stiffness / 2 |C|^2 per unit point mass (stiffness in 1/s^2; 0: no
     bending resistance). Solved Gauss-Seidel in three colours (constraints
     i = 0, 1, 2 mod 3 share no point), with the XPBD multiplier update
     dl = (-C - alpha~ l) / (w_{i-1} + 4 w_i + w_{i+1} + alpha~), alpha~ = alpha / h^2.
     The rest shape's second difference is taken in world space: exact for a
     straight rest curve, a small-angle approximation for a curved one swung far;
   - lengths: inextensible (compliance 0), |p_{i+1} - p_i| = L_i. The whole
     strand's constraints are solved together, not one by one: one Newton step
     of the projection (Goldenthal et al. 2007, "Efficient simulation of
     inextensible cloth"): with n_i the unit segment directions, the (N-1)
     multipliers solve the tridiagonal J W J^T lambda = -C (diagonal
     w_i + w_{i+1}, off-diagonal -w_{i+1} n_i . n_{i+1}; W the inverse masses: 1
     free, 0 locked) by the Thomas algorithm, and p_j += w_j (n_{j-1} l_{j-1} -
     n_j l_j). Newton converges quadratically: the default 2 iterations keep every
     length to ~1e-9 relative when bending does not fight (1e-4 is the tested bound
     during a shake with bending); more iterations make bending stiffer (Gauss-Seidel
     XPBD approaches the stiffness asked for as iterations grow);
4. colliders (spheres, capsules), after the constraints, so a collider wins over a
   length (which recovers in the next substeps): a free point inside is moved to
   the surface along the line from the sphere centre (the closest point of the
   capsule's axis); locked points are exempt;
5. v = (p - x) / h, x = p.

A strand whose base is locked and whose motion has no driver settles: gravity's
work goes into the constraints' directions at equilibrium (so a hanging chain
rests on the discrete catenary), damping and drag remove kinetic energy, and a
collision or projection only removes velocity along its direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: per-frame settings, in this order, as (C, 9) rows
SETTINGS = ("gravityX", "gravityY", "gravityZ", "stiffness", "startCurveAttract", "damping",
            "drag", "substeps", "iterations")
MAX_SUBSTEPS = 64
MAX_ITERATIONS = 64
#: the stability bound N |g| h^2 / L_min <= STABILITY (StrandKernel.stable_substeps)
STABILITY = 0.25


@dataclass
class StrandKernel:
    """lengths (S, N-1): rest segment lengths; inv_mass (N,): 1 free, 0 locked (the
    same points of every strand); sphere_radius (Ks,), capsule_radius (Kc,); fast: the
    compiled solver (rigc.kernels.strands_fast; None: when numba is there)."""

    lengths: np.ndarray
    inv_mass: np.ndarray
    sphere_radius: np.ndarray
    capsule_radius: np.ndarray
    fast: bool | None = None

    def stable_substeps(self, gravity: float, dt: float) -> int:
        """The fewest substeps (at most MAX_SUBSTEPS) with N |g| h^2 / L_min <= STABILITY.

        Why: the tension a strand carries is explicit in the projection (its direction
        is taken before the step), so a transverse zig-zag is stable only while the
        tension's displacement per substep, at most N |g| h^2 for N points hanging
        below, stays well under a segment length L (a wave-speed bound, like a CFL
        condition). Above about 0.5 a hanging chain zig-zags instead of settling
        (measured: 24 segments of 4.2 cm at 0.61, 12 of 1 cm at 0.57)."""
        if gravity <= 0:
            return 1
        bound = len(self.inv_mass) * gravity / (STABILITY * self._shortest())
        return int(min(max(np.ceil(dt * np.sqrt(bound)), 1), MAX_SUBSTEPS))

    def _shortest(self) -> float:
        if not hasattr(self, "_min_length"):
            self._min_length = float(np.min(self.lengths))
        return self._min_length

    def initial(self, rest: np.ndarray, spheres: np.ndarray, capsules: np.ndarray) -> dict:
        """Full state at the start frame: at rest on the rest shape (S, N, 3), at rest."""
        x = np.array(rest, dtype=np.float64)
        return {"x": x, "v": np.zeros_like(x), "r": x.copy(),
                "spheres": np.array(spheres, dtype=np.float64),
                "capsules": np.array(capsules, dtype=np.float64), "flags": np.zeros(1)}

    def advance(self, state: dict, rest: np.ndarray, settings: np.ndarray,
                spheres: np.ndarray, capsules: np.ndarray, fps: float):
        """rest (C, S, N, 3), settings (C, 9) (SETTINGS), spheres (C, Ks, 3) centres,
        capsules (C, Kc, 2, 3) axis ends, at consecutive frames; the first call's first
        frame is the start frame. Returns (positions (C, S, N, 3) float64, new state).
        `fast` (None: strands_fast.wanted()) runs the compiled solver."""
        from rigc.kernels import strands_fast

        x = np.array(state["x"], dtype=np.float64)
        v = np.array(state["v"], dtype=np.float64)
        r_prev = np.array(state["r"], dtype=np.float64)
        sph = np.array(state["spheres"], dtype=np.float64)
        cap = np.array(state["capsules"], dtype=np.float64)
        started = bool(state["flags"][0])
        consts = self.per_frame(settings, 1.0 / fps)
        w = np.asarray(self.inv_mass, dtype=np.float64)
        lengths = np.ascontiguousarray(self.lengths, dtype=np.float64)
        args = (x, v, r_prev, sph, cap, rest, consts, spheres,
                np.asarray(self.sphere_radius, dtype=np.float64), capsules,
                np.asarray(self.capsule_radius, dtype=np.float64), w, lengths, started)
        fast = strands_fast.wanted() if self.fast is None else self.fast
        out = strands_fast.advance(*args) if fast else self._advance(*args)
        new = {"x": x, "v": v, "r": r_prev, "spheres": sph, "capsules": cap,
               "flags": np.ones(1) if len(rest) or started else np.zeros(1)}
        return out, new

    def per_frame(self, settings: np.ndarray, dt: float) -> tuple:
        """The per-frame constants both solvers use, from the (C, 9) settings rows:
        (gravity (C, 3), stiffness, attraction per substep a_h, velocity kept per substep
        relative to the rest shape and to still air, substeps (C,) int64 (raised to the
        stability bound), iterations (C,) int64, substep length h)."""
        rows = [clean(row) for row in settings]
        g = np.ascontiguousarray(np.nan_to_num(np.asarray(settings, dtype=np.float64)[:, :3],
                                               nan=0.0, posinf=0.0, neginf=0.0))
        stiffness, attract, damping, drag = (np.array([r[k] for r in rows]) for k in range(4))
        substeps = np.array([max(r[4], self.stable_substeps(float(np.linalg.norm(gk)), dt))
                             for r, gk in zip(rows, g)], dtype=np.int64)
        iterations = np.array([r[5] for r in rows], dtype=np.int64)
        h = dt / substeps
        a_h = np.where(attract >= 1.0, 1.0, 1.0 - (1.0 - attract) ** (1.0 / substeps))
        return (g, stiffness, a_h, np.exp(-damping * h), np.exp(-drag * h), substeps,
                iterations, h)

    def _advance(self, x, v, r_prev, sph, cap, rest, consts, spheres, sphere_r, capsules,
                 capsule_r, w, lengths, started) -> np.ndarray:
        """The numpy reference of strands_fast.advance: the same contract, in place."""
        out = np.empty(rest.shape)
        xi, vi, ri = _inner(x), _inner(v), _inner(r_prev)
        lengths = np.ascontiguousarray(lengths.T)  # (N-1, S)
        for k in range(len(rest)):
            r = _inner(rest[k])
            if started:
                frame = [c[k] for c in consts]
                xi, vi = self._frame(xi, vi, ri, r, frame, sph, spheres[k], cap, capsules[k],
                                     w, lengths, sphere_r, capsule_r)
            started = True
            out[k] = np.swapaxes(xi, 0, 1)
            ri = r
            sph[:], cap[:] = spheres[k], capsules[k]
        x[:], v[:], r_prev[:] = np.swapaxes(xi, 0, 1), np.swapaxes(vi, 0, 1), np.swapaxes(ri, 0, 1)
        return out

    @staticmethod
    def _frame(x, v, r0, r1, frame, s0, s1, c0, c1, w, lengths, sphere_r, capsule_r):
        g, stiffness, a_h, keep_rel, keep_abs, substeps, iterations, h = frame
        alpha = 1.0 / (stiffness * h * h) if stiffness > 0 else None
        locked = w == 0
        for j in range(1, substeps + 1):
            t0, t1 = (j - 1) / substeps, j / substeps
            rp = r0 + t0 * (r1 - r0)
            r = r0 + t1 * (r1 - r0)
            goal_v = (r - rp) / h
            v = v + h * g
            v = goal_v + keep_rel * (v - goal_v)
            v *= keep_abs
            p = x + h * v
            if a_h > 0.0:
                p += a_h * (r - p)
            p[locked] = r[locked]
            lam = np.zeros((len(p), p.shape[1], 3)) if alpha is not None else None
            for _ in range(iterations):
                if alpha is not None and len(p) > 2:
                    _bend(p, r, w, alpha, lam)
                _lengths(p, lengths, w)
            _collide(p, locked, s0 + t1 * (s1 - s0), sphere_r, c0 + t1 * (c1 - c0), capsule_r)
            v = (p - x) / h
            x = p
        return x, v


def clean(settings) -> tuple[float, float, float, float, int, int]:
    """(stiffness, attract, damping, drag, substeps, iterations) of one frame's (9,) row,
    clamped to their ranges (an expression may write anything): stiffness, damping and
    drag >= 0, attract in [0, 1], substeps and iterations rounded into [1, 64]. A
    non-finite value counts as 0 (1 for the counts)."""
    s = np.nan_to_num(np.asarray(settings[3:], dtype=np.float64), nan=0.0, posinf=0.0,
                      neginf=0.0)
    return (max(float(s[0]), 0.0), min(max(float(s[1]), 0.0), 1.0), max(float(s[2]), 0.0),
            max(float(s[3]), 0.0), int(min(max(round(float(s[4])), 1), MAX_SUBSTEPS)),
            int(min(max(round(float(s[5])), 1), MAX_ITERATIONS)))


def _inner(a: np.ndarray) -> np.ndarray:
    """(S, N, 3) -> contiguous float64 (N, S, 3)."""
    return np.ascontiguousarray(np.swapaxes(np.asarray(a, dtype=np.float64), 0, 1))


def _bend(p: np.ndarray, r: np.ndarray, w: np.ndarray, alpha: float, lam: np.ndarray) -> None:
    """One XPBD Gauss-Seidel pass over the bending constraints, in place (see module)."""
    n = len(p)
    for colour in range(3):
        i = np.arange(1 + colour, n - 1, 3)
        if len(i) == 0:
            continue
        c = (p[i - 1] - 2.0 * p[i] + p[i + 1]) - (r[i - 1] - 2.0 * r[i] + r[i + 1])
        denom = (w[i - 1] + 4.0 * w[i] + w[i + 1] + alpha)[:, None, None]
        dl = (-c - alpha * lam[i]) / denom
        lam[i] += dl
        p[i - 1] += w[i - 1, None, None] * dl
        p[i] -= 2.0 * w[i, None, None] * dl
        p[i + 1] += w[i + 1, None, None] * dl


def _lengths(p: np.ndarray, lengths: np.ndarray, w: np.ndarray) -> None:
    """One Newton step of the inextensible projection, in place: p (N, S, 3), lengths
    (N-1, S), w (N,). A segment between two locked points has no multiplier."""
    d = p[1:] - p[:-1]
    ln = np.sqrt(np.einsum("msi,msi->ms", d, d))
    n = d / np.maximum(ln, 1e-300)[..., None]
    rhs = lengths - ln  # -C
    diag = np.broadcast_to((w[:-1] + w[1:])[:, None], ln.shape).copy()
    off = -w[1:-1, None] * np.einsum("msi,msi->ms", n[:-1], n[1:])  # A[m, m+1]
    fixed = diag == 0.0
    diag[fixed] = 1.0
    rhs = np.where(fixed, 0.0, rhs)
    lam = thomas(off, diag, rhs)
    wl = lam[..., None] * n  # (M, S, 3)
    p[:-1] -= w[:-1, None, None] * wl
    p[1:] += w[1:, None, None] * wl


def thomas(off: np.ndarray, diag: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve the symmetric tridiagonal systems A x = rhs, vectorised over the last axis:
    diag (M, S), off (M-1, S) = A[m, m+1] = A[m+1, m]. A is J W J^T, positive definite
    for a strand with a free point per segment, so no pivoting is needed."""
    m = len(diag)
    c = np.empty_like(diag)
    d = np.empty_like(rhs)
    c[0] = (off[0] / diag[0]) if m > 1 else 0.0
    d[0] = rhs[0] / diag[0]
    for i in range(1, m):
        denom = diag[i] - off[i - 1] * c[i - 1]
        if i < m - 1:
            c[i] = off[i] / denom
        d[i] = (rhs[i] - off[i - 1] * d[i - 1]) / denom
    for i in range(m - 2, -1, -1):
        d[i] -= c[i] * d[i + 1]
    return d


def _collide(p, locked, centres, sphere_r, caps, capsule_r) -> None:
    """Move free points out of the spheres (Ks, 3) and capsules (Kc, 2, 3), in place,
    colliders in order (where two overlap, the later one has the last word)."""
    free = ~locked
    for k in range(len(sphere_r)):
        _push_out(p, free, centres[k][None, None], sphere_r[k])
    for k in range(len(capsule_r)):
        a, b = caps[k, 0], caps[k, 1]
        ab = b - a
        length2 = float(ab @ ab)
        t = np.clip(((p - a) @ ab) / length2, 0.0, 1.0) if length2 > 0 else \
            np.zeros(p.shape[:2])
        _push_out(p, free, a + t[..., None] * ab, capsule_r[k])


def _push_out(p, free, centre, radius) -> None:
    """Points of `free` rows closer than radius to centre (broadcast to p) go to the
    surface, along the line from the centre (+Y from a point exactly at it)."""
    d = p - centre
    dist = np.sqrt(np.einsum("nsi,nsi->ns", d, d))
    inside = (dist < radius) & free[:, None]
    if not inside.any():
        return
    unit = np.where((dist > 0)[..., None], d / np.maximum(dist, 1e-300)[..., None],
                    np.array([0.0, 1.0, 0.0]))
    p[inside] = (np.broadcast_to(centre, p.shape) + radius * unit)[inside]


def energy(x: np.ndarray, v: np.ndarray, rest: np.ndarray, inv_mass: np.ndarray,
           gravity: np.ndarray, stiffness: float) -> float:
    """Total energy per unit point mass of the free points: kinetic + gravity + bending
    (the constraints' energy stiffness / 2 |C|^2); x, v, rest (S, N, 3)."""
    free = inv_mass > 0
    kinetic = 0.5 * float((v[:, free] ** 2).sum())
    potential = -float((x[:, free] @ gravity).sum())
    bend = 0.0
    if stiffness > 0 and x.shape[1] > 2:
        c = np.diff(x, 2, axis=1) - np.diff(rest, 2, axis=1)
        bend = 0.5 * stiffness * float((c ** 2).sum())
    return kinetic + potential + bend


def rotation_between(a: np.ndarray, b: np.ndarray, fallback_axis: np.ndarray) -> np.ndarray:
    """(..., 3, 3) smallest rotations taking unit vectors a onto b (..., 3); half a turn
    about fallback_axis (made perpendicular to a) where b = -a."""
    axis = np.cross(a, b)
    c = np.einsum("...i,...i->...", a, b)
    anti = c < -1.0 + 1e-12
    perp = fallback_axis - np.einsum("...i,...i->...", fallback_axis, a)[..., None] * a
    perp /= np.maximum(np.linalg.norm(perp, axis=-1, keepdims=True), 1e-300)
    k = 1.0 / np.where(anti, 1.0, 1.0 + c)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    cross = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                      np.stack([-y, x, zero], -1)], -2)
    eye = np.broadcast_to(np.eye(3), cross.shape)
    rot = eye + cross + (cross @ cross) * k[..., None, None]
    half_turn = 2.0 * perp[..., :, None] * perp[..., None, :] - eye
    return np.where(anti[..., None, None], half_turn, rot)
