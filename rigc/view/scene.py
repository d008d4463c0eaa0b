"""What the viewer's page draws, read off a compiled program: the scene (once per compile)
and the frame blocks (per frame), so the page does no rig math of its own.

The scene is JSON: the spec's name, fps and frame range; the skeleton (names, kinds,
parent indices in depth-first pre-order, the op writing each world matrix, the drivers
of each channel); every mesh with its triangles and its layer ("mesh" or "muscle", the
source op's VIEW_LAYER); the guides ops declare (Op.guides: pole lines, colliders); the
channels a slider may `--set` with their limits; and the layout of one frame block.

A frame block is one float32 row per frame, laid out as the scene's `layout` says:
every mesh's world positions (V, 3) in scene order, then every node's world matrix and
its local matrix (relative to its spec parent; the world matrix for a root), 16 floats
each in column-major order (what three.js's Matrix4.fromArray reads), then the guide
points (G, 3) in world space. All values are rigc's own evaluation (Program.evaluate),
computed in float64 and rounded to float32 once.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import numpy as np

from rigc.evaluate.ops import GuidePoint
from rigc.evaluate.program import Program

# the animatable channels a node's picking panel offers as sliders
TRS = tuple(f"{c}{a}" for c in ("translate", "rotate", "scale") for a in "XYZ")
# rest-only channels: no slider (they set up the rig, they do not pose it)
REST = tuple(f"{c}{a}" for c in ("rotateAxis", "jointOrient") for a in "XYZ")


@dataclass(frozen=True)
class Layout:
    """Offsets (in floats) of each part of a frame block of `stride` floats."""

    mesh_offsets: tuple[int, ...]  # one per mesh, in scene order
    worlds: int  # N × 16 world matrices start here
    locals: int  # N × 16 local matrices start here
    guides: int  # G × 3 guide points start here
    stride: int

    def record(self) -> dict:
        return {"meshOffsets": list(self.mesh_offsets), "worlds": self.worlds,
                "locals": self.locals, "guides": self.guides, "stride": self.stride}


@dataclass(frozen=True)
class Plan:
    """How to build frame blocks for one program: its layout and the guide points."""

    layout: Layout
    points: tuple[GuidePoint, ...]  # every guide's points, in scene order

    @property
    def extra_slots(self) -> tuple[str, ...]:
        """The slots the guide points read besides the nodes' world matrices."""
        out: list[str] = []
        for p in self.points:
            for s in ((p.world,) if p.world else p.xyz):
                if s not in out:
                    out.append(s)
        return tuple(out)


def plan(program: Program) -> Plan:
    guides = [g for op in program.ops for g in op.guides()]
    points = tuple(p for g in guides for p in g.points)
    offsets, at = [], 0
    for m in program.meshes:
        offsets.append(at)
        at += 3 * m.vertex_count
    n = len(program.rig.skeleton)
    layout = Layout(tuple(offsets), at, at + 16 * n, at + 32 * n, at + 32 * n + 3 * len(points))
    return Plan(layout, points)


def frame_blocks(program: Program, plan_: Plan, frames: np.ndarray,
                 overrides: dict[str, float] | None = None) -> np.ndarray:
    """(F, stride) float32: one frame block per frame, from one batched evaluation."""
    frames = np.asarray(frames, dtype=np.float64)
    result = program.evaluate(frames, overrides, slots=plan_.extra_slots)
    count = len(frames)
    skeleton = program.rig.skeleton
    out = np.empty((count, plan_.layout.stride), dtype=np.float32)
    for m, at in zip(program.meshes, plan_.layout.mesh_offsets):
        out[:, at:at + 3 * m.vertex_count] = result.meshes[m.name].reshape(count, -1)
    n = len(skeleton)
    if n:
        worlds = np.stack([result.matrices[name] for name in skeleton.names], axis=1)  # F,N,4,4
        parents = skeleton.parents
        locals_ = worlds.copy()
        child = np.flatnonzero(parents >= 0)
        if len(child):
            locals_[:, child] = np.linalg.solve(worlds[:, parents[child]], worlds[:, child])
        lay = plan_.layout
        out[:, lay.worlds:lay.locals] = worlds.transpose(0, 1, 3, 2).reshape(count, -1)
        out[:, lay.locals:lay.guides] = locals_.transpose(0, 1, 3, 2).reshape(count, -1)
    at = plan_.layout.guides
    for k, p in enumerate(plan_.points):
        if p.world:
            value = result.slots[p.world] @ np.append(p.offset, 1.0)
        else:
            value = np.stack([np.broadcast_to(result.slots[s], (count,)) for s in p.xyz], -1)
        out[:, at + 3 * k:at + 3 * k + 3] = value[:, :3]
    return out


def scene(program: Program, plan_: Plan, version: int, defaults_at: float | None = None) -> dict:
    """The JSON scene of `program` (see the module docstring); `version` counts compiles."""
    skeleton = program.rig.skeleton
    writer = {s: op.label for op in program.ops for s in op.outputs}
    drivers: dict[str, list[str]] = {}
    for address, info in program.attributes.items():
        if info.driver:
            drivers.setdefault(address.split(".", 1)[0], []).append(f"{address}: {info.driver}")
    nodes = [{"name": name, "kind": skeleton.kinds[i], "parent": int(skeleton.parents[i]),
              "writer": writer.get(skeleton.world_slots[i], ""),
              "drivers": drivers.get(name, [])}
             for i, name in enumerate(skeleton.names)]
    source_layer = {m.name: program.ops[m.source].VIEW_LAYER for m in program.rig.meshes}
    meshes = [{"name": m.name, "layer": source_layer.get(m.name, "mesh"),
               "vertexCount": m.vertex_count,
               "faces": base64.b64encode(np.ascontiguousarray(m.faces, dtype="<u4")).decode()}
              for m in program.meshes]
    guides, at = [], 0
    for op in program.ops:
        for g in op.guides():
            guides.append({"kind": g.kind, "shape": g.shape, "radius": g.radius,
                           "label": g.label, "points": list(range(at, at + len(g.points)))})
            at += len(g.points)
    a, b = program.frame_range
    return {"name": program.name, "units": program.units, "fps": program.fps,
            "range": [a, b], "version": version,
            "nodes": nodes, "meshes": meshes, "guides": guides,
            "channels": channels(program, a if defaults_at is None else defaults_at),
            "layout": plan_.layout.record()}


def channels(program: Program, frame: float) -> list[dict]:
    """Every attribute `--set` may name, with its limits and its base value at `frame`
    (what a slider starts at); a driven one has no base value and names its driver.
    Custom attributes (ikBlend, twist, a constraint's weights, ...) come first, then each
    node's translate/rotate/scale; rotateAxis and jointOrient get none."""
    wanted = [(address, info) for address, info in program.attributes.items()
              if address.split(".", 1)[1] not in REST]
    custom = {a for a, _ in wanted if a.split(".", 1)[1] not in TRS}
    bases = [info.base_slot for _, info in wanted if info.base_slot]
    # only the ops these base values depend on (curves, mostly): not the whole rig
    env = program.evaluate_slots(np.array([float(frame)]), list(dict.fromkeys(bases)),
                                 {}) if bases else {}
    out = []
    for address, info in sorted(wanted, key=lambda w: w[0] not in custom):
        value = float(np.reshape(env[info.base_slot], -1)[0]) if info.base_slot else None
        node, attr = address.split(".", 1)
        out.append({"address": address, "node": node, "attr": attr, "custom": address in custom,
                    "value": value, "min": info.minimum, "max": info.maximum,
                    "driver": info.driver if info.base_slot is None else None})
    return out


def rig_size(block: np.ndarray, plan_: Plan) -> float:
    """The diagonal of the box around every mesh point and node origin in one frame block
    (spec units; 1 for an empty rig): the scale of grids, markers and tolerances."""
    lay = plan_.layout
    parts = [block[:lay.worlds].reshape(-1, 3),
             block[lay.worlds:lay.locals].reshape(-1, 16)[:, 12:15]]
    pts = np.concatenate(parts) if any(len(p) for p in parts) else np.zeros((1, 3))
    size = float(np.linalg.norm(pts.max(0) - pts.min(0))) if len(pts) else 0.0
    return size if size > 0 else 1.0
