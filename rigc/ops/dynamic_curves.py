"""The dynamic-curves simulation op: rest shapes in, simulated strands and driven joint
channels out (spec and semantics: rigc.nodes.dynamic_curves; solver: rigc.kernels.strands)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import Guide, GuidePoint, Op
from rigc.evaluate.simulation import SimulationOp
from rigc.kernels import strand_tube, strands
from rigc.ops.ik_chain import ChainOp, Reader


@dataclass
class DynamicCurvesOp(SimulationOp, ChainOp):
    """inputs: the rest shape's sources (mode fk: the ChainOp inputs of the driven chain;
    chain: one world matrix per joint; points: the parent's world matrix, if any; mesh:
    the mesh's points), then the 9 settings (strands.SETTINGS), then one world matrix per
    sphere and two (from, to) per capsule. outputs: with `drive`, the ChainOp outputs
    (rotate of joints[:-1], translate of joints[1:], or [0:] with move_start), then
    `<name>.curves` (F, S, N, 3) world positions, then with `locators` the world matrices
    (F, 4, 4) of the N point nodes (a translation to each point of the one curve).
    Stored per frame: x (S, N, 3)."""

    OPCODE = "dynamicCurves"
    mode: str = "chain"  # fk | chain | points | mesh
    drives: bool = False
    rest_points: np.ndarray = None  # (S, N, 3) world positions at bind
    lengths: np.ndarray = None  # (S, N-1)
    inv_mass: np.ndarray = None  # (N,) 0: locked
    parent_rest_inverse: np.ndarray = None  # (4, 4) points mode with a parent, else None
    root_faces: np.ndarray = None  # mesh mode: (S, 3) vertex indices of each root's triangle
    root_bary: np.ndarray = None  # (S, 3) barycentric coordinates of the root
    root_local: np.ndarray = None  # (S, N, 3) the strand in its root's rest frame
    sphere_offset: np.ndarray = None  # (Ks, 3) centre in its node's space
    sphere_radius: np.ndarray = None  # (Ks,)
    capsule_radius: np.ndarray = None  # (Kc,)
    point_count: int = 0  # point nodes written after the curves slot

    def _kernel(self) -> strands.StrandKernel:
        """The solver, built once per op into its runtime state (SimulationRuntime.kernels)."""
        kernels = self.state().kernels
        if "strands" not in kernels:
            kernels["strands"] = strands.StrandKernel(
                np.asarray(self.lengths, dtype=np.float64),
                np.asarray(self.inv_mass, dtype=np.float64),
                np.asarray(self.sphere_radius, dtype=np.float64).reshape(-1),
                np.asarray(self.capsule_radius, dtype=np.float64).reshape(-1))
        return kernels["strands"]

    def guides(self) -> list[Guide]:
        """The colliders: a sphere at its offset in its node's space, a capsule between
        its two nodes' origins (the last Ks + 2 Kc inputs are those world matrices)."""
        ks, kc = len(self.sphere_radius), len(self.capsule_radius)
        slots = self.inputs[len(self.inputs) - ks - 2 * kc:]
        offsets = np.asarray(self.sphere_offset, dtype=np.float64).reshape(ks, 3)
        out = [Guide("collider", "sphere", (GuidePoint(world=slots[k],
                                                       offset=tuple(map(float, offsets[k]))),),
                     float(np.reshape(self.sphere_radius, -1)[k]), self.label)
               for k in range(ks)]
        for k in range(kc):
            a, b = slots[ks + 2 * k], slots[ks + 2 * k + 1]
            out.append(Guide("collider", "capsule", (GuidePoint(world=a), GuidePoint(world=b)),
                             float(np.reshape(self.capsule_radius, -1)[k]), self.label))
        return out

    # -- reading the inputs ------------------------------------------------
    def _read(self, inputs: dict):
        """(rest (F, S, N, 3), settings (F, 9), spheres (F, Ks, 3), capsules (F, Kc, 2, 3),
        the FK chain in fk mode or None)."""
        src = Reader(inputs, self.inputs)
        chain = None
        rest = np.asarray(self.rest_points, dtype=np.float64)[None]
        if self.mode == "fk":
            chain = self.read_chain(src)
            rest = chain.P[:, None]
        elif self.mode == "chain":
            worlds = np.stack(np.broadcast_arrays(*(src.one() for _ in self.rest_points[0])), 1)
            rest = worlds[:, None, :, :3, 3]
        elif self.mode == "points" and self.parent_rest_inverse is not None:
            m = src.one() @ self.parent_rest_inverse
            rest = np.einsum("fij,snj->fsni", m[:, :3, :3], rest[0]) + m[:, None, None, :3, 3]
        elif self.mode == "mesh":
            rest = mesh_rest(src.one(), self.root_faces, self.root_bary, self.root_local)
        settings = np.stack(np.broadcast_arrays(*(src.one() for _ in strands.SETTINGS)), -1)
        ks, kc = len(self.sphere_radius), len(self.capsule_radius)
        offset = np.append(np.asarray(self.sphere_offset, dtype=np.float64).reshape(ks, 3),
                           np.ones((ks, 1)), axis=1)
        spheres = [src.one() @ offset[k] for k in range(ks)]
        caps = [np.stack(np.broadcast_arrays(src.one()[..., :3, 3], src.one()[..., :3, 3]), -2)
                for _ in range(kc)]
        count = max([len(rest), len(settings)] + [len(s) for s in spheres + caps])
        spheres = _stack(spheres, count, (0, 3))[..., :3]
        caps = _stack(caps, count, (0, 2, 3))
        return (np.broadcast_to(rest, (count,) + rest.shape[1:]),
                np.broadcast_to(settings, (count, len(strands.SETTINGS))), spheres, caps, chain)

    # -- simulation ----------------------------------------------------------
    def rest_state(self, inputs):
        return {"x": self._read(inputs)[0]}

    def initial(self, inputs):
        rest, _, spheres, caps, _ = self._read(inputs)
        return self._kernel().initial(rest[0], spheres[0], caps[0])

    def step(self, state, inputs, dt, fast=None):
        rest, settings, spheres, caps, _ = self._read(inputs)
        x, new = self._kernel().advance(state, rest, settings, spheres, caps, 1.0 / dt)
        return {"x": x}, new

    def apply(self, inputs, stored):
        x = stored["x"]
        out = {}
        if self.drives:
            chain = self._read(inputs)[4]
            count = max(len(x), len(chain.P))
            P = np.broadcast_to(chain.P, (count,) + chain.P.shape[1:])
            Rw = np.broadcast_to(chain.Rw, (count,) + chain.Rw.shape[1:])
            P_new = np.broadcast_to(x[:, 0], P.shape)
            self.write(out, chain, aim_chain(P, Rw, P_new), P_new, np.ones(count),
                       np.zeros(count, dtype=bool))
        x = np.asarray(x, dtype=np.float64)
        out[self.outputs[len(self.outputs) - 1 - self.point_count]] = x
        for i, slot in enumerate(self.outputs[len(self.outputs) - self.point_count:]):
            world = np.broadcast_to(np.eye(4), (len(x), 4, 4)).copy()
            world[:, :3, 3] = x[:, 0, i]
            out[slot] = world
        return out


def _stack(items: list, count: int, empty: tuple) -> np.ndarray:
    if not items:
        return np.zeros((count,) + empty)
    return np.stack([np.broadcast_to(a, (count,) + a.shape[1:]) for a in items], 1)


def root_frames(points: np.ndarray, faces: np.ndarray, bary: np.ndarray):
    """(origins (..., S, 3), rotations (..., S, 3, 3)) of strand roots on a mesh: the
    barycentric point of each root's triangle, axes (edge 0->1, normal, their cross)
    made orthonormal. points (..., V, 3), faces (S, 3), bary (S, 3)."""
    a, b, c = (points[..., faces[:, k], :] for k in range(3))
    origin = bary[:, 0, None] * a + bary[:, 1, None] * b + bary[:, 2, None] * c
    e = b - a
    n = np.cross(e, c - a)
    e = e / np.maximum(np.linalg.norm(e, axis=-1, keepdims=True), 1e-300)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    return origin, np.stack([e, n, np.cross(e, n)], axis=-1)


def mesh_rest(points: np.ndarray, faces: np.ndarray, bary: np.ndarray,
              local: np.ndarray) -> np.ndarray:
    """Rest shapes (F, S, N, 3) of strands rooted on a deformed mesh (F, V, 3): the
    strand's root-frame points `local` (S, N, 3) carried by each root's frame.

    The 3x3 products are written out as nine whole-array multiply-adds over contiguous
    component rows (F, S, N) (a row's three terms summed in order, then the origin):
    numpy's einsum over these tiny rows took a quarter of a 1,000-strand simulation's
    time, this a twentieth."""
    origin, rot = root_frames(points, faces, bary)
    count, strands, points_per = rot.shape[0], rot.shape[1], local.shape[1]
    lt = np.ascontiguousarray(np.moveaxis(local, -1, 0))  # (3, S, N)
    rt = np.ascontiguousarray(np.moveaxis(rot, (-2, -1), (0, 1)))[..., None]  # (3, 3, F, S, 1)
    ot = np.ascontiguousarray(np.moveaxis(origin, -1, 0))[..., None]  # (3, F, S, 1)
    out = np.empty((count, strands, points_per, 3))
    row, term = np.empty((2, count, strands, points_per))
    for i in range(3):
        np.multiply(rt[i, 0], lt[0], out=row)
        row += np.multiply(rt[i, 1], lt[1], out=term)
        row += np.multiply(rt[i, 2], lt[2], out=term)
        row += ot[i]
        out[..., i] = row
    return out


def aim_chain(P: np.ndarray, Rw: np.ndarray, x: np.ndarray) -> np.ndarray:
    """World rotations (F, N, 3, 3) of a joint chain aimed along the curve x (F, N, 3).

    Joint 0 turns by the smallest rotation taking its FK bone (P, Rw: the FK chain)
    onto the curve's first segment; each next joint starts from its FK local rotation
    under its (aimed) parent and turns by the smallest rotation taking that bone onto
    its segment. The roll is thus the rest orientation transported along the curve:
    each turn is the change in bending at that joint, far from the half turn where a
    smallest rotation flips (unlike aiming every joint from its world FK bone). The
    end joint keeps its FK local rotation."""
    n = P.shape[1]
    new = np.empty(np.broadcast_shapes(Rw.shape, x.shape[:2] + (3, 3)))
    fk_bone = _unit(np.diff(P, axis=1))
    seg = _unit(np.diff(x, axis=1))
    prev = None
    for i in range(n - 1):
        if prev is None:
            guess = Rw[:, 0]
        else:
            guess = prev @ (np.swapaxes(Rw[:, i - 1], -1, -2) @ Rw[:, i])
        bone = np.einsum("fij,fj->fi", guess, np.einsum("fji,fj->fi", Rw[:, i], fk_bone[:, i]))
        prev = new[:, i] = strands.rotation_between(bone, seg[:, i], guess[..., :, 2]) @ guess
    new[:, n - 1] = prev @ (np.swapaxes(Rw[:, n - 2], -1, -2) @ Rw[:, n - 1])
    return new


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


@dataclass
class StrandTubeOp(Op):
    """inputs: `<name>.curves` (F, S, N, 3). outputs: the tube mesh's points (F, S N sides, 3)
    (rigc.kernels.strand_tube: rings on frames transported from the rest ones)."""

    OPCODE = "strandTube"
    radius: float = 1.0
    sides: int = 4
    rest_tangent: np.ndarray = None  # (S, 3) each strand's first tangent at bind
    rest_normal: np.ndarray = None  # (S, 3) its ring normal there

    def run(self, env, ctx) -> None:
        curves = env[self.inputs[0]]
        tangent, normal = strand_tube.carried_first_frames(curves, self.rest_tangent,
                                                           self.rest_normal)
        env[self.outputs[0]] = strand_tube.rings(curves, tangent, normal, self.radius,
                                                 self.sides)
