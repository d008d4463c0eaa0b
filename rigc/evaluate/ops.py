"""The compiled program's instructions: small records with explicit slots.

An op reads named slots from the environment and writes named slots. Every
value is an array whose leading axis is the frame axis, of length F or 1 (a
value that does not change over frames; numpy broadcasting does the rest).
Ops are plain dataclasses whose fields are arrays, numbers, strings or lists
and dicts of those, so a program saves to an npz + JSON without pickle.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

@dataclass(frozen=True)
class GuidePoint:
    """A point a viewer guide passes through, in world space at each frame: either a point
    `offset` (3,) in the local space of the node whose (F, 4, 4) world matrix is in slot
    `world`, or the world position held in three scalar slots `xyz` (e.g. a pole vector)."""

    world: str | None = None
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    xyz: tuple[str, str, str] | None = None


@dataclass(frozen=True)
class Guide:
    """A shape a viewer draws for an op that is neither a mesh nor a transform node: a pole
    vector's line to its chain's middle joint ("pole", "line", 2 points), a collider
    ("collider", "sphere": 1 point + radius; "capsule": 2 points + radius). Spec units."""

    kind: str  # pole | collider
    shape: str  # line | sphere | capsule
    points: tuple[GuidePoint, ...]
    radius: float = 0.0
    label: str = ""  # the op it comes from, for the viewer's picking panel


@dataclass
class EvalContext:
    """Per-evaluation inputs: the frame batch, user overrides and evaluation options."""

    frames: np.ndarray  # (F,) float64
    fps: float
    overrides: dict[str, float] = field(default_factory=dict)  # base slot -> value
    program: Any = None  # the Program being evaluated (simulation ops evaluate upstream)
    # the compiled skinning/blend-shape kernels (rigc.kernels.skin_fast): None decides per
    # call by its size, True uses them (numba is installed: skin_fast.evaluation_choice),
    # False never
    fast: bool | None = None

    @property
    def time(self) -> np.ndarray:
        return self.frames / self.fps


@dataclass
class Op:
    """One instruction. Subclasses set OPCODE and implement run()."""

    OPCODE: ClassVar[str] = ""
    label: str  # what the user wrote, for messages ("skinCluster arm_skin_skinCluster")
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    origin: tuple[str, int, int]  # spec file, line, col the op came from

    # Runtime state: what run() needs beyond the saved fields, built from them once (a
    # curve bank, a skinner's tables, a compiled statement) and never saved. Unannotated,
    # so not a dataclass field: records and equality ignore it. None until prepare().
    runtime = None

    def run(self, env: dict[str, np.ndarray], ctx: EvalContext) -> None:
        raise NotImplementedError

    def build_runtime(self) -> Any:
        """The op's runtime state from its saved fields; None if it needs none."""
        return None

    def prepare(self) -> None:
        """Build the runtime state (Program.prepare calls it before ops run; call it again
        after changing saved fields, e.g. a corrective's finalize replacing shapes)."""
        self.runtime = self.build_runtime()

    def state(self) -> Any:
        """The runtime state, for run(): prepared now if nobody has (an op run by itself)."""
        if self.runtime is None:
            self.prepare()
        return self.runtime

    # -- serialisation: arrays go to the npz, everything else to JSON --------
    def to_record(self, prefix: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
        rec: dict[str, Any] = {"kind": self.OPCODE}
        for f in dataclasses.fields(self):
            rec[f.name] = _encode(getattr(self, f.name), f"{prefix}.{f.name}", arrays)
        return rec

    def problems(self) -> list[str]:
        """What is inconsistent in this op's saved fields (checked when a program is loaded,
        so a damaged file is a clear error instead of a crash mid-evaluation). Op kinds
        override it for the arrays they index with."""
        return []

    def export_mode(self) -> str:
        """How an exporter carries this op as a mesh deformer (rigc.evaluate.rig.EXPORT_MODES):
        "linearSkin", "morphTargets" (the op has `morph_targets`, see rigc.io.rigview) or
        "baked" (per-frame morph targets, or left out). An op kind that a format can carry
        says so by overriding this; exporters ask, never compare kind names."""
        return "morphTargets" if hasattr(self, "morph_targets") else "baked"

    def kernel_work(self) -> dict[str, int]:
        """What one frame of this op asks of a kernel that has a compiled path, in
        rigc.io.kernel_cost.Work's fields (e.g. {"linear": vertices}); {} for none. The
        cost model sums these to choose a bake's path; an op kind with a compiled kernel
        overrides it."""
        return {}

    # a mesh source op's layer in the viewer (rigc.view): "mesh", or "muscle" for the
    # surfaces a muscle op lofts; the viewer toggles each layer
    VIEW_LAYER: ClassVar[str] = "mesh"

    def guides(self) -> list[Guide]:
        """What a viewer draws for this op besides meshes and nodes (pole lines, colliders),
        placed by slots the op reads; an op kind with such shapes overrides this."""
        return []

    @staticmethod
    def from_record(rec: dict[str, Any], arrays,
                    classes: dict[str, type["Op"]] | None = None) -> "Op":
        """The op a record describes. `classes` (OPCODE -> class, from op_classes()) is a
        loader's memo over many records; a kind not in it has its module imported from the
        static table rigc.evaluate.op_kinds.OP_MODULES (never a module path from the file).
        Raises KeyError for a kind missing from that table."""
        classes = {} if classes is None else classes
        kind = rec["kind"]
        if kind not in classes:
            classes.update(op_classes())
        if kind not in classes:
            import importlib

            from rigc.evaluate.op_kinds import OP_MODULES

            importlib.import_module(OP_MODULES[kind])  # KeyError: not a kind rigc knows
            classes.update(op_classes())
        cls = classes[kind]
        kwargs = {f.name: _decode(rec[f.name], arrays) for f in dataclasses.fields(cls)}
        for name in ("inputs", "outputs", "origin"):
            kwargs[name] = tuple(kwargs[name])
        return cls(**kwargs)


def unfused(ops: list[Op]) -> list[Op]:
    """`ops` with each fused batch (an op with `member_ops()`, e.g. rigc.ops.ik's
    RotatePlaneBatchOp) replaced by the ops it stands for, in order: what code asking
    about single nodes (reach warnings, match, counts) iterates instead of program.ops."""
    return [member for op in ops
            for member in (op.member_ops() if hasattr(op, "member_ops") else (op,))]


def op_classes() -> dict[str, type[Op]]:
    """OPCODE -> class of every Op subclass imported so far (Python's own record of
    subclasses: no registry of our own to fill at import time)."""
    found: dict[str, type[Op]] = {}
    stack = list(Op.__subclasses__())
    while stack:
        cls = stack.pop()
        if cls.OPCODE:
            found[cls.OPCODE] = cls
        stack += cls.__subclasses__()
    return found


# exactly these types (not np.float64, a float subclass) are saved as they are
_PLAIN = frozenset({str, int, float, bool, type(None)})


def _encode(value, key: str, arrays: dict[str, np.ndarray]):
    if isinstance(value, np.ndarray):
        arrays[key] = value
        return {"$array": key}
    if isinstance(value, (list, tuple)):
        if set(map(type, value)) <= _PLAIN:  # e.g. the slot names of inputs and outputs
            return list(value)
        return [_encode(v, f"{key}.{i}", arrays) for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {"$dict": [[k, _encode(v, f"{key}.{i}", arrays)] for i, (k, v) in enumerate(value.items())]}
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _decode(value, arrays):
    if isinstance(value, dict):
        if "$array" in value:
            return arrays[value["$array"]]
        if "$dict" in value:
            return {k: _decode(v, arrays) for k, v in value["$dict"]}
        return value
    if isinstance(value, list):
        return [_decode(v, arrays) for v in value]
    return value
