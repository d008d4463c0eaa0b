"""Stateful simulation ops: the one kind of op that steps through time.

The rest of the program is evaluated in frame batches; a simulation op
instead needs its inputs at every simulation frame from its start frame on.
When it runs for a batch of requested frames it asks its `SimulationCache`
for its stored per-frame state at those frames; the cache extends the
simulation as far as needed by evaluating only the op's upstream slots on
the integer frame grid, chunk by chunk, and stepping the op's kernel (which
is vectorised over vertices and loops over time inside). So `pose --frame N`
and a bake agree exactly, and repeated poses do not resimulate.

Frame grid: start, start+1, ... (one step per frame, `substeps` inside the
kernel). Frames before the start have the op's rest state; fractional frames
interpolate the stored state linearly between the two neighbouring steps.

Caches live in memory (in the op's runtime state: per op, for the last
MEMORY_CACHES override sets, so they go with the program and stay bounded) and on disk under
$RIGC_CACHE_DIR (default ~/.cache/rigc/sim/<key>/), as float32 state per
frame in chunk files plus a full float64 checkpoint at each chunk's end. The
caches stay under RIGC_CACHE_MAX together (rigc.cache_prune: least recently used entries
go first; this simulation's folder is touched when read, pruning runs after each
extension). The key hashes the program's spec hash (spec, every referenced file, rigc
version), rigc's own source, the op and the --set overrides of slots its stepping depends on
(an override of, e.g., the envelope reuses the simulation); anything else
changing invalidates it.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc import __version__
from rigc.cache_paths import cache_root, code_hash
from rigc.cache_prune import cache_max, prune, touch
from rigc.evaluate.ops import EvalContext, Op
from rigc.io.npzdata import read_own_npz

CHUNK_FRAMES = 100
MEMORY_CACHES = 4  # override sets an op keeps simulated in memory (least recently used goes)


@dataclass
class SimulationRuntime:
    """A simulation op's runtime state (Op.build_runtime), never saved."""

    caches: OrderedDict = field(default_factory=OrderedDict)  # key -> SimulationCache, LRU
    kernels: dict = field(default_factory=dict)  # time step -> what a subclass steps with


@dataclass
class SimulationOp(Op):
    """Subclasses implement rest_state, initial, step and apply.

    stored state: a dict of float arrays per frame (what the cache keeps,
    float32); full state: whatever the kernel needs to continue (float64).
    """

    start_frame: float = 1.0
    substeps: int = 1

    def build_runtime(self) -> SimulationRuntime:
        return SimulationRuntime()

    def stepped_inputs(self) -> tuple[str, ...]:
        """The inputs the stepping reads (initial, step); the others (e.g. an envelope)
        only `apply` reads, so --set on them reuses the simulation."""
        return tuple(self.inputs)

    def rest_state(self, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Stored state for frames before the start (inputs at those frames, leading F)."""
        raise NotImplementedError

    def initial(self, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Full state at the start frame from the inputs at that frame (leading axis 1)."""
        raise NotImplementedError

    def step(self, state: dict, inputs: dict[str, np.ndarray], dt: float,
             fast: bool | None = None):
        """Advance over a chunk: the stepped inputs have a leading axis C (frames start+k...);
        returns (stored per frame: dict of (C, ...) arrays, new full state). The first frame
        of the first chunk is the start frame itself (its stored state is the initial one).
        fast: the evaluation's kernel path (EvalContext.fast, one choice for a whole bake:
        rigc.io.bake.kernel_choice); an op with a compiled kernel runs it when True."""
        raise NotImplementedError

    def apply(self, inputs: dict[str, np.ndarray], stored: dict[str, np.ndarray]) -> dict:
        """The op's outputs at the requested frames from its inputs and stored state."""
        raise NotImplementedError

    def run(self, env, ctx: EvalContext) -> None:
        inputs = {s: env[s] for s in self.inputs}
        cache = SimulationCache.get(ctx, self)
        stored = cache.stored_at(ctx.frames, inputs, ctx.fast)
        env.update(self.apply(inputs, stored))


class SimulationCache:
    """Per (program, op, overrides): simulated frames so far, in memory and on disk."""

    def __init__(self, key: str, op: SimulationOp, ctx: EvalContext, overrides: dict):
        self.key, self.op = key, op
        self.program, self.overrides, self.fps = ctx.program, dict(overrides), ctx.fps
        self.chunks: list[dict[str, np.ndarray]] = []  # stored state, CHUNK_FRAMES per chunk
        self.done = 0  # frames simulated (from the start frame)
        self.state: dict | None = None
        self.folder = _cache_root() / key if _cache_root() else None
        self._load_disk()

    @classmethod
    def get(cls, ctx: EvalContext, op: SimulationOp) -> "SimulationCache":
        """The op's cache for this evaluation's overrides: from the op's runtime state (the
        most recently used MEMORY_CACHES of them), else a new one (read from disk if there).
        The kernel path (ctx.fast True: compiled) is part of the key: the two paths round
        differently, so a simulation made on one is never continued or read on the other."""
        spec_hash = ctx.program.spec_hash if ctx.program is not None else ""
        read = _upstream_reads(ctx.program, op) if ctx.program is not None else None
        overrides = {k: v for k, v in ctx.overrides.items() if read is None or k in read}
        raw = json.dumps([__version__, code_hash(), spec_hash, op.label, op.outputs,
                          sorted(overrides.items()), ctx.fast is True])
        key = hashlib.sha256(raw.encode()).hexdigest()[:32]
        memory = op.state().caches
        if key in memory:
            memory.move_to_end(key)
        else:
            memory[key] = cls(key, op, ctx, overrides)
            while len(memory) > MEMORY_CACHES:
                memory.popitem(last=False)
        return memory[key]

    # -- reading -----------------------------------------------------------
    def stored_at(self, frames: np.ndarray, inputs: dict[str, np.ndarray],
                  fast: bool | None = None) -> dict:
        start = self.op.start_frame
        rel = frames - start
        need = int(np.ceil(rel.max())) + 1 if rel.max() >= 0 else 0
        if need > self.done:
            self._extend(need, fast)
        before = rel < 0
        lo = np.clip(np.floor(rel).astype(np.int64), 0, max(self.done - 1, 0))
        hi = np.clip(lo + 1, 0, max(self.done - 1, 0))
        t = np.clip(rel - np.floor(rel), 0.0, 1.0)
        out = {}
        rest = self.op.rest_state(inputs) if before.any() else None
        for name in (self.chunks[0] if self.chunks else {}):
            a, b = self._gather(name, lo), self._gather(name, hi)
            tt = t.reshape((-1,) + (1,) * (a.ndim - 1))
            value = a.astype(np.float64) * (1 - tt) + b.astype(np.float64) * tt
            if rest is not None:
                r = np.broadcast_to(rest[name], value.shape)
                value = np.where(before.reshape(tt.shape), r, value)
            out[name] = value
        if not out and rest is not None:  # nothing simulated yet: every frame is before start
            out = {k: np.broadcast_to(v, (len(frames),) + v.shape[1:]) for k, v in rest.items()}
        return out

    def _gather(self, name: str, idx: np.ndarray) -> np.ndarray:
        c, r = np.divmod(idx, CHUNK_FRAMES)
        return np.stack([self.chunks[ci][name][ri] for ci, ri in zip(c, r)])

    # -- simulating --------------------------------------------------------
    def _extend(self, need: int, fast: bool | None) -> None:
        """Simulate whole chunks until at least `need` frames are stored (`fast`: the
        evaluation's kernel option, EvalContext.fast). Each chunk's files are written by
        a thread of this call while the next chunk is simulated (the kernels release the
        GIL), one file after the other, so the disk always holds a prefix of the chunks;
        all are written when this returns."""
        from concurrent.futures import ThreadPoolExecutor

        op = self.op
        dt = 1.0 / self.fps
        written, budget = 0, cache_max() // 4  # a long extension prunes as it goes
        with ThreadPoolExecutor(1, thread_name_prefix="rigc-sim-save") as writer:
            pending = []
            while self.done < need:
                first = self.done
                frames = op.start_frame + np.arange(first, first + CHUNK_FRAMES,
                                                    dtype=np.float64)
                stepped = op.stepped_inputs()
                env = self.program.evaluate_slots(frames, stepped, self.overrides, fast)
                inputs = {s: np.broadcast_to(env[s], (len(frames),) + env[s].shape[1:])
                          for s in stepped}
                if self.state is None:
                    self.state = op.initial({s: v[:1] for s, v in inputs.items()})
                stored, self.state = op.step(self.state, inputs, dt, fast)
                stored = {k: np.asarray(v, dtype=np.float32) for k, v in stored.items()}
                self.chunks.append(stored)
                self.done += CHUNK_FRAMES
                if self.folder is not None:  # the state copied: a kernel may step it in place
                    state = {k: np.array(v) for k, v in self.state.items()}
                    pending.append(writer.submit(_save_checkpoint, self.folder,
                                                 len(self.chunks) - 1, stored, state))
                written += sum(np.asarray(v).nbytes for part in (stored, self.state)
                               for v in part.values())
                if written > budget:
                    _wait(pending)
                    self._prune()
                    written = 0
            _wait(pending)
        self._prune()

    def _prune(self) -> None:
        """Keep the disk caches under RIGC_CACHE_MAX; if this simulation alone is over
        it, it was removed, and it stops writing to disk (it stays in memory)."""
        if self.folder is not None and not prune(keep=self.folder):
            self.folder = None

    # -- disk --------------------------------------------------------------
    def _load_disk(self) -> None:
        if self.folder is None or not self.folder.is_dir():
            return
        index = 0
        while (self.folder / f"chunk{index:06d}.npz").exists() and \
                (self.folder / f"state{index:06d}.npz").exists():
            chunk = read_own_npz(self.folder / f"chunk{index:06d}.npz")
            state = read_own_npz(self.folder / f"state{index:06d}.npz")
            if chunk is None or state is None:  # damaged: simulate again from here
                break
            self.chunks.append(chunk)
            self.state = state
            index += 1
        self.done = index * CHUNK_FRAMES
        touch(self.folder)  # recently used: pruned last


def _save_checkpoint(folder: Path, index: int, chunk: dict, state: dict) -> None:
    """Chunk `index`'s stored frames and the full state at its end, each file atomic."""
    from rigc.io.atomic import atomic_save_npz

    try:
        atomic_save_npz(folder / f"chunk{index:06d}.npz", chunk)
        atomic_save_npz(folder / f"state{index:06d}.npz", state)
    except OSError:
        pass  # a read-only or full cache folder only costs speed


def _wait(pending: list) -> None:
    """Wait for the submitted writes (an error there other than an OSError, which only
    costs speed, is raised here), and forget them."""
    for done in pending:
        done.result()
    pending.clear()


def _upstream_reads(program, op: SimulationOp) -> set[str]:
    """Every slot the op's stepped inputs depend on: the overrides that change the
    simulation are the ones among these (others, e.g. the envelope, do not)."""
    producer = {out: other for other in program.ops for out in other.outputs}
    read, stack = set(), list(op.stepped_inputs())
    while stack:
        slot = stack.pop()
        if slot in read:
            continue
        read.add(slot)
        if slot in producer:
            stack += producer[slot].inputs
    return read


def _cache_root() -> Path | None:
    """The on-disk simulation cache folder; RIGC_CACHE_DIR='' disables it."""
    return cache_root("sim")