"""Production-size synthetic rig (issue #10): the whole program on a film-creature-sized rig.

The rig is generated here, deterministically (seeded numpy RNG; the same Size gives the
same spec text and data arrays): a winged quadruped ("dragon") whose full size has
200 joints, one ~49,000-vertex body mesh (plus 10 lofted muscle meshes, ~50,000 vertices
in all), 200 expression statements, 50 constraints, 20 two-bone IKs, 2 spline IKs, 50
sparse blend targets, 20 correctives and 10 muscles; no simulation nodes.

What drives what:
* controls (locators) carry the animation, cycling curves, so every frame differs: a root
  walking forward (cycleOffset), a cog bobbing, pelvis/chest/head controls, feet stepping
  in a walk phase pattern, wings flapping, tail controls swishing, custom attributes
  (toeCurl, toeSpread, fingerCurl, spread, kneeTwist, bank, space, spikesRaise);
* spine: spline IK (spine_1..N) on a curve whose 5 live CVs are locators; the inner three
  are point-constrained between the pelvis and chest controls; the pelvis joint is
  parent-constrained to its control; the spline twist is an expression of the controls;
* tail: spline IK through its chain, the curve skinned to an FK chain of tail controls;
  twist and roll by expression;
* legs (4) and wings (2): rotate-plane IK hip -> knee -> ankle (shoulder -> elbow -> wrist),
  handles under foot/wing controls that sit in space-switch groups (parent constraints
  whose weights are expressions of the control's `space` attribute), poles point- or
  parent-constrained; a second IK per foot (ankle -> ball -> toe) and one per wing finger
  (5 per wing, poles parent-constrained to the wrist); knee/IK twist by expression;
* twist distribution: X-only orient constraints (the course's half joints) at the hips,
  ankles, shoulders and wrists, two twist joints per segment driven by expressions;
* toes (3 joints each) curl and spread by expressions of the foot control's attributes;
  wing finger tips curl by expression; neck joints orient-constrained between the neck
  base and head controls with a weight ramp; head orient-constrained; eyes aim at a look
  control in its own space switch; the wing clavicles aim at the wing controls;
* muscles: thighs, wing biceps, neck and jaw muscles lofted between joints, skin
  influences of the body's one skin cluster (4 influences per vertex, auto weights over
  every deforming joint and muscle); the bellies' scale is an expression of the bend;
* blend shapes: 50 sparse targets (~6% of the vertices each), some driven by expressions
  of joints and time, the rest animated; correctives: 20 sparse sculpts (offsets at their
  poses, ~4% of the vertices each) driven by cone pose readers through expressions.
The body mesh, target deltas and corrective offsets are data files (PLY, npz) written
beside the spec in a temporary folder.

Reports the counts read back from the compiled program, compile time, a chunked in-memory
evaluation (bench_core._case: frames/s, ms/frame, speed-up over a naive per-frame run), a
real bake to disk (rigc.io.bake.bake) and, per path, a per-op-kind time breakdown of a bake's
evaluation (the rig part over all frames, meshes in the path's sub-chunks).
Target (issue #10): >= 200 frames/s on the full rig. Measurements, never assertions.

Run: python -m benchmarks.bench_production [--quick]
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks.bench_core import _case, _load, _time_batched
from rigc.kernels.procedural import capsule, tube
from rigc.kernels.rotation import euler_to_matrix, matrix_to_euler

TARGET_FPS = 200
X, Y, Z = np.eye(3)


@dataclass(frozen=True)
class Size:
    legs: tuple[str, ...]  # of "FL", "FR", "HL", "HR"
    fingers: int  # per wing; the first is the thumb
    toes: int  # per foot, three joints each
    spine: int
    neck: int
    tail: int
    tail_ctls: int
    spikes: int
    targets: int
    expr_targets: int  # blend targets driven by expressions; the others are animated
    body_vertices: int  # aimed at; the tube resolution is searched for it
    frames: int
    muscle_uv: tuple[int, int]


FULL = Size(legs=("FL", "FR", "HL", "HR"), fingers=5, toes=3, spine=8, neck=6, tail=12,
            tail_ctls=4, spikes=3, targets=50, expr_targets=34, body_vertices=48_900,
            frames=1000, muscle_uv=(8, 12))
QUICK = Size(legs=("HL", "HR"), fingers=2, toes=1, spine=5, neck=3, tail=6, tail_ctls=3,
             spikes=1, targets=10, expr_targets=6, body_vertices=2_000, frames=20,
             muscle_uv=(4, 8))


# -- geometry ---------------------------------------------------------------------

def _frame(x, up=Y) -> np.ndarray:
    """Rotation (columns) whose X is along x and whose Y leans towards `up`."""
    x = np.asarray(x, float) / np.linalg.norm(x)
    z = np.cross(x, up)
    if np.linalg.norm(z) < 1e-6:
        z = np.cross(x, Z)
    z /= np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _matrix(pos, rot) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, pos
    return m


def _bend_target(u: np.ndarray, s: np.ndarray, bend: float) -> np.ndarray:
    """The direction at angle `bend` from u in the plane of u and s (on s's side)."""
    e = s - (s @ u) * u
    e /= np.linalg.norm(e)
    return np.cos(bend) * u + np.sin(bend) * e


def _interior(a: float, b: float, d: float) -> float:
    """Angle between two bones a, b whose ends are d apart (law of cosines)."""
    return float(np.arccos(np.clip((a * a + b * b - d * d) / (2 * a * b), -1.0, 1.0)))


def _pole(a, b, c, dist: float) -> np.ndarray:
    """A pole in the rest plane of a -> b -> c, `dist` out on b's side: keeps the rest pose."""
    a, b, c = (np.asarray(p, float) for p in (a, b, c))
    axis = (c - a) / np.linalg.norm(c - a)
    side = (b - a) - ((b - a) @ axis) * axis
    return b + dist * side / np.linalg.norm(side)


def _angle(u, v) -> float:
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v)), np.dot(u, v))))


# -- spec text ---------------------------------------------------------------------

def _yaml(v) -> str:
    """Flow YAML for plain data: numbers always with a dot (YAML 1.1 reads 1e5 as text)."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_yaml(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_yaml(x) for x in v) + "]"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v) + 0.0:.6f}"
    return str(v)


@dataclass
class _Rig:
    """Spec sections under construction plus every node's rest world matrix."""

    rng: np.random.Generator
    world: dict = field(default_factory=dict)
    local_rot: dict = field(default_factory=dict)  # node -> rest rotation in its parent
    local_t: dict = field(default_factory=dict)
    sections: dict = field(default_factory=lambda: defaultdict(list))
    expressions: list = field(default_factory=list)
    animation: dict = field(default_factory=dict)
    deforming: list = field(default_factory=list)  # skin influences
    tubes: list = field(default_factory=list)  # (points, radii, rings per segment, sides)
    eyes: list = field(default_factory=list)  # centres of the eyeball capsules

    def pos(self, name: str) -> np.ndarray:
        return self.world[name][:3, 3]

    def rot(self, name: str) -> np.ndarray:
        return self.world[name][:3, :3]

    def _place(self, parent, pos, rot):
        wp = self.world[parent] if parent else np.eye(4)
        local = np.linalg.inv(wp) @ _matrix(pos, rot)
        t = np.round(local[:3, 3], 6)
        return wp, t, local[:3, :3]

    def joint(self, name: str, parent: str | None, pos, rot, deform: bool = True) -> str:
        wp, t, lr = self._place(parent, pos, rot)
        jo = np.round(np.degrees(matrix_to_euler(lr)), 6)
        lr = euler_to_matrix(np.radians(jo))
        self.world[name], self.local_rot[name], self.local_t[name] = wp @ _matrix(t, lr), lr, t
        item = {"name": name} | ({"parent": parent} if parent else {}) | {"translate": t}
        if np.any(jo):
            item["jointOrient"] = jo
        self.sections["joints"].append(item)
        if deform:
            self.deforming.append(name)
        return name

    def chain(self, names: list[str], points, parent: str | None, up=Y) -> list[str]:
        pts = np.asarray(points, float)
        for i, n in enumerate(names):
            d = pts[i + 1] - pts[i] if i + 1 < len(pts) else pts[i] - pts[i - 1]
            parent = self.joint(n, parent, pts[i], _frame(d, up))
        return names

    def copy_joint(self, name: str, like: str, parent: str) -> str:
        """A non-deforming joint at `like`'s rest place (rest and half-twist helpers)."""
        return self.joint(name, parent, self.pos(like), self.rot(like), deform=False)

    def xform(self, name: str, parent: str | None, pos, attrs: tuple[str, ...] = ()) -> str:
        """A locator (a control, space group, pole or CV) with no rotation of its own."""
        wp, t, _ = self._place(parent, pos, np.eye(3))
        self.world[name], self.local_rot[name], self.local_t[name] = wp @ _matrix(t, np.eye(3)), \
            np.eye(3), t
        item = {"name": name, "type": "locator"} | ({"parent": parent} if parent else {})
        item["translate"] = t
        if attrs:
            item["attributes"] = [{"name": a} for a in attrs]
        self.sections["transforms"].append(item)
        return name

    def constrain(self, kind: str, name: str, driven: str, targets, **extra) -> str:
        tg = [t if isinstance(t, str) else {"node": t[0], "weight": t[1]} for t in targets]
        self.sections["constraints"].append({"type": kind, "name": name, "driven": driven,
                                             "targets": tg} | extra)
        return name

    def expr(self, line: str) -> None:
        self.expressions.append(line)

    def wave(self, addr: str, amp: float, period: int, phase: float = 0.0,
             offset: float = 0.0, lift: bool = False) -> None:
        """A cycling curve: one period of a sine (only its positive half with `lift`),
        8 keys, auto tangents."""
        k = np.arange(9)
        v = np.sin(2 * np.pi * k / 8 + phase)
        v = offset + amp * (np.maximum(v, 0.0) if lift else v)
        v[-1] = v[0]
        self.animation[addr] = {"keys": [[int(1 + i * period // 8), float(x)] for i, x in zip(k, v)],
                                "infinity": "cycle"}

    def rest_channel(self, node: str, channel: str) -> float:
        return float(self.local_t[node]["xyz".index(channel[-1].lower())])


# -- the creature ----------------------------------------------------------------------

def _side(tag: str) -> float:
    return 1.0 if tag.endswith("L") else -1.0


def _body(r: _Rig, s: Size) -> dict:
    """Pelvis, spline spine, chest, neck, head, jaw, eyes, horns, tongue, tail, spikes."""
    r.xform("root_ctl", None, [0, 0, 0])
    r.xform("cog_ctl", "root_ctl", [0, 104, 0])
    r.joint("pelvis", None, [0, 100, -36], _frame([0, 2, 6]))
    a, b = np.array([0, 102, -30.0]), np.array([0, 106, 40.0])
    spine = [f"spine_{i + 1}" for i in range(s.spine)]
    r.chain(spine, [a + (b - a) * t for t in np.linspace(0, 1, s.spine)], "pelvis")
    r.joint("chest", spine[-1], [0, 109, 48], _frame([0, 7, 8]))
    t = np.linspace(0, 1, s.neck)[:, None]
    p0, p1, p2 = np.array([0, 116, 56.0]), np.array([0, 142, 62.0]), np.array([0, 158, 84.0])
    neck = [f"neck_{i + 1}" for i in range(s.neck)]
    r.chain(neck + ["head", "head_end"], np.vstack([(1 - t) ** 2 * p0 + 2 * t * (1 - t) * p1
                                                    + t ** 2 * p2, [[0, 166, 92], [0, 166, 128]]]),
            "chest")
    r.chain(["jaw", "jaw_tip"], [[0, 160, 96], [0, 156, 124]], "head")
    r.chain([f"tongue_{i + 1}" for i in range(4)], np.linspace([0, 158, 100], [0, 157, 118], 4),
            "jaw")
    for tag in ("L", "R"):
        sx = _side(tag)
        r.joint(f"eye_{tag}", "head", [sx * 7, 170, 106], _frame(Z))
        r.chain([f"horn_{tag}_1", f"horn_{tag}_2"], [[sx * 6, 176, 88], [sx * 11, 192, 70]], "head")
        r.tubes.append(([r.pos(f"horn_{tag}_1"), r.pos(f"horn_{tag}_2")], [2.5, 0.4], 8, 16))
    tail = [f"tail_{i + 1}" for i in range(s.tail)]
    u = np.linspace(0, 1, s.tail)
    r.chain(tail, np.stack([0 * u, 98 - 20 * u ** 2, -44 - 160 * u], axis=1), "pelvis")
    for k in range(s.spikes):
        host = spine[1 + k * (s.spine - 2) // max(1, s.spikes)]
        base = r.pos(host) + [0, 12, 0]
        r.chain([f"spike_{k + 1}_base", f"spike_{k + 1}_tip"], [base, base + [0, 20, -8]], host)
        r.tubes.append(([base, base + [0, 20, -8]], [3.0, 0.4], 6, 12))
    radii = list(np.linspace(1.5, 12, s.tail))[::-1] + [20] + list(np.linspace(22, 24, s.spine)) \
        + [22] + list(np.linspace(13, 9, s.neck)) + [11, 4]
    r.tubes.insert(0, ([r.pos(n) for n in tail[::-1] + ["pelvis"] + spine + ["chest"] + neck
                        + ["head", "head_end"]], radii, 10, 64))
    r.tubes.append(([r.pos("jaw"), r.pos("jaw_tip")], [6.0, 2.5], 10, 24))
    r.tubes.append(([r.pos(f"tongue_{i + 1}") for i in range(4)], [2.0, 1.8, 1.4, 0.8], 6, 12))
    return {"spine": spine, "neck": neck, "tail": tail}


def _controls(r: _Rig, s: Size, n: dict) -> None:
    """Spine and tail spline IK, neck and head, look-at and eyes."""
    spine, neck, tail = n["spine"], n["neck"], n["tail"]
    r.xform("pelvis_ctl", "cog_ctl", r.pos("pelvis"))
    r.xform("chest_ctl", "cog_ctl", r.pos(spine[-1]), attrs=("spikesRaise",))
    r.constrain("parent", "pelvis_pc", "pelvis", ["pelvis_ctl"], maintainOffset=True)
    a, b = r.pos(spine[0]), r.pos(spine[-1])
    cvs = []
    for i, t in enumerate(np.linspace(0, 1, 5)):
        # the inner CVs are unparented: a point constraint's maintainOffset is wrong under a
        # translated parent (rigc bug, reported), so they are placed in world space
        parent = "pelvis_ctl" if i == 0 else "chest_ctl" if i == 4 else None
        cvs.append(r.xform(f"spine_cv_{i}", parent, a + t * (b - a)))
        if 0 < i < 4:
            r.constrain("point", f"spine_cv_{i}_pc", cvs[-1], [("pelvis_ctl", 1 - t),
                                                             ("chest_ctl", t)], maintainOffset=True)
    r.sections["ik"].append({"type": "spline", "name": "spine_ik", "startJoint": spine[0],
                             "endJoint": spine[-1], "curve": {"cvs": cvs}})
    r.expr("spine_ik.twist = chest_ctl.rotateX - pelvis_ctl.rotateX;")
    ctls = []
    for k in range(s.tail_ctls):
        at = tail[round(k * (len(tail) - 1) / (s.tail_ctls - 1))]
        ctls.append(r.xform(f"tail_ctl_{k + 1}", ctls[-1] if ctls else "pelvis", r.pos(at)))
        r.wave(f"{ctls[-1]}.rotateY", 18, 48, phase=-0.6 * k)
        r.wave(f"{ctls[-1]}.rotateZ", 6, 64, phase=0.4 * k)
    r.sections["ik"].append({"type": "spline", "name": "tail_ik", "startJoint": tail[0],
                             "endJoint": tail[-1],
                             "curve": {"through": "chain", "skin": {"influences": ctls,
                                                                    "weights": "auto"}}})
    r.wave(f"{ctls[-1]}.rotateX", 25, 96)
    r.expr(f"tail_ik.twist = {ctls[-1]}.rotateX * 1.5;")
    r.expr(f"tail_ik.roll = {ctls[0]}.rotateZ * 0.5;")
    r.xform("neck_base_ctl", "chest", r.pos(neck[0]))
    r.xform("head_ctl", "neck_base_ctl", r.pos("head"))
    for i, j in enumerate(neck):
        w = (i + 1) / (len(neck) + 1)
        r.constrain("orient", f"{j}_oc", j, [("neck_base_ctl", 1 - w), ("head_ctl", w)],
                    maintainOffset=True)
    r.constrain("orient", "head_oc", "head", ["head_ctl"], maintainOffset=True)
    r.xform("look_space", None, [0, 170, 220])
    r.xform("look_ctl", "look_space", [0, 170, 220], attrs=("space",))
    r.constrain("parent", "look_space_pc", "look_space", ["head_ctl", "root_ctl"],
                maintainOffset=True)
    r.expr("look_space_pc.w0 = 1 - look_ctl.space;")
    r.expr("look_space_pc.w1 = look_ctl.space;")
    for tag in ("L", "R"):
        r.constrain("aim", f"eye_{tag}_ac", f"eye_{tag}", ["look_ctl"], maintainOffset=True)
        r.eyes.append(r.pos(f"eye_{tag}"))
    for i in range(4):
        r.expr(f"tongue_{i + 1}.rotateZ = jaw.rotateZ * 0.3 + 3 * sin(time * 5 + {i * 0.8:.1f});")
    for k in range(s.spikes):
        r.expr(f"spike_{k + 1}_base.rotateZ = chest_ctl.spikesRaise * 25 + 4 * sin(time * 6 + {k});")
    r.animation["root_ctl.translateZ"] = {"keys": [[1, 0.0], [49, 60.0]], "tangents": "linear",
                                          "infinity": "cycleOffset"}
    r.wave("cog_ctl.translateY", 3, 24, offset=r.rest_channel("cog_ctl", "translateY"))
    r.wave("cog_ctl.rotateY", 6, 96)
    r.wave("cog_ctl.rotateX", 2, 48, phase=1.0)
    for ctl, amp in (("pelvis_ctl", 6), ("chest_ctl", 8)):
        r.wave(f"{ctl}.rotateX", amp, 64, phase=0.5 if ctl == "chest_ctl" else 0.0)
        r.wave(f"{ctl}.rotateY", amp, 48, phase=1.5 if ctl == "chest_ctl" else 0.0)
        r.wave(f"{ctl}.rotateZ", amp / 2, 96)
    r.wave("chest_ctl.spikesRaise", 0.5, 120, offset=0.5)
    r.wave("head_ctl.rotateX", 10, 80)
    r.wave("head_ctl.rotateY", 25, 120, phase=0.7)
    r.wave("head_ctl.rotateZ", 15, 56, phase=0.3)
    r.wave("jaw.rotateZ", 12, 40, offset=-12)
    r.wave("look_ctl.translateX", 60, 104)
    r.wave("look_ctl.translateY", 20, 72)
    r.wave("look_ctl.space", 0.5, 200, offset=0.5)


def _limb_twists(r: _Rig, tag: str, segments) -> None:
    """Per segment (name, start, end, helper, like, host): two twist joints a third and two
    thirds along it; a half-twist helper, an X-only orient constraint between a copy of
    `like` and a copy of it at rest, both under `host`; the twist joints take 2/3 and 4/3
    of the helper's twist."""
    for seg, a, b, *_ in segments:
        for i in (1, 2):
            r.joint(f"{seg}_twist_{tag}_{i}", a, r.pos(a) + (r.pos(b) - r.pos(a)) * i / 3,
                    r.rot(a))
    for *_, helper, like, host in segments:
        r.copy_joint(f"{helper}_rest_{tag}", like, host)
        r.copy_joint(f"{helper}_half_{tag}", like, host)
        r.constrain("orient", f"{helper}_half_{tag}_oc", f"{helper}_half_{tag}",
                    [like, f"{helper}_rest_{tag}"], axes=["x"])
    for i in (1, 2):
        for seg, _, _, helper, *_ in segments:
            r.expr(f"{seg}_twist_{tag}_{i}.rotateX = {helper}_half_{tag}.rotateX * 2"
                   f" * {i / 3:.2f};")


def _legs(r: _Rig, s: Size) -> None:
    """Per leg: IK leg and foot with poles, space switch, twist joints, toes."""
    for leg in s.legs:
        sx, front = _side(leg), leg.startswith("F")
        parent = "chest" if front else "pelvis"
        body_ctl = "chest_ctl" if front else "pelvis_ctl"
        if front:
            pts = [[sx * 14, 100, 40], [sx * 15, 62, 30], [sx * 15, 20, 44], [sx * 15, 4, 52],
                   [sx * 15, 1.5, 62]]
        else:
            pts = [[sx * 16, 96, -32], [sx * 18, 58, -18], [sx * 17, 18, -36], [sx * 17, 4, -26],
                   [sx * 17, 1.5, -14]]
        hip, knee, ankle, ball, toe = r.chain([f"{j}_{leg}" for j in ("hip", "knee", "ankle",
                                                                     "ball", "toe")], pts, parent,
                                              up=Z)
        r.tubes.append(([r.pos(j) for j in (hip, knee, ankle, ball, toe)],
                        [9.0, 6.0, 4.0, 3.5, 1.5] if not front else [8.0, 5.5, 3.8, 3.2, 1.4],
                        16, 32))
        _limb_twists(r, leg, (("thigh", hip, knee, "hip", hip, parent),
                              ("shin", knee, ankle, "ankle", ankle, knee)))
        space, ctl = f"foot_space_{leg}", f"foot_ctl_{leg}"
        r.xform(space, None, r.pos(ankle))
        r.xform(ctl, space, r.pos(ankle), attrs=("kneeTwist", "bank", "toeCurl", "toeSpread",
                                                 "space"))
        r.constrain("parent", f"{space}_pc", space, ["root_ctl", "cog_ctl"], maintainOffset=True)
        r.expr(f"{space}_pc.w0 = 1 - {ctl}.space;")
        r.expr(f"{space}_pc.w1 = {ctl}.space;")
        pole = r.xform(f"knee_pole_{leg}", None, _pole(r.pos(hip), r.pos(knee), r.pos(ankle), 40))
        r.constrain("point", f"{pole}_pc", pole, [ctl, body_ctl], maintainOffset=True)
        foot_pole = r.xform(f"foot_pole_{leg}", ctl, _pole(r.pos(ankle), r.pos(ball), r.pos(toe), 20))
        r.sections["ik"] += [
            {"type": "rotatePlane", "name": f"leg_ik_{leg}", "startJoint": hip,
             "endJoint": ankle, "parent": ctl, "poleVector": pole},
            {"type": "rotatePlane", "name": f"foot_ik_{leg}", "startJoint": ankle,
             "endJoint": toe, "parent": ctl, "poleVector": foot_pole}]
        r.expr(f"leg_ik_{leg}.twist = {ctl}.kneeTwist;")
        r.expr(f"foot_ik_{leg}.twist = {ctl}.bank * 0.5;")
        for k in range(s.toes):
            spread = np.radians(np.linspace(-25, 25, s.toes)[k] if s.toes > 1 else 0.0)
            d = np.array([sx * np.sin(spread), 0, np.cos(spread)])
            p = r.pos(ball) + d * 3 + [0, -1, 0]
            names = [f"toe_{leg}_{k + 1}_{j}" for j in (1, 2, 3)]
            r.chain(names, [p, p + d * 5 + [0, -1, 0], p + d * 9 + [0, -1.5, 0]], ball)
            r.tubes.append(([r.pos(ball)] + [r.pos(j) for j in names], [2.2, 1.6, 1.2, 0.5], 4, 12))
            for j, bend in zip(names, (-30, -40, -50)):
                r.expr(f"{j}.rotateZ = {bend} * {ctl}.toeCurl;")
            r.expr(f"{names[0]}.rotateY = {ctl}.toeSpread * {np.degrees(spread) * 0.6:.3f};")
        phase = {"HL": 0.0, "FR": 0.5, "HR": 1.0, "FL": 1.5}[leg] * np.pi
        r.wave(f"{ctl}.translateY", 14, 48, phase=phase, lift=True)
        r.wave(f"{ctl}.translateZ", 16, 48, phase=phase + np.pi / 2)
        r.wave(f"{ctl}.kneeTwist", 8, 96, phase=phase)
        r.wave(f"{ctl}.bank", 10, 64, phase=phase)
        r.wave(f"{ctl}.toeCurl", 0.5, 48, phase=phase, offset=0.5)
        r.wave(f"{ctl}.toeSpread", 0.6, 80, phase=phase, offset=0.3)
        r.wave(f"{ctl}.space", 0.5, 240, phase=phase, offset=0.5)


def _wings(r: _Rig, s: Size) -> None:
    """Per wing: clavicle aim, IK arm, twist joints, IK fingers with constrained poles."""
    for tag in ("L", "R"):
        sx = _side(tag)
        clav, shoulder, elbow, wrist = r.chain(
            [f"wing_{j}_{tag}" for j in ("clav", "shoulder", "elbow", "wrist")],
            [[sx * 6, 122, 40], [sx * 18, 128, 38], [sx * 50, 140, 22], [sx * 82, 134, 38]], "chest")
        r.tubes.append(([r.pos(j) for j in (clav, shoulder, elbow, wrist)], [6.0, 5.0, 3.5, 2.5],
                        12, 24))
        _limb_twists(r, tag, (("upper", shoulder, elbow, "shoulder", shoulder, clav),
                              ("fore", elbow, wrist, "wrist", wrist, elbow)))
        space, ctl = f"wing_space_{tag}", f"wing_ctl_{tag}"
        r.xform(space, None, r.pos(wrist))
        r.xform(ctl, space, r.pos(wrist), attrs=("fingerCurl", "spread", "elbowTwist", "space"))
        r.constrain("parent", f"{space}_pc", space, ["chest", "root_ctl"], maintainOffset=True)
        r.expr(f"{space}_pc.w0 = 1 - {ctl}.space;")
        r.expr(f"{space}_pc.w1 = {ctl}.space;")
        r.constrain("aim", f"{clav}_ac", clav, [ctl], maintainOffset=True)
        pole = r.xform(f"wing_pole_{tag}", None, _pole(r.pos(shoulder), r.pos(elbow), r.pos(wrist), 40))
        r.constrain("parent", f"{pole}_pc", pole, ["chest"], maintainOffset=True)
        r.sections["ik"].append({"type": "rotatePlane", "name": f"wing_ik_{tag}",
                                 "startJoint": shoulder, "endJoint": wrist, "parent": ctl,
                                 "poleVector": pole})
        r.expr(f"wing_ik_{tag}.twist = {ctl}.elbowTwist;")
        for k in range(s.fingers):
            if k == 0:
                d, lengths = np.array([sx * 0.3, 0.1, 1.0]), (4.0, 4.0, 3.0)
            else:
                a = np.radians(10 + 90 * (k - 1) / max(1, s.fingers - 2))
                d = np.array([sx * np.cos(a), -0.1, -np.sin(a)])
                lengths = tuple(L * (1 - 0.15 * (k - 1) / max(1, s.fingers - 2)) for L in (28, 24, 18))
            d /= np.linalg.norm(d)
            f1 = r.pos(wrist) + d * 3
            f2 = f1 + d * lengths[0] + [0, 0.12 * lengths[0], 0]
            f3 = f2 + d * lengths[1]
            names = r.chain([f"finger_{tag}_{k + 1}_{j}" for j in (1, 2, 3, "end")],
                            [f1, f2, f3, f3 + d * lengths[2]], wrist)
            r.tubes.append(([r.pos(wrist)] + [r.pos(j) for j in names], [2.0, 1.6, 1.2, 0.9, 0.3],
                            8, 12))
            fpole = r.xform(f"finger_pole_{tag}_{k + 1}", None, _pole(f1, f2, f3, 20))
            r.constrain("parent", f"{fpole}_pc", fpole, [wrist], maintainOffset=True)
            handle = f"finger_ik_{tag}_{k + 1}"
            r.sections["ik"].append({"type": "rotatePlane", "name": handle, "startJoint": names[0],
                                     "endJoint": names[2], "parent": ctl, "poleVector": fpole})
            r.expr(f"{names[2]}.rotateZ = {ctl}.fingerCurl * {-20 - 5 * k};")
            r.expr(f"{handle}.twist = {ctl}.spread * {(k - s.fingers / 2) * 6:.1f};")
        phase = 0.0 if tag == "L" else 0.3
        r.wave(f"{ctl}.translateY", 30, 24, phase=phase)
        r.wave(f"{ctl}.translateZ", 10, 24, phase=phase + 1.2)
        r.wave(f"{ctl}.translateX", -sx * 8, 48, phase=phase)
        r.wave(f"{ctl}.fingerCurl", 0.5, 24, phase=phase + 2.0, offset=0.5)
        r.wave(f"{ctl}.spread", 1.0, 72, phase=phase)
        r.wave(f"{ctl}.elbowTwist", 10, 96, phase=phase)
        r.wave(f"{ctl}.space", 0.5, 300, phase=phase, offset=0.5)
        r.wave(f"{wrist}.rotateX", 20, 48, phase=phase)


def _muscles(r: _Rig, s: Size) -> None:
    """Lofted muscles between joints, skin influences; bellies swell by expression."""
    specs = [(f"thigh_{leg}", ("chest" if leg.startswith("F") else "pelvis", f"hip_{leg}",
                               f"knee_{leg}"), f"knee_{leg}", 4.0) for leg in s.legs]
    specs += [(f"bicep_{t}", (f"wing_clav_{t}", f"wing_shoulder_{t}", f"wing_elbow_{t}"),
               f"wing_elbow_{t}", 2.5) for t in ("L", "R")]
    mid = f"neck_{(s.neck + 1) // 2}"
    specs += [(f"neck_muscle_{t}", ("chest", mid, "head"), "head_ctl", 3.0) for t in ("L", "R")]
    specs += [(f"masseter_{t}", ("head", "head", "jaw"), "jaw", 1.5) for t in ("L", "R")]
    u, v = s.muscle_uv
    for name, (p0, p1, p2), reader, radius in specs:
        sx = _side(name)
        if name.startswith("thigh"):
            leg = name.split("_")[1]
            a, c = r.pos(f"hip_{leg}"), r.pos(f"knee_{leg}")
            off = np.array([sx * 3.0, 0, 4.0 if leg.startswith("H") else -4.0])
            pts = [a + off + [0, -4, 0], a + 0.45 * (c - a) + off, c + off * 0.5 + [0, 4, 0]]
        elif name.startswith("bicep"):
            a, c = r.pos(p1), r.pos(p2)
            pts = [a + [0, 2, 2], a + 0.5 * (c - a) + [0, 2.5, 2], c + [0, 1.5, 1]]
        elif name.startswith("neck"):
            a, c = r.pos("neck_1"), r.pos("head")
            side = np.array([sx * 7, -2, 0])
            pts = [a + side, r.pos(mid) + side * 0.9, c + side * 0.6 + [0, -4, 0]]
        else:
            pts = [np.array([sx * 8, 168, 96.0]), np.array([sx * 8.5, 163, 100.0]),
                   np.array([sx * 7.5, 158, 104.0])]
        rot = _frame(pts[-1] - pts[0])
        sections = []
        for i, (host, p) in enumerate(zip((p0, p1, p2), pts)):
            wp = r.world[host]
            local = np.linalg.inv(wp) @ _matrix(p, rot)
            sections.append({"name": f"{name}_{('origin', 'belly', 'insertion')[i]}", "parent": host,
                             "translate": np.round(local[:3, 3], 6),
                             "rotate": np.round(np.degrees(matrix_to_euler(local[:3, :3])), 6),
                             "circle": {"radius": radius * (0.6, 1.0, 0.5)[i]}})
        r.sections["muscles"].append({"name": name, "sections": sections,
                                      "tessellation": {"u": u, "v": v}})
        r.deforming.append(name)
        bend = f"(abs({reader}.rotateY) + abs({reader}.rotateZ))"
        for axis in ("Y", "Z"):
            r.expr(f"{name}_belly.scale{axis} = 1 + 0.3 * smoothstep(0, 90, {bend});")


# -- shapes: blend targets and correctives ------------------------------------------------

def _region(points: np.ndarray, centre, count: int, amp: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """The `count` vertices nearest `centre`, moved outwards from it with a smooth falloff."""
    d = np.linalg.norm(points - centre, axis=1)
    index = np.sort(np.argpartition(d, count - 1)[:count])
    dist = d[index]
    w = (1 - (dist / (dist.max() + 1e-9)) ** 2) ** 2
    out = (points[index] - centre) / (dist[:, None] + 1e-9)
    out = out + 0.3 * rng.normal(size=3)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return index.astype(np.int64), amp * w[:, None] * out


def _target_regions(r: _Rig, s: Size) -> list[tuple[str, np.ndarray, str | None]]:
    """(name, centre, driver joint or None for a time-driven shape), face first."""
    out = [("jaw_open", r.pos("jaw_tip"), "jaw")]
    for t in ("L", "R"):
        sx, eye = _side(t), r.pos(f"eye_{t}")
        out += [(f"snarl_{t}", r.pos("head_end") + [sx * 4, 2, -6], "jaw"),
                (f"nostril_{t}", r.pos("head_end") + [sx * 3, 1, 0], None),
                (f"brow_up_{t}", eye + [0, 5, -2], "head"),
                (f"brow_down_{t}", eye + [0, 4, 1], f"neck_{s.neck}"),
                (f"blink_{t}", eye, None), (f"cheek_{t}", eye + [sx * 2, -9, -4], "jaw")]
    mid = r.pos(f"spine_{(s.spine + 1) // 2}")
    out += [("throat", r.pos(f"neck_{(s.neck + 1) // 2}") + [0, -8, 0], "head"),
            ("breathe", r.pos("chest") + [0, -10, 0], None),
            ("belly_out", mid + [0, -18, 0], None), ("belly_in", mid + [0, -20, 4], "spine_1"),
            ("ribs_L", mid + [18, 0, 6], None), ("ribs_R", mid + [-18, 0, 6], None),
            ("back_arch", mid + [0, 18, 0], "spine_1")]
    for leg in s.legs:
        hip, knee, ankle = (r.pos(f"{j}_{leg}") for j in ("hip", "knee", "ankle"))
        out += [(f"thigh_flex_{leg}", (hip + knee) / 2, f"knee_{leg}"),
                (f"calf_flex_{leg}", (knee + ankle) / 2, f"knee_{leg}"),
                (f"paw_spread_{leg}", r.pos(f"ball_{leg}"), f"ankle_{leg}")]
    for t in ("L", "R"):
        out += [(f"bicep_flex_{t}", (r.pos(f"wing_shoulder_{t}") + r.pos(f"wing_elbow_{t}")) / 2,
                 f"wing_elbow_{t}"),
                (f"forearm_flex_{t}", (r.pos(f"wing_elbow_{t}") + r.pos(f"wing_wrist_{t}")) / 2,
                 f"wing_wrist_{t}"),
                (f"neck_flex_{t}", r.pos(f"neck_{(s.neck + 1) // 2}") + [_side(t) * 10, 0, 0],
                 f"neck_{s.neck}")]
    for i, j in enumerate(n for n in r.world if n.startswith("tail_") and "ctl" not in n):
        out.append((f"tail_swell_{i + 1}", r.pos(j), j))
    if len(out) < s.targets:
        raise ValueError(f"only {len(out)} target regions for {s.targets} targets")
    return out[:s.targets]


def _blend_shapes(r: _Rig, s: Size, points: np.ndarray, folder: Path) -> list[dict]:
    count = max(8, round(0.06 * len(points)))
    targets = []
    for i, (name, centre, driver) in enumerate(_target_regions(r, s)):
        index, delta = _region(points, centre, count, r.rng.uniform(0.5, 2.0), r.rng)
        np.savez(folder / f"bs_{name}.npz", index=index, delta=delta)
        targets.append({"name": name, "deltas": {"file": f"bs_{name}.npz"}})
        if i >= s.expr_targets:
            r.wave(f"body_shapes.{name}", 0.5, [48, 64, 80, 96, 120][i % 5], phase=i * 0.7,
                   offset=0.5)
        elif driver is None:
            r.expr(f"body_shapes.{name} = 0.5 + 0.5 * sin(time * {1.5 + 0.25 * i:.2f} + {i});")
        else:
            r.expr(f"body_shapes.{name} = clamp((abs({driver}.rotateY) + abs({driver}.rotateZ))"
                   f" / 45, 0, 1);")
    return targets


def _corrective_poses(r: _Rig, s: Size) -> list[dict]:
    """Each corrective: its pose, a cone reader whose weight is 1 there and exactly 0 at
    rest and at the other poses (cone angle 95% of the pose's angle from rest), and the
    joint its sculpt surrounds. Cone targets are the reader axis at the pose, worked out
    from the rig's rest geometry (analytic two-bone IK, FK, the aim constraint)."""
    out = []

    def cone(name, node, space, pose, target, rest, near):
        target = np.asarray(target) / np.linalg.norm(target)
        out.append({"name": name, "pose": pose, "near": near,
                    "reader": {"type": "cone", "name": f"{name}_cone", "node": node, "axis": "x",
                               "space": space, "target": np.round(target, 6),
                               "angle": round(0.95 * _angle(rest, target), 4),
                               "falloff": "smooth"}})

    def fk(node, rotate):  # the node's X in its parent, rotated by its own channels
        return r.local_rot[node] @ euler_to_matrix(np.radians(rotate)) @ X

    def two_bone(a, b, c, handle):  # b's X in a's frame at the pose: the bend grows
        la, lb = np.linalg.norm(r.pos(b) - r.pos(a)), np.linalg.norm(r.pos(c) - r.pos(b))
        rest = r.rot(a).T @ r.rot(b)[:, 0]
        bend = np.pi - _interior(la, lb, np.linalg.norm(handle - r.pos(a)))
        return rest, _bend_target(X, rest, bend)

    for leg in s.legs:
        hip, knee, ankle = (f"{j}_{leg}" for j in ("hip", "knee", "ankle"))
        rest, target = two_bone(hip, knee, ankle, r.pos(ankle) + [0, 30, 0])
        cone(f"knee_{leg}", knee, hip, {f"foot_ctl_{leg}.translateY": 30.0}, target, rest, knee)
        toe1, toe2 = (f"toe_{leg}_{s.toes // 2 + 1}_{j}" for j in (1, 2))
        cone(f"toe_curl_{leg}", toe2, toe1, {f"foot_ctl_{leg}.toeCurl": 1.0},
             fk(toe2, [0, 0, -40]), fk(toe2, [0, 0, 0]), toe1)
    for t in ("L", "R"):
        clav, shoulder, elbow, wrist = (f"wing_{j}_{t}" for j in ("clav", "shoulder", "elbow",
                                                                 "wrist"))
        for name, move in ((f"wing_fold_{t}", 0.35 * (r.pos(shoulder) - r.pos(wrist))),
                           (f"wing_raise_{t}", np.array([0, 30.0, 0]))):
            ctl = r.pos(wrist) + move  # wing_ctl (world-aligned) moved: the aim turns the clav
            q = _frame(ctl - r.pos(clav)) @ _frame(r.pos(wrist) - r.pos(clav)).T
            pose = {f"wing_ctl_{t}.translate{a}": float(round(m, 6)) for a, m in zip("XYZ", move)
                    if abs(m) > 1e-9}
            if name.startswith("wing_fold"):
                sh = r.pos(clav) + q @ (r.pos(shoulder) - r.pos(clav))
                la = np.linalg.norm(r.pos(elbow) - r.pos(shoulder))
                lb = np.linalg.norm(r.pos(wrist) - r.pos(elbow))
                rest = r.rot(shoulder).T @ r.rot(elbow)[:, 0]
                target = _bend_target(X, rest, np.pi - _interior(la, lb, np.linalg.norm(ctl - sh)))
                cone(name, elbow, shoulder, pose, target, rest, elbow)
            else:
                rest = r.rot("chest").T @ r.rot(clav)[:, 0]
                cone(name, clav, "chest", pose, r.rot("chest").T @ q @ r.rot(clav)[:, 0], rest,
                     shoulder)
    head_rest = r.rot("chest").T @ r.rot("head")[:, 0]
    for name, rot in (("neck_up", [0, 0, 35]), ("neck_down", [0, 0, -35]),
                      ("neck_left", [0, 35, 0]), ("neck_right", [0, -35, 0])):
        cone(name, "head", "chest", {f"head_ctl.rotate{'XYZ'[int(np.argmax(np.abs(rot)))]}":
                                     float(sum(rot))},
             euler_to_matrix(np.radians(rot)) @ head_rest, head_rest, f"neck_{s.neck}")
    cone("jaw_open", "jaw", "head", {"jaw.rotateZ": -30.0}, fk("jaw", [0, 0, -30]),
         fk("jaw", [0, 0, 0]), "jaw")
    near = f"tail_{max(2, s.tail // 3)}"
    for name, rot in (("tail_left", [0, 30, 0]), ("tail_right", [0, -30, 0]),
                      ("tail_up", [0, 0, 30])):
        axis = "XYZ"[int(np.argmax(np.abs(rot)))]
        cone(name, "tail_ctl_2", "tail_ctl_1", {f"tail_ctl_2.rotate{axis}": float(sum(rot))},
             fk("tail_ctl_2", rot), fk("tail_ctl_2", [0, 0, 0]), near)
    return out


def _correctives(r: _Rig, s: Size, points: np.ndarray, folder: Path) -> list[dict]:
    count = max(8, round(0.04 * len(points)))
    targets = []
    for c in _corrective_poses(r, s):
        index, offset = _region(points, r.pos(c["near"]), count, r.rng.uniform(0.8, 1.6), r.rng)
        np.savez(folder / f"cr_{c['name']}.npz", index=index, delta=offset)
        targets.append({"name": c["name"], "pose": c["pose"],
                        "offsets": {"file": f"cr_{c['name']}.npz"}})
        r.sections["poseReaders"].append(c["reader"])
        r.expr(f"body_correctives.{c['name']} = {c['name']}_cone.weight;")
    return targets


# -- mesh -------------------------------------------------------------------------------

def _body_mesh(r: _Rig, target: int) -> tuple[np.ndarray, np.ndarray]:
    """All the tubes and eye capsules as one mesh, resolution scaled to ~target vertices."""
    def resolution(scale: float) -> tuple[list, tuple[int, int]]:
        tubes = [(max(1, round(t[2] * scale)), max(6, round(t[3] * scale))) for t in r.tubes]
        return tubes, (max(2, round(8 * scale)), max(6, round(16 * scale)))

    def vertices(scale: float) -> int:  # the kernels' counts: rings x sides + 2 poles
        tubes, (rings, sides) = resolution(scale)
        return sum(((len(t[0]) - 1) * n + 1) * m + 2 for t, (n, m) in zip(r.tubes, tubes)) \
            + len(r.eyes) * ((rings + 7) * sides + 2)  # capsule: rings + 1, 3 per cap, 2 poles

    lo, hi = 0.02, 8.0
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if vertices(mid) < target else (lo, mid)
    scale = min((lo, hi), key=lambda x: abs(vertices(x) - target))
    tubes, (rings, sides) = resolution(scale)
    meshes = [tube(np.asarray(t[0], float), list(t[1]), n, m, True) for t, (n, m) in zip(r.tubes, tubes)]
    meshes += [capsule(3.0, 0.5, "z", rings, sides, center=tuple(c)) for c in r.eyes]
    verts, faces, n = [], [], 0
    for m in meshes:
        verts.append(m.vertices)
        faces.append(m.faces + n)
        n += len(m.vertices)
    return np.vstack(verts), np.vstack(faces)


# -- assembly ---------------------------------------------------------------------------

def build_spec(s: Size, folder: Path) -> Path:
    """Write the rig's spec and data files into `folder`; returns the spec path."""
    from rigc.io.meshio import write_mesh

    r = _Rig(rng=np.random.default_rng(10))
    names = _body(r, s)
    _controls(r, s, names)
    _legs(r, s)
    _wings(r, s)
    _muscles(r, s)
    points, faces = _body_mesh(r, s.body_vertices)
    write_mesh(folder / "body.ply", points, faces)
    shapes = _blend_shapes(r, s, points, folder)
    correctives = _correctives(r, s, points, folder)
    lines = ["rigc: 1", "name: production_dragon", "units: cm", "fps: 24",
             f'frames: "1:{s.frames}"']
    for section in ("joints", "transforms", "constraints", "ik", "muscles", "poseReaders"):
        lines.append(f"{section}:")
        lines += [f"  - {_yaml(item)}" for item in r.sections[section]]
    lines += ["meshes:", "  - {name: body, file: body.ply}", "deformers:",
              "  - type: blendShape", "    name: body_shapes", "    mesh: body", "    targets:"]
    lines += [f"      - {_yaml(t)}" for t in shapes]
    lines += ["  - type: corrective", "    name: body_correctives", "    mesh: body",
              "    targets:"]
    lines += [f"      - {_yaml(t)}" for t in correctives]
    lines += ["  - type: skinCluster", "    mesh: body", "    maxInfluences: 4",
              f"    influences: {_yaml(r.deforming)}", "    weights: auto",
              "expressions: |"]
    lines += [f"  {e}" for e in r.expressions]
    lines.append("animation:")
    lines += [f"  {k}: {_yaml(v)}" for k, v in r.animation.items()]
    path = folder / "production_dragon.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


# -- measurement ------------------------------------------------------------------------

def counts(program) -> dict:
    """What the compiled program holds (not what the generator meant to make); fused IK
    batches counted by their members."""
    from rigc.evaluate.ops import unfused

    ops = Counter(op.OPCODE for op in unfused(program.ops))
    kinds = program.summary["kinds"]
    shapes = [op for op in program.ops if op.OPCODE == "blendShape" and op.label.startswith("blendShape")]
    skin = next(op for op in program.ops if op.OPCODE == "skinCluster")
    correctives = program.summary.get("correctives", {})
    body = next(m for m in program.meshes if m.name == "body")
    return {
        "joints": program.summary["joints"],
        "vertices": program.summary["vertices"], "body_vertices": body.vertex_count,
        "meshes": program.summary["meshes"],
        "expression_statements": ops["expression"],
        "constraints": sum(v for k, v in kinds.items() if k.endswith("Constraint")),
        "two_bone_iks": sum(1 for op in unfused(program.ops) if op.OPCODE == "ikRotatePlane"
                            and len(op.joints) == 3),
        "spline_iks": ops["ikSpline"],
        "blend_targets": sum(len(op.target_ptr) - 1 for op in shapes),
        "correctives": sum(len(c["targets"]) for c in correctives.values()),
        "muscles": ops["muscle"],
        "pose_readers": ops["coneReader"],
        "skin_influences": len(skin.bind_inverse),
        "influences_per_vertex": float(np.mean((skin.weight > 0).sum(axis=1))),
        "blend_target_vertices_mean": float(np.mean([np.diff(op.ptr).mean() for op in shapes])),
        "corrective_vertices_mean": float(np.mean([v for c in correctives.values()
                                                   for v in c["targets"].values()])),
        "corrective_singular_vertices": sum(c["singular_vertices"] for c in correctives.values()),
        "ops": len(program.ops),
        "node_kinds": kinds,
    }


def breakdown(program, frames: np.ndarray, chunk: int, passes: int = 2, fast=None) -> list[dict]:
    """Each op's `run` timed as a bake runs it (Program.evaluate_chunks): the rig part once
    over all of `frames`, the mesh part in sub-chunks of `chunk` frames; summed by op kind:
    wall and this process's CPU time (steadier on a shared machine; above wall where a kernel
    uses threads), each the minimum over `passes` runs (the least disturbed by other load)."""
    from rigc.evaluate.ops import EvalContext
    from rigc.kernels.skin_fast import evaluation_choice

    rig, mesh, wanted = program.stages()
    program.prepare()
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    count = Counter(op.OPCODE for op in program.ops)

    def timed(ops, part: np.ndarray, env: dict, spent: dict) -> dict:
        ctx = EvalContext(frames=part, fps=program.fps, program=program,
                          fast=evaluation_choice(fast))
        with np.errstate(all="ignore"):
            for op in ops:
                t, c = time.perf_counter(), time.process_time()
                op.run(env, ctx)
                spent[op.OPCODE][0] += time.perf_counter() - t
                spent[op.OPCODE][1] += time.process_time() - c
        return env

    for _ in range(passes):
        spent: dict[str, list] = defaultdict(lambda: [0.0, 0.0])
        shared = timed(rig, frames, {}, spent)
        for a in range(0, len(frames), chunk):
            b = min(len(frames), a + chunk)
            env = {k: shared[k][a:b] if len(shared[k]) == len(frames) else shared[k]
                   for k in wanted if k in shared}
            timed(mesh, frames[a:b], env, spent)
        wall = {k: min(v[0], wall.get(k, np.inf)) for k, v in spent.items()}
        cpu = {k: min(v[1], cpu.get(k, np.inf)) for k, v in spent.items()}
    total = sum(wall.values())
    return [{"kind": k, "ops": count[k], "ms_per_frame": v / len(frames) * 1e3,
             "cpu_ms_per_frame": cpu[k] / len(frames) * 1e3, "share": v / total}
            for k, v in sorted(wall.items(), key=lambda kv: -kv[1])]


def _bake(program, frames: np.ndarray, folder: Path) -> dict:
    """A real bake to disk, the time inside rigc.io.bake.evaluate_float32 (evaluation and float32
    conversion) split from the rest (handing chunks to the writer thread, which streams them
    to the npz in parallel). Whether the bake used the compiled skinning kernels (long bakes
    switch them on for their duration) is reported."""
    from rigc.io import bake as baking
    evaluate, inside, used = baking.evaluate_float32, [0.0], ["per call"]

    def timed(*args):  # evaluate_float32 yields sub-chunks: time each one's evaluation
        chunks = evaluate(*args)
        while True:
            start = time.perf_counter()
            item = next(chunks, None)
            inside[0] += time.perf_counter() - start
            if item is None:
                return
            used[0] = args[3] if args[3] is not None else "per call"  # the bake's choice
            yield item

    out = folder / "bake.npz"
    baking.evaluate_float32 = timed
    try:
        start = time.perf_counter()
        baking.bake(program, frames, out, progress=False)
        seconds = time.perf_counter() - start
    finally:
        baking.evaluate_float32 = evaluate
    used = used[0]
    return {"frames": int(len(frames)), "seconds": seconds, "frames_per_s": len(frames) / seconds,
            "ms_per_frame": seconds / len(frames) * 1e3, "evaluate_s": inside[0],
            "write_s": seconds - inside[0], "npz_mb": out.stat().st_size / 2**20,
            "fast_skin_kernels": used}


def _chunk_evaluate(program, frames: np.ndarray, passes: int = 3) -> float:
    """ms/frame of Program.evaluate on one chunk (ops plus its output checks), best of passes."""
    best = np.inf
    for _ in range(passes):
        start = time.perf_counter()
        program.evaluate(frames)
        best = min(best, time.perf_counter() - start)
    return best / len(frames) * 1e3


def _fast_case(program, frames: np.ndarray) -> dict | None:
    """The same chunked evaluation with the compiled (numba) skinning kernels forced on."""
    from rigc.io.bake import chunk_size
    from rigc.kernels import skin_fast

    if not skin_fast.numba_available():
        return None
    chunk = chunk_size(program, fast=True)  # the bake's sub-chunk on the compiled kernels
    program.evaluate(frames[:chunk], fast=True)  # numba start-up, not measured
    elapsed, _ = _time_batched(program, frames, chunk, fast=True)
    rows = breakdown(program, frames, chunk, fast=True)
    skin = next(row for row in rows if row["kind"] == "skinCluster")
    return {"frames_per_s": len(frames) / elapsed, "ms_per_frame": elapsed / len(frames) * 1e3,
            "chunk": chunk, "skinCluster_ms_per_frame": skin["ms_per_frame"], "breakdown": rows}


def run(quick: bool = False) -> dict:
    from rigc.io.bake import chunk_size

    size = QUICK if quick else FULL
    frames = np.arange(1.0, size.frames + 1)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t = time.perf_counter()
        path = build_spec(size, folder)
        generate = time.perf_counter() - t
        t = time.perf_counter()
        program, _ = _load(path.read_text(), folder, path.stem)
        compile_s = time.perf_counter() - t  # with rigc's lazy imports (scipy.interpolate)
        warm = None
        if not quick:
            t = time.perf_counter()
            _load(path.read_text(), folder, path.stem)
            warm = time.perf_counter() - t
        spec_kb = path.stat().st_size / 1024
        evaluation = _case("production rig", program, frames, naive_frames=10 if quick else 20)
        chunk = chunk_size(program)
        ops = breakdown(program, frames, chunk)
        whole = _chunk_evaluate(program, frames[:chunk])
        fast = None if quick else _fast_case(program, frames)
        baked = _bake(program, frames, folder)
    return {"case": "production rig (winged quadruped)", "quick": quick, "counts": counts(program),
            "spec_kb": spec_kb, "generate_s": generate, "compile_s": compile_s,
            "compile_warm_s": warm, "chunk": chunk,
            "evaluation": evaluation, "evaluation_fast_skin": fast, "bake": baked,
            "chunk_evaluate_ms_per_frame": whole,
            "chunk_ops_ms_per_frame": sum(row["ms_per_frame"] for row in ops),
            "chunk_ops_cpu_ms_per_frame": sum(row["cpu_ms_per_frame"] for row in ops),
            "breakdown": ops, "target_frames_per_s": TARGET_FPS}


def main() -> None:
    result = run(quick="--quick" in sys.argv[1:])
    tables = {"numpy path": result.pop("breakdown")}
    if result["evaluation_fast_skin"]:
        tables["compiled kernels"] = result["evaluation_fast_skin"].pop("breakdown")
    print(json.dumps(result, indent=1, default=float))
    for path, rows in tables.items():  # a bake's evaluation on each path
        print(f"{'op kind (' + path + ')':32} {'ops':>5} {'ms/frame':>9} {'cpu ms':>8} "
              f"{'share':>7}")
        for row in rows:
            print(f"{row['kind']:32} {row['ops']:5d} {row['ms_per_frame']:9.3f} "
                  f"{row['cpu_ms_per_frame']:8.3f} {row['share']:7.1%}")


if __name__ == "__main__":
    main()
