"""The rig as data: the skeleton and the deformer stacks a compiled program carries.

Modelled on ozz-animation's runtime skeleton: flat arrays built once by the
compiler, validated once when a program is loaded, then read by every
consumer (exporters, `--joints`, `graph`, `render`, the text printer), so
none of them rebuilds structure from op labels or slot names.

Skeleton: one row per transform node (joints, locators, controls, groups,
IK handles, muscle sections, muscles), in depth-first pre-order with
siblings in spec order, so a parent always comes before its children;
`parents[i]` is the row of node i's parent, -1 for a root. The rest local
transform is the node's static channels in spec units and degrees, as
Maya composes them: local = T · [IS] · JO · R(order) · RA · S, with IS the
inverse of the parent's scale when segmentScaleCompensate is on. A node
whose world matrix its own op computes (a muscle) is `computed`; its
channels are not used and it has no parent.

Deformer stacks: per mesh, one record per deformer in stack order (the op
writing the mesh's points after that deformer), with how an exporter can
carry it (`export`): "linearSkin", "morphTargets" or "baked". That is the
op kind's own answer (Op.export_mode), so exporters compare no kind strings.

On disk (inside the `.rigc` npz, see rigc.evaluate.program) the arrays are
npz members and the rest one JSON record; no pickle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

EXPORT_MODES = ("linearSkin", "morphTargets", "baked")
_VECTORS = ("translate", "rotate", "scale", "joint_orient", "rotate_axis")


@dataclass(frozen=True)
class Attribute:
    """One attribute a node carries: limits are None where the spec gives none."""

    name: str
    default: float
    minimum: float | None
    maximum: float | None
    kind: str  # float | int | bool | enum


@dataclass
class Skeleton:
    """Every transform node as flat arrays; N nodes, A attributes over all of them."""

    names: list[str]
    kinds: list[str]  # joint, transform, locator, ikHandle, muscleSection, muscle, ...
    parents: np.ndarray  # (N,) int64, -1 for a root; parents[i] < i
    translate: np.ndarray  # (N, 3) float64, spec units
    rotate: np.ndarray  # (N, 3) float64, degrees
    scale: np.ndarray  # (N, 3) float64
    joint_orient: np.ndarray  # (N, 3) float64, degrees (zero for non-joints)
    rotate_axis: np.ndarray  # (N, 3) float64, degrees
    rotate_orders: list[str]  # (N,) e.g. "xyz"
    segment_scale_compensate: np.ndarray  # (N,) bool, True only where it applies (a parent)
    computed: np.ndarray  # (N,) bool: the world matrix comes from the node's own op
    world_slots: list[str]  # (N,) the slot holding each node's (F, 4, 4) world matrix
    attr_owner: np.ndarray  # (A,) int64 row of the node carrying each attribute (sorted)
    attr_names: list[str]  # (A,)
    attr_kinds: list[str]  # (A,)
    attr_values: np.ndarray  # (A, 3) float64: default, min, max (NaN: no limit)

    def __len__(self) -> int:
        return len(self.names)

    def index(self) -> dict[str, int]:
        """Node name -> row."""
        return {n: i for i, n in enumerate(self.names)}

    def parent_name(self, i: int) -> str | None:
        p = int(self.parents[i])
        return None if p < 0 else self.names[p]

    def attributes(self, i: int) -> list[Attribute]:
        """The attributes node i carries, in declaration order."""
        a, b = np.searchsorted(self.attr_owner, [i, i + 1])  # attr_owner is sorted
        rows = range(a, b)

        def limit(x: float) -> float | None:
            return None if np.isnan(x) else float(x)

        return [Attribute(self.attr_names[a], float(self.attr_values[a, 0]),
                          limit(self.attr_values[a, 1]), limit(self.attr_values[a, 2]),
                          self.attr_kinds[a]) for a in rows]

    def problems(self) -> list[str]:
        """What is wrong with the arrays (empty when they are consistent)."""
        n, a = len(self.names), len(self.attr_names)
        out = []
        for what, value, shape in (
                ("parents", self.parents, (n,)), ("segment_scale_compensate",
                                                  self.segment_scale_compensate, (n,)),
                ("computed", self.computed, (n,)), ("attr_owner", self.attr_owner, (a,)),
                ("attr_values", self.attr_values, (a, 3)),
                *((v, getattr(self, v), (n, 3)) for v in _VECTORS)):
            if np.shape(value) != shape:
                out.append(f"skeleton {what} has shape {np.shape(value)}, expected {shape}")
        for what, value, size in (("kinds", self.kinds, n), ("rotate_orders", self.rotate_orders, n),
                                  ("world_slots", self.world_slots, n),
                                  ("attr_kinds", self.attr_kinds, a)):
            if len(value) != size:
                out.append(f"skeleton {what} has {len(value)} entries for {size}")
        if out:
            return out
        if len(set(self.names)) != n:
            out.append("skeleton node names repeat")
        rows = np.arange(n)
        bad = np.flatnonzero((self.parents < -1) | (self.parents >= rows))
        if len(bad):
            out.append(f"skeleton node '{self.names[bad[0]]}' comes before its parent")
        if a and ((self.attr_owner < 0) | (self.attr_owner >= n)).any():
            out.append("a skeleton attribute belongs to no node")
        elif a and np.any(np.diff(self.attr_owner) < 0):
            out.append("skeleton attributes are not grouped by node")
        for v in _VECTORS:
            if not np.isfinite(getattr(self, v)).all():
                out.append(f"skeleton {v} is not finite")
        return out

    # -- artefact -----------------------------------------------------------
    def to_record(self, arrays: dict[str, np.ndarray]) -> dict:
        for v in ("parents", "segment_scale_compensate", "computed", "attr_owner",
                  "attr_values", *_VECTORS):
            arrays[f"skeleton.{v}"] = np.asarray(getattr(self, v))
        return {"names": self.names, "kinds": self.kinds, "rotate_orders": self.rotate_orders,
                "world_slots": self.world_slots, "attr_names": self.attr_names,
                "attr_kinds": self.attr_kinds}

    @classmethod
    def from_record(cls, rec: dict, arrays: dict[str, np.ndarray]) -> "Skeleton":
        """Raises KeyError/TypeError on a malformed record (the loader reports it)."""
        listed = {k: [str(x) for x in rec[k]] for k in ("names", "kinds", "rotate_orders",
                                                        "world_slots", "attr_names",
                                                        "attr_kinds")}
        typed = {"parents": np.int64, "attr_owner": np.int64, "segment_scale_compensate": bool,
                 "computed": bool, "attr_values": np.float64,
                 **{v: np.float64 for v in _VECTORS}}
        return cls(**listed, **{k: np.asarray(arrays[f"skeleton.{k}"]).astype(t, copy=False)
                                for k, t in typed.items()})


@dataclass(frozen=True)
class Deformer:
    """One stage of a mesh's deformer stack."""

    kind: str  # the op kind, e.g. skinCluster, blendShape, jiggle
    name: str  # the deformer node's name
    op: int  # index into Program.ops of the op writing this stage's points
    inputs: tuple[str, ...]  # the op's input slots (points first)
    envelope: str | None  # the slot of its envelope attribute, if it has one
    export: str  # how an exporter carries it: one of EXPORT_MODES


@dataclass
class MeshRig:
    """A mesh's source op and its deformer stack, bottom to top."""

    name: str
    source: int  # index into Program.ops of the op writing the undeformed points
    deformers: list[Deformer] = field(default_factory=list)


@dataclass
class Rig:
    """What a compiled program knows about the rig's structure."""

    skeleton: Skeleton
    meshes: list[MeshRig]

    def mesh(self, name: str) -> MeshRig:
        return next(m for m in self.meshes if m.name == name)

    def problems(self, ops) -> list[str]:
        """Consistency with the program's ops: indices in range, slots those ops write."""
        out = self.skeleton.problems()
        produced = {s for op in ops for s in op.outputs}
        missing = [s for s in self.skeleton.world_slots if s not in produced]
        if missing:
            out.append(f"no op writes the world matrix slot '{missing[0]}'")
        for m in self.meshes:
            for i in (m.source, *(d.op for d in m.deformers)):
                if not 0 <= i < len(ops):
                    out.append(f"mesh '{m.name}' names op {i} of {len(ops)}")
            for d in m.deformers:
                if d.export not in EXPORT_MODES:
                    out.append(f"deformer '{d.name}' has an unknown export mode '{d.export}'")
        return out

    def to_record(self, arrays: dict[str, np.ndarray]) -> dict:
        return {"skeleton": self.skeleton.to_record(arrays),
                "meshes": [{"name": m.name, "source": m.source,
                            "deformers": [[d.kind, d.name, d.op, list(d.inputs), d.envelope,
                                           d.export] for d in m.deformers]}
                           for m in self.meshes]}

    @classmethod
    def from_record(cls, rec: dict, arrays: dict[str, np.ndarray]) -> "Rig":
        meshes = [MeshRig(name=str(m["name"]), source=int(m["source"]),
                          deformers=[Deformer(str(k), str(n), int(i), tuple(map(str, inp)),
                                              None if e is None else str(e), str(x))
                                     for k, n, i, inp, e, x in m["deformers"]])
                  for m in rec["meshes"]]
        return cls(skeleton=Skeleton.from_record(rec["skeleton"], arrays), meshes=meshes)
