"""The spline IK op and its curve math (pure numpy; ctrl (F|1, C, 3)); spec and
semantics: rigc.nodes.ik_spline."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rigc.kernels.bspline import BSpline
from rigc.kernels.rotation import quat_multiply, quat_normalize, quat_to_matrix
from rigc.ops.ik_chain import Chain, ChainBatchOp, ChainOp, Reader

_TINY = 1e-12


class SplineBasis:
    """A clamped B-spline basis on [knots[p], knots[-p-1]], with dense samples
    (the search grid), per-span power-basis coefficients (fast evaluation at
    per-frame parameters) and Gauss-Legendre nodes (arc length). Control
    points come with each call."""

    def __init__(self, knots: np.ndarray, degree: int, samples: int):
        knots = np.asarray(knots, dtype=np.float64)
        spline = BSpline(knots, degree).basis
        self.degree = degree
        self.lo, self.hi = knots[degree], knots[-degree - 1]
        self.u = np.linspace(self.lo, self.hi, samples)
        self.sample_basis = spline(self.u)
        breaks = np.unique(knots[degree:-degree])
        self.starts = breaks[:-1]
        # c(u) = sum_m coef[j, m] (u - starts[j])^m on span j: Taylor terms at the span start
        self.power = np.stack([spline(self.starts, m) / np.prod(np.arange(1, m + 1))
                               for m in range(degree + 1)], axis=1)  # (J, p+1, C)
        x, w = np.polynomial.legendre.leggauss(8)
        half = np.diff(breaks)[:, None] / 2
        nodes = (breaks[:-1, None] + half * (x + 1)).ravel()
        self.arc_basis, self.arc_weights = spline(nodes, 1), (half * w).ravel()

    def coefficients(self, ctrl: np.ndarray) -> np.ndarray:
        """(F, J, p+1, 3) power-basis coefficients of control points (F, C, 3)."""
        J, m, C = self.power.shape
        return (self.power.reshape(J * m, C) @ ctrl).reshape(ctrl.shape[0], J, m, 3)

    def at(self, coef: np.ndarray, u: np.ndarray, tangent: bool = False) -> np.ndarray:
        """Points (F,3), or first derivatives, at per-frame parameters u (F,)."""
        u = np.clip(u, self.lo, self.hi)
        j = np.clip(np.searchsorted(self.starts, u, side="right") - 1, 0, len(self.starts) - 1)
        a = coef[np.arange(len(u)), j]  # (F, p+1, 3)
        s = (u - self.starts[j])[:, None]
        if tangent:
            out = self.degree * a[:, -1]
            for m in range(self.degree - 1, 0, -1):
                out = out * s + m * a[:, m]
            return out
        out = a[:, -1]
        for m in range(self.degree - 1, -1, -1):
            out = out * s + a[:, m]
        return out

    def length(self, ctrl: np.ndarray) -> np.ndarray:
        """Arc length (F,)."""
        return np.linalg.norm(self.arc_basis @ ctrl, axis=-1) @ self.arc_weights


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > _TINY, v / np.where(n > _TINY, n, 1.0), fallback)


def place_on_curve(curve: SplineBasis, ctrl: np.ndarray, lengths: np.ndarray,
                   fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (F,N,3) on the curve: joint 0 at its start, joint i+1
    at the first parameter past joint i with |c(u) - p_i| = lengths[:, i]
    (F,N-1); past the curve's end, along its end tangent (`fallback` (F,3),
    unit, where the curve is degenerate). Also returns (F,) bool: the end
    joint ran on past the curve's end."""
    F = lengths.shape[0]
    ctrl = np.broadcast_to(ctrl, (F,) + ctrl.shape[1:])
    X = curve.sample_basis @ ctrl  # (F,S,3)
    Xc = np.ascontiguousarray(np.moveaxis(X, -1, 0))  # (3,F,S): fast gathers and sums
    U = curve.u
    rows = np.arange(F)
    coef = curve.coefficients(ctrl)
    end = X[:, -1]
    tangent = _unit(curve.at(coef, np.full(F, curve.hi), tangent=True),
                    _unit(end - X[:, 0], fallback))
    p, u, k = X[:, 0], np.full(F, curve.lo), np.zeros(F, dtype=int)
    off = np.zeros(F, dtype=bool)
    # The exit cannot come before the samples whose distance from p along the
    # polyline (via sample k+1) reaches L: search a few samples from there,
    # then the whole rest of the curve where that finds nothing.
    step = np.sqrt(np.sum(np.diff(Xc, axis=2) ** 2, axis=0))
    arc = np.concatenate([np.zeros((F, 1)), np.cumsum(step, axis=1)], axis=1)  # (F,S)
    window = np.arange(8)
    last = len(U) - 1
    joints = [p]
    for L in lengths.T:
        nxt = np.minimum(k + 1, last)
        reach = arc[rows, nxt] + L - _norm(X[rows, nxt] - p)
        first = np.maximum(np.sum(arc < reach[:, None], axis=1) - 1, nxt)
        kk, found = _first_beyond(Xc, p, L, k, np.minimum(first[:, None] + window, last))
        again = np.flatnonzero(~found & ~off)
        if again.size:
            kk[again], found[again] = _first_beyond(Xc[:, again], p[again], L[again], k[again],
                                                    np.arange(len(U))[None])
        found &= ~off
        inner = kk - 1 > k
        lo = np.where(inner, U[kk - 1], u)
        d_lo = np.where(inner, _norm(X[rows, kk - 1] - p), 0.0)
        d_hi = _norm(X[rows, kk] - p)
        guess = lo + (U[kk] - lo) * (L - d_lo) / np.maximum(d_hi - d_lo, _TINY)
        root = _chord_root(curve, coef, p, L, lo, U[kk], guess, found)
        ahead = end - p
        b = _dot(tangent, ahead)
        t = np.sqrt(np.maximum(b * b - _dot(ahead, ahead) + L * L, 0.0)) - b
        p = np.where(found[:, None], curve.at(coef, root), end + t[:, None] * tangent)
        k = np.where(found, kk - 1, k)
        u = np.where(found, root, u)
        off |= ~found
        joints.append(p)
    return np.stack(joints, axis=1), off


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def stretch_to_curve(curve: SplineBasis, ctrl: np.ndarray, lengths: np.ndarray,
                     fallback: np.ndarray, iterations: int = 12) -> np.ndarray:
    """place_on_curve with every bone scaled by one factor per frame, chosen
    so the end joint lands on the curve's end: secant steps on the factor from
    arc length / chain length, on the end joint's signed distance to the
    curve's end (negative short of it). Stops at 1e-12 of the chain length."""
    F = len(lengths)
    ctrl = np.broadcast_to(ctrl, (F,) + ctrl.shape[1:])
    total = lengths.sum(axis=1)
    end = (curve.sample_basis[-1] @ ctrl)

    def miss(scale):
        P, off = place_on_curve(curve, ctrl, lengths * scale[:, None], fallback)
        gap = np.linalg.norm(P[:, -1] - end, axis=-1)
        return P, np.where(off, gap, -gap)

    s0 = np.maximum(curve.length(ctrl), _TINY * total) / total
    P, g0 = miss(s0)
    s1 = s0 * (1.0 - g0 / (s0 * total))
    for _ in range(iterations):
        if np.all(np.abs(g0) <= 1e-12 * total):
            break
        s1 = np.maximum(s1, 1e-6 * s0)
        P1, g1 = miss(s1)
        better = np.abs(g1) < np.abs(g0)
        P = np.where(better[:, None, None], P1, P)
        slope = (g1 - g0) / np.where(s1 != s0, s1 - s0, 1.0)
        step = np.where(slope > 0, s1 - g1 / np.where(slope > 0, slope, 1.0), s1)
        s0, g0 = np.where(better, s1, s0), np.where(better, g1, g0)
        s1 = step
    return P


def _first_beyond(Xc, p, L, k, candidates):
    """Per frame, the first sample index among `candidates` ((F|1, W), rising)
    past k with |X - p| >= L (samples Xc (3,F,S)), and whether there is one."""
    idx = np.broadcast_to(candidates, (len(p), candidates.shape[1]))
    rows = np.arange(len(p))[:, None]
    d2 = sum((Xc[c][rows, idx] - p[:, c, None]) ** 2 for c in range(3))
    beyond = (d2 >= (L * L)[:, None]) & (idx > k[:, None])
    return idx[rows[:, 0], np.argmax(beyond, axis=1)], beyond.any(axis=1)


def _chord_root(curve: SplineBasis, coef, p, L, lo, hi, u, active, iterations: int = 64):
    """u in [lo, hi] with g(u) = |c(u) - p|^2 - L^2 = 0, g(lo) < 0 <= g(hi):
    Newton steps, bisection where a step leaves the bracket; frames stop
    once |g| <= 1e-13 L^2 (or when their bracket collapses)."""
    u = np.clip(u, lo, hi)
    todo = np.flatnonzero(active)
    for _ in range(iterations):
        if todo.size == 0:
            break
        if todo.size < len(u):
            c, x, a, b, Lt, pt = coef[todo], u[todo], lo[todo], hi[todo], L[todo], p[todo]
        else:
            c, x, a, b, Lt, pt = coef, u, lo, hi, L, p
        r = curve.at(c, x) - pt
        g = _dot(r, r) - Lt * Lt
        going = (np.abs(g) > 1e-13 * Lt * Lt) & (b - a > 4e-16 * (1.0 + np.abs(b)))
        if not going.all():
            todo, x, a, b, r, g, c = (v[going] for v in (todo, x, a, b, r, g, c))
        dg = 2.0 * _dot(r, curve.at(c, x, tangent=True))
        below = g < 0
        a, b = np.where(below, x, a), np.where(below, b, x)
        step = x - g / np.where(dg != 0.0, dg, np.inf)
        u[todo] = np.where((step >= a) & (step <= b), step, 0.5 * (a + b))
        lo[todo], hi[todo] = a, b
    return u


def spline_rotations(P, Rw, P_new, roll, twist) -> np.ndarray:
    """World rotations (F,N,3,3): smallest swing of each FK bone onto its new
    bone, then the linear roll (radians) about it in the joint's X sense."""
    N = P.shape[1]
    a = _unit(np.diff(P, axis=1), np.array([1.0, 0.0, 0.0]))
    a_new = _unit(np.diff(P_new, axis=1), a)
    a, a_new = np.broadcast_arrays(a, a_new)
    R = Rw[:, :-1]
    # swing quaternion (a x b, 1 + a.b), normalised; half a turn about the
    # joint's Z (or Y) axis made perpendicular to a when b = -a
    z, y = R[..., :, 2], R[..., :, 1]
    pz, py = z - _dot(z, a)[..., None] * a, y - _dot(y, a)[..., None] * a
    h = np.where((_norm(pz) >= 0.5)[..., None], pz, py)
    h = h / _norm(h)[..., None]
    w = 1.0 + _dot(a, a_new)
    anti = (w < 1e-12)[..., None]
    swing = quat_normalize(np.where(anti, np.concatenate([h, np.zeros_like(w)[..., None]], -1),
                                    np.concatenate([np.cross(a, a_new), w[..., None]], -1)))
    frac = np.arange(N - 1) / (N - 2) if N > 2 else np.ones(1)
    sense = np.where(_dot(R[..., :, 0], a) < 0.0, -1.0, 1.0)
    half = 0.5 * sense * (roll[:, None] + twist[:, None] * frac)
    spin = np.concatenate([a_new * np.sin(half)[..., None], np.cos(half)[..., None]], -1)
    delta = quat_to_matrix(quat_multiply(spin, swing))
    delta = np.concatenate([delta, delta[:, -1:]], axis=1)
    return delta @ Rw


@dataclass
class SplineIkOp(ChainOp):
    """ChainOp inputs, then roll, twist, ikBlend, stretch, then the curve's
    sources: one world matrix per CV node (mode nodes) or per influence
    (mode skin); none for a static curve."""

    OPCODE = "ikSpline"
    knots: np.ndarray = None
    degree: int = 3
    samples: int = 64
    mode: str = "static"  # static | nodes | skin
    ctrl_rest: np.ndarray = None  # (C,3)
    bind_inverse: np.ndarray = None  # (J,4,4) skin
    weights: np.ndarray = None  # (C,J) skin

    def build_runtime(self) -> "SplineBasis":
        return SplineBasis(self.knots, self.degree, self.samples)

    def run(self, env, ctx) -> None:
        read = self.read(env)
        P_new = place_on_curve(self.state(), read.ctrl, read.lengths, read.fallback)[0]
        self.finish(env, read, P_new)

    def read(self, env) -> "SplineRead":
        """This op's inputs in `env`, checked (a zero-length bone is a located error) and
        broadcast over the evaluation's F frames."""
        src = Reader(env, self.inputs)
        chain = self.read_chain(src)
        roll, twist = np.radians(src.one()), np.radians(src.one())
        blend = src.one()
        stretch = src.one() >= 0.5
        ctrl = self._ctrl(src)
        fk_len = np.linalg.norm(np.diff(chain.P, axis=1), axis=-1)
        if not np.all(fk_len > 1e-10 * fk_len.max(axis=1, keepdims=True)):
            i = int(np.argmax(np.any(~(fk_len > 1e-10 * fk_len.max(axis=1, keepdims=True)), 0)))
            raise self.fail(ValueError(f"zero-length bone {i}"))
        F = np.broadcast_shapes(chain.P.shape[:1], ctrl.shape[:1], roll.shape, twist.shape,
                                stretch.shape)[0]
        fallback = np.broadcast_to(_unit(chain.P[:, -1] - chain.P[:, -2], np.eye(3)[0]), (F, 3))
        return SplineRead(chain, np.broadcast_to(roll, (F,)), np.broadcast_to(twist, (F,)),
                          blend, np.broadcast_to(stretch, (F,)), ctrl,
                          np.broadcast_to(fk_len, (F, fk_len.shape[1])), fallback)

    def finish(self, env, read: "SplineRead", P_new: np.ndarray) -> None:
        """From the joints placed on the curve (F,N,3): the stretched frames re-placed, the
        rotations, and the write (rigc.ops.ik_chain.ChainOp.write)."""
        if read.stretch.any():
            some = np.flatnonzero(read.stretch)
            ctrl_f = np.broadcast_to(read.ctrl, (len(read.lengths),) + read.ctrl.shape[1:])
            P_new[some] = stretch_to_curve(self.state(), ctrl_f[some], read.lengths[some],
                                           read.fallback[some])
        Rw_new = spline_rotations(read.chain.P, read.chain.Rw, P_new, read.roll, read.twist)
        self.write(env, read.chain, Rw_new, P_new, read.blend, read.stretch)

    def shape_key(self) -> tuple:
        """Members with the same key share one curve basis: placed on it in one call."""
        return (len(self.joints), self.degree, self.samples,
                np.asarray(self.knots, dtype=np.float64).tobytes())

    @staticmethod
    def fuse(ops: list["SplineIkOp"]) -> "SplineIkBatchOp":
        """Independent spline IKs (one topological level) as one batched op."""
        return SplineIkBatchOp.of(ops, "spline IKs")

    def _ctrl(self, src: Reader) -> np.ndarray:
        if self.mode == "static":
            return self.ctrl_rest[None]
        count = len(self.ctrl_rest) if self.mode == "nodes" else len(self.bind_inverse)
        worlds = np.stack(np.broadcast_arrays(*(src.one() for _ in range(count))), axis=1)
        if self.mode == "nodes":
            return np.ascontiguousarray(worlds[..., :3, 3])
        mats = worlds @ self.bind_inverse  # (F,J,4,4)
        ctrl = 0.0
        for j in range(mats.shape[1]):
            moved = self.ctrl_rest @ np.swapaxes(mats[:, j, :3, :3], 1, 2) + mats[:, j, None, :3, 3]
            ctrl = ctrl + self.weights[:, j, None] * moved
        return ctrl


class SplineRead(NamedTuple):
    """A spline IK's inputs over F frames: chain (rigc.ops.ik_chain.Chain), roll and twist
    (F,) radians, ikBlend (F|1,), stretch (F,) bool, the curve's control points ctrl
    (F|1, C, 3), the FK bone lengths (F, N-1) and the end-tangent fallback (F, 3)."""

    chain: Chain
    roll: np.ndarray
    twist: np.ndarray
    blend: np.ndarray
    stretch: np.ndarray
    ctrl: np.ndarray
    lengths: np.ndarray
    fallback: np.ndarray


@dataclass
class SplineIkBatchOp(ChainBatchOp):
    """Independent spline IKs of one topological level, fused by rigc.compile.fuse:
    members with one curve basis (SplineIkOp.shape_key: joint count, degree, samples,
    knots) are placed on their curves in one call over members x frames (the curve
    sampling, the chord search and the arc-length roots are per row), then each member
    re-places its stretched frames, turns its joints and writes, as unfused. So each
    member's values are exactly the unfused op's (tests/test_ik_spline_batch.py)."""

    OPCODE = "ikSplineBatch"
    MEMBER = SplineIkOp

    def run(self, env, ctx) -> None:
        groups: dict[tuple, list[SplineIkOp]] = {}
        for op in self.state():
            groups.setdefault(op.shape_key(), []).append(op)
        for group in groups.values():
            reads = [op.read(env) for op in group]
            if len(group) == 1:
                group[0].finish(env, reads[0], place_on_curve(
                    group[0].state(), reads[0].ctrl, reads[0].lengths, reads[0].fallback)[0])
                continue
            frames = [len(r.lengths) for r in reads]
            ctrl = np.concatenate([np.broadcast_to(r.ctrl, (f,) + r.ctrl.shape[1:])
                                   for r, f in zip(reads, frames)])
            placed = place_on_curve(group[0].state(), ctrl,
                                    np.concatenate([r.lengths for r in reads]),
                                    np.concatenate([r.fallback for r in reads]))[0]
            edges = np.cumsum([0] + frames)
            for op, r, a, b in zip(group, reads, edges[:-1], edges[1:]):
                op.finish(env, r, placed[a:b])
