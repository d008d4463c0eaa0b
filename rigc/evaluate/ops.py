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
        # the artefact's key stays "kind" (its encoding belongs to the loader)
        rec: dict[str, Any] = {"kind": self.OPCODE, "module": type(self).__module__}
        for f in dataclasses.fields(self):
            rec[f.name] = _encode(getattr(self, f.name), f"{prefix}.{f.name}", arrays)
        return rec

    @staticmethod
    def from_record(rec: dict[str, Any], arrays,
                    classes: dict[str, type["Op"]] | None = None) -> "Op":
        """The op a record describes. `classes` (OPCODE -> class, from op_classes()) is a
        loader's memo over many records; a kind not in it is imported and added."""
        classes = {} if classes is None else classes
        if rec["kind"] not in classes:
            classes.update(op_classes())
        if rec["kind"] not in classes:
            _import_op_module(rec)
            classes.update(op_classes())
        if rec["kind"] not in classes:
            raise KeyError(rec["kind"])
        cls = classes[rec["kind"]]
        kwargs = {f.name: _decode(rec[f.name], arrays) for f in dataclasses.fields(cls)}
        for name in ("inputs", "outputs", "origin"):
            kwargs[name] = tuple(kwargs[name])
        return cls(**kwargs)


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


def _import_op_module(rec: dict) -> None:
    """Import only the op module that defines an opcode (fast `pose` of a program):
    a module of rigc.ops and nothing else, whatever the file says (loading never imports
    the compiler, a node kind or anything outside rigc)."""
    import importlib

    name = _op_module(rec.get("module", ""))
    if name is not None:
        try:
            importlib.import_module(name)
        except ImportError:
            pass


# where the ops of the compiler's own modules went when ops moved to rigc/ops/
_MOVED = {"rigc.compile.hierarchy": "rigc.ops.transforms",
          "rigc.compile.sources": "rigc.ops.sources"}


def _op_module(module) -> str | None:
    """The rigc.ops module holding an op recorded in `module` (None: not an op module).
    A program saved before ops moved to rigc/ops/ names rigc.nodes.X or a compiler
    module; their ops are in rigc.ops.X now."""
    if not isinstance(module, str):
        return None
    module = _MOVED.get(module, module)
    if module.startswith("rigc.nodes."):
        module = "rigc.ops." + module.removeprefix("rigc.nodes.")
    tail = module.removeprefix("rigc.ops.")
    return module if tail != module and tail.isidentifier() else None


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
