"""The compiled program: an ordered list of ops plus what it outputs.

It is the artefact `rigc build` writes and `pose`/`bake` load, so its
on-disk form is versioned: an uncompressed npz holding the arrays and one
JSON record (`program.json`) describing ops, outputs and the rig description
(rigc.evaluate.rig). No pickle. Ops are named by kind only (the modules come
from rigc.evaluate.op_kinds). Loading reads a bounded amount (rigc.evaluate.
artefact) and checks the program before anything uses it: a damaged, foreign
or old-format file is exit 2, naming the file.

Format history: 1 (until the rig description); 2 adds `rig`, drops op modules.
"""

from __future__ import annotations


import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc import __version__
from rigc.bounds import MAX_FRAMES
from rigc.errors import EvalError, Mark, SpecError
from rigc.evaluate.ops import EvalContext, Op, op_classes
from rigc.evaluate.rig import Rig
from rigc.kernels.skin_fast import evaluation_choice
from rigc.slots import attribute, mesh_stage

FORMAT_VERSION = 2
SMALL_MESH = 2000  # vertices: meshes up to this size are evaluated with the rig part
MAGIC = "rigc-program"
PROGRAM_SUFFIX = ".rigc"  # a compiled program's file name suffix
FLOAT32_MAX = float(np.finfo(np.float32).max)  # outputs are stored as float32: beyond is inf


@dataclass
class MeshOutput:
    name: str
    slot: str
    faces: np.ndarray  # (M, 3) int64
    uvs: np.ndarray | None  # (V, 2) or None
    vertex_count: int


@dataclass
class AttributeInfo:
    """What `--set node.attr=V` may touch: the attribute's base-value slot."""

    base_slot: str | None  # None: a replacing driver owns the attribute
    driver: str | None  # label of the driver, for messages
    minimum: float | None = None  # the attribute's declared range, which --set obeys
    maximum: float | None = None


@dataclass
class Result:
    """Evaluated outputs, each with a leading frame axis of length F."""

    frames: np.ndarray
    meshes: dict[str, np.ndarray]  # name -> (F, V, 3)
    matrices: dict[str, np.ndarray]  # transform node -> (F, 4, 4) world matrix
    slots: dict[str, np.ndarray] = field(default_factory=dict)  # evaluate(slots=): (F, ...)


@dataclass
class Program:
    name: str
    units: str
    fps: float
    frame_range: tuple[float, float]
    spec_file: str
    spec_hash: str
    ops: list[Op]
    meshes: list[MeshOutput]
    transforms: dict[str, str]  # node name -> world-matrix slot
    attributes: dict[str, AttributeInfo]  # "node.longName" -> info
    aliases: dict[str, str]  # short attribute name -> long name
    tests: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)
    sources: list = field(default_factory=list)  # every file the compile read (spec_hash_of)
    rig: Rig | None = None  # the skeleton and deformer stacks (always set by the compiler)
    # runtime, not saved: stages()' last split, (small, (rig ops, mesh ops, wanted slots))
    stage_split: tuple | None = field(default=None, init=False, repr=False, compare=False)

    # -- evaluation ------------------------------------------------------
    def resolve_override(self, address: str) -> str:
        """Turn a user's `node.attr` into the base slot that --set replaces."""
        if address.count(".") != 1:
            raise SpecError(f"--set expects node.attribute=value, got '{address}'", Mark("--set"))
        node, attr = address.split(".")
        attr = self.aliases.get(attr, attr)
        info = self.attributes.get(attribute(node, attr))
        if info is None:
            import difflib

            close = difflib.get_close_matches(attribute(node, attr), self.attributes, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SpecError(f"unknown attribute '{address}'{hint}", Mark("--set"))
        if info.base_slot is None:
            raise SpecError(f"'{address}' is driven by {info.driver}; --set changes base values "
                            "only (set the driver's inputs instead)", Mark("--set"))
        return info.base_slot

    def resolve_overrides(self, overrides: dict[str, float] | None) -> dict[str, float]:
        """{node.attr: value} -> {base slot: value}; a value outside the attribute's declared
        min/max is refused like a spec value would be."""
        slots = {}
        for address, value in (overrides or {}).items():
            slot = self.resolve_override(address)
            node, attr = address.split(".")
            info = self.attributes[attribute(node, self.aliases.get(attr, attr))]
            low, high = info.minimum, info.maximum
            if (low is not None and value < low) or (high is not None and value > high):
                bounds = f"[{'-inf' if low is None else f'{low:g}'}, " \
                         f"{'inf' if high is None else f'{high:g}'}]"
                raise SpecError(f"--set {address}={value:g} is outside the attribute's range "
                                f"{bounds}", Mark("--set"))
            slots[slot] = float(value)
        return slots

    def simulation_start(self) -> float | None:
        """The earliest start frame of the program's simulations (None: it has none)."""
        from rigc.evaluate.simulation import SimulationOp

        starts = [op.start_frame for op in self.ops if isinstance(op, SimulationOp)]
        return min(starts) if starts else None

    def check_frames(self, frames, mark: Mark) -> None:
        """Frames must be finite and within ±MAX_FRAMES, the bound frame ranges have; a
        simulation steps every frame from its start, so there the distance from the start
        counts against the same bound (`pose --frame 1e9` would otherwise run for days)."""
        frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
        if not np.isfinite(frames).all():
            raise SpecError(f"frame {frames[~np.isfinite(frames)][0]:g} is not a finite number",
                            mark)
        far = frames[np.abs(frames) > MAX_FRAMES]
        if far.size:
            raise SpecError(f"frame {far[0]:.10g} is beyond frame ±{MAX_FRAMES}", mark)
        start = self.simulation_start() if frames.size else None
        if start is not None and frames.max() - start > MAX_FRAMES:
            last = frames.max()
            raise SpecError(f"frame {last:.10g} is {last - start:.10g} frames after the "
                            f"simulation's start frame {start:.10g}; a simulation runs at most "
                            f"{MAX_FRAMES} frames", mark)

    def evaluate(self, frames, overrides: dict[str, float] | None = None,
                 meshes: bool = True, matrices: bool = True, fast: bool | None = None,
                 slots: tuple[str, ...] = ()) -> Result:
        """Evaluate a batch of frames in one pass over the ops (`matrices=False`: a bake
        wants only the meshes, so the world matrices are neither gathered nor checked).
        `fast`: the compiled skinning kernels (EvalContext.fast; None: by each call's size).
        `slots`: further slots to return in Result.slots, each broadcast to (F, ...) (the
        viewer's guides read pole vectors this way)."""
        frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
        self.check_frames(frames, Mark("frames"))
        env = self._run(self.ops, frames, self.resolve_overrides(overrides), fast=fast)
        count = len(frames)
        out_meshes = {}
        if meshes:
            for m in self.meshes:
                pts = np.broadcast_to(env[m.slot], (count, m.vertex_count, 3))
                check_finite(pts, f"mesh '{m.name}'", frames)
                out_meshes[m.name] = pts
        worlds = {n: np.broadcast_to(env[s], (count, 4, 4))
                  for n, s in (self.transforms.items() if matrices else ())}
        for name, mat in worlds.items():
            check_finite(mat, f"world matrix of '{name}'", frames)
        extra = {s: np.broadcast_to(env[s], (count, *np.shape(env[s])[1:])) for s in slots}
        return Result(frames=frames, meshes=out_meshes, matrices=worlds, slots=extra)

    def evaluate_slots(self, frames: np.ndarray, slots, overrides: dict[str, float],
                       fast: bool | None = None) -> dict:
        """Evaluate only what `slots` depend on (overrides already resolved to base slots).

        Simulation ops use this to get their inputs on their own frame grid.
        """
        producer = {}
        for i, op in enumerate(self.ops):
            for out in op.outputs:
                producer[out] = i
        needed: set[int] = set()
        stack = [producer[s] for s in slots]
        while stack:
            i = stack.pop()
            if i in needed:
                continue
            needed.add(i)
            stack += [producer[s] for s in self.ops[i].inputs]
        return self._run([op for i, op in enumerate(self.ops) if i in needed],
                         np.asarray(frames, dtype=np.float64), overrides, fast=fast)

    def evaluate_chunks(self, frames, overrides: dict[str, float] | None = None,
                        mesh_chunk: int | None = None, small: int | None = None,
                        fast: bool | None = None):
        """Yield (start, stop, meshes) over `frames`, for bakes of many frames.

        The rig part (curves, transforms, expressions, constraints, IK: small
        arrays) is evaluated for all of `frames` in one pass, so its per-op cost
        is paid once per batch; the mesh part (every op that reads or writes mesh
        points, and all that depends on them) runs in sub-chunks of `mesh_chunk`
        frames, so mesh-sized arrays stay small. Same values as evaluate() (`fast`
        as there).
        """
        frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
        self.check_frames(frames, Mark("frames"))
        slots = self.resolve_overrides(overrides)
        rig, mesh, wanted = self.stages(small)
        count = len(frames)
        step = max(1, mesh_chunk or count)
        shared = self._run(rig, frames, slots, fast=fast)
        for a in range(0, count, step):
            b = min(count, a + step)
            env = {k: shared[k][a:b] if len(shared[k]) == count else shared[k]
                   for k in wanted if k in shared}  # slices: views, not copies
            env = self._run(mesh, frames[a:b], slots, env, fast)
            out = {}
            for m in self.meshes:
                pts = np.broadcast_to(env[m.slot], (b - a, m.vertex_count, 3))
                check_finite(pts, f"mesh '{m.name}'", frames[a:b])
                out[m.name] = pts
            yield a, b, out

    def stages(self, small: int | None = None) -> tuple[list[Op], list[Op], set[str]]:
        """(rig ops, mesh ops, the rig slots the mesh part reads), split once.

        An op is in the mesh part if it reads or writes the points of a mesh of
        more than `small` vertices (default SMALL_MESH), or reads what a mesh op
        wrote; small meshes (muscles, proxies) stay in the rig part, whose batch
        is long."""
        small = SMALL_MESH if small is None else small
        if self.stage_split is None or self.stage_split[0] != small:
            sizes = {m.name: m.vertex_count for m in self.meshes}

            def big(slot: str) -> bool:
                staged = mesh_stage(slot)
                return staged is not None and sizes.get(staged[0], small + 1) > small

            rig, mesh, heavy = [], [], set()
            for op in self.ops:
                if any(big(s) for s in op.outputs) or any(s in heavy or big(s)
                                                         for s in op.inputs):
                    mesh.append(op)
                    heavy.update(op.outputs)
                else:
                    rig.append(op)
            wanted = ({s for op in mesh for s in op.inputs} | {m.slot for m in self.meshes}) \
                - heavy
            self.stage_split = (small, (rig, mesh, wanted))
        return self.stage_split[1]

    def prepare(self, ops=None) -> None:
        """Build the runtime state of `ops` (default: all) that have none yet (Op.prepare):
        the explicit step between the saved records and evaluation."""
        for op in self.ops if ops is None else ops:
            if op.runtime is None:
                op.prepare()

    def _run(self, ops, frames: np.ndarray, overrides: dict[str, float],
             env: dict[str, np.ndarray] | None = None, fast: bool | None = None) -> dict:
        self.prepare(ops)
        ctx = EvalContext(frames=frames, fps=self.fps, overrides=overrides, program=self,
                          fast=evaluation_choice(fast))
        env = {} if env is None else env
        with np.errstate(all="ignore"):
            for op in ops:
                op.run(env, ctx)
        return env

    # -- artefact ----------------------------------------------------------
    def save(self, path: str | Path) -> None:
        from rigc.io.atomic import atomic_write

        arrays: dict[str, np.ndarray] = {}
        record = {
            "magic": MAGIC,
            "format": FORMAT_VERSION,
            "rigc": __version__,
            "name": self.name,
            "units": self.units,
            "fps": self.fps,
            "frame_range": list(self.frame_range),
            "spec_file": self.spec_file,
            "spec_hash": self.spec_hash,
            "ops": [op.to_record(f"op{i}", arrays) for i, op in enumerate(self.ops)],
            "meshes": [],
            "transforms": self.transforms,
            "attributes": {k: [v.base_slot, v.driver, v.minimum, v.maximum]
                           for k, v in self.attributes.items()},
            "aliases": self.aliases,
            "tests": self.tests,
            "summary": self.summary,
            "sources": self.sources,
            "rig": self.rig.to_record(arrays),
        }
        for i, m in enumerate(self.meshes):
            arrays[f"mesh{i}.faces"] = m.faces
            if m.uvs is not None:
                arrays[f"mesh{i}.uvs"] = m.uvs
            record["meshes"].append({"name": m.name, "slot": m.slot, "vertex_count": m.vertex_count,
                                     "uvs": m.uvs is not None})
        arrays["program.json"] = np.frombuffer(json.dumps(record).encode(), dtype=np.uint8)
        with atomic_write(path) as fh:
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "Program":
        """Read and check a `.rigc`; SpecError (exit 2) if it is not a sound program of this
        format."""
        from rigc.evaluate.artefact import check_program, read_arrays

        where = Mark(str(path))

        def damaged(why: str) -> SpecError:
            return SpecError(f"'{path}' is not a sound compiled rigc program ({why}); "
                             "rebuild it with 'rigc build'", where)

        arrays = read_arrays(path)
        try:
            record = json.loads(bytes(arrays.pop("program.json")).decode())
        except (KeyError, ValueError, RecursionError):
            raise damaged("no readable program.json") from None
        if not isinstance(record, dict) or record.get("magic") != MAGIC:
            raise SpecError(f"'{path}' is not a compiled rigc program", where)
        if record.get("format") != FORMAT_VERSION:
            raise SpecError(f"'{path}' is a compiled program of format {record.get('format')} "
                            f"(written by rigc {record.get('rigc')}); this rigc reads format "
                            f"{FORMAT_VERSION}: recompile it from its spec with 'rigc build'",
                            where)
        try:
            classes = op_classes()
            ops = [Op.from_record(r, arrays, classes) for r in record["ops"]]
            meshes = [MeshOutput(name=m["name"], slot=m["slot"], faces=arrays[f"mesh{i}.faces"],
                                 uvs=arrays.get(f"mesh{i}.uvs") if m["uvs"] else None,
                                 vertex_count=m["vertex_count"])
                      for i, m in enumerate(record["meshes"])]
            program = cls(
                name=record["name"], units=record["units"], fps=record["fps"],
                frame_range=tuple(record["frame_range"]), spec_file=record["spec_file"],
                spec_hash=record["spec_hash"], ops=ops, meshes=meshes,
                transforms=record["transforms"],
                attributes={k: AttributeInfo(*v) for k, v in record["attributes"].items()},
                aliases=record["aliases"], tests=record["tests"], summary=record["summary"],
                sources=record["sources"], rig=Rig.from_record(record["rig"], arrays))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise damaged(f"a missing or malformed entry: {type(exc).__name__} {exc}") from None
        try:
            problem = check_program(program)
        except (TypeError, ValueError, AttributeError) as exc:
            problem = f"a malformed entry: {type(exc).__name__} {exc}"
        if problem:
            raise damaged(problem)
        return program


def spec_hash_of(files) -> str:
    """The spec hash: rigc's version and the bytes of every file a compile read, in order
    (a file that cannot be read, or is no longer a regular file, counts as empty: a cache
    lookup must not block on a FIFO put in a source's place)."""
    import hashlib

    from rigc.regular_files import open_regular

    h = hashlib.sha256(__version__.encode())
    for f in files:
        try:
            with open_regular(f) as fh:
                while block := fh.read(1 << 20):
                    h.update(block)
        except OSError:
            pass
    return h.hexdigest()


def check_finite(values: np.ndarray, what: str, frames: np.ndarray) -> None:
    """The last guard: no NaN or inf ever leaves rigc, and outputs are stored as float32,
    so a value beyond float32's range (|x| > 3.4e38, inf once stored) counts as not finite.

    One pass: float64 rows are reduced to their sum of squares (np.einsum, about the cost of
    a sum, no temporary), which is at most FLOAT32_MAX**2 exactly when every value of the
    row is in range (NaN and inf make it fail too); float32 rows (already in range unless
    inf) to their sum. Only rows that fail (or overflow) are checked value by value.
    """
    rows = values.reshape(len(frames), -1)
    with np.errstate(over="ignore", invalid="ignore"):
        if rows.dtype == np.float32:
            suspect = ~np.isfinite(rows.sum(axis=1))
        else:
            rows = rows.astype(np.float64, copy=False)
            suspect = ~(np.einsum("ij,ij->i", rows, rows) <= FLOAT32_MAX ** 2)
    if suspect.any():
        bad = suspect.copy()
        bad[suspect] = ~(np.abs(rows[suspect]) <= FLOAT32_MAX).all(axis=1)
        if bad.any():
            raise EvalError(f"{what} is not finite at frame {frames[np.argmax(bad)]:g} (NaN, "
                            f"inf or beyond float32's ±{FLOAT32_MAX:.3g}, its stored form)")
