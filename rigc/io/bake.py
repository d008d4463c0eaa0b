"""Bakes: evaluate a frame range in chunks and stream them into one npz.

Layout (a contract: scripts depend on it): one float32 array per mesh,
named after the mesh, shape (frames, vertices, 3), world positions in spec
units in the mesh's vertex order; plus a float64 array `frames`. Stored
uncompressed, with fixed zip timestamps, so the same bake is byte-identical.

How (every byte is written once; `OUT.npz.parts/` is the working folder):
0. the bake takes the folder's lock (rigc.io.bake_lock): a second bake to the
   same output fails at once;
1. plan: an interrupted bake's output (`bake.npz.tmp`, whose journal
   `manifest.json` says how many frames it holds, re-checked by CRC) is
   resumed; valid farm parts (`part_<first>_<last>.npz`) after it are reused;
   the rest is cut into chunks. Both count only if made with the same key
   (bake_key: the spec and every file it read, --set, units, fps, rigc's code;
   the journal also the frames and the skinning kernels): anything else is
   recomputed, and the stream restarts;
2. with an executor (process pool, Dask) the chunks become parts first;
3. in frame order, each chunk is evaluated (or read from its part) and
   written in place into `bake.npz.tmp` (rigc.io.npz_stream), and the
   journal is rewritten;
4. the zip headers are written, the file fsync'ed and renamed to `OUT.npz`,
   and the parts folder removed. A killed bake leaves the previous `OUT.npz`
   untouched. Parts and journal are caches checked when read, so they are
   not fsync'ed; the output is.
A bake that fails (an exception: exit 1, 2 or 3 from the CLI) removes the
folder; one interrupted (KeyboardInterrupt: Ctrl-C, SIGINT) or killed by a
signal (SIGTERM, SIGKILL) leaves it, to resume. A farm job (`part_of=True`)
writes only its frames' part, takes no lock and removes nothing but its own
temporary file.
"""

from __future__ import annotations

import hashlib
import json
import os
import queue
import shutil
import sys
import threading
import time
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigc import __version__
from rigc.bounds import whole_frames
from rigc.cache_paths import code_hash
from rigc.errors import Mark, RigcError, SpecError
from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_save_npz, atomic_write_text, commit_file
from rigc.io.bake_job import BakeJob, SpanDone, phases
from rigc.io.bake_lock import BakeLock
from rigc.io.bake_progress import BakeProgress
from rigc.io.npz_stream import Member, NpzStream
from rigc.io.npzdata import read_own_npz
from rigc.slots import is_world, mesh_stage

CHUNK_BYTES = 64 * 1024 * 1024  # float64 evaluation buffer per mesh sub-chunk
CACHE_CHUNK_BYTES = 5 * 1024 * 1024  # float32 points per sub-chunk on the compiled kernels
CACHE_CHUNK_FRAMES = 8  # their frame blocks' length (skin_fast.frames_per_block)
RIG_BYTES = 256 * 1024 * 1024  # the rig part's slots per pass
MAX_RIG_FRAMES = 1000
STREAM = "bake.npz.tmp"  # the output being filled, inside the parts folder
JOURNAL_SECONDS = 1.0  # at most this much finished work is lost when a bake is killed


def chunk_size(program: Program, fast: bool | None = None) -> int:
    """Frames per mesh sub-chunk: ~CHUNK_BYTES of float64 points; on the compiled kernels
    (`fast` True, the bake's kernel_choice) for a program whose meshes pass through more
    than one deformer (chained_deformers), ~CACHE_CHUNK_BYTES of float32 points, at least
    CACHE_CHUNK_FRAMES frames, never more than the numpy path's. Why smaller there: each
    stage (blend shapes, correctives, skin) writes a (F, V, 3) float32 array that the next
    kernel reads; a chunk of a few frames keeps that chain in the L3 cache instead of
    streaming it through memory (production rig, 49k vertices: 8 frames against 55, ~15 %
    less CPU per frame). A skin of the rest points alone has no such chain and pays the
    per-call costs of short chunks (+20 % CPU at 8 frames), so it keeps the long ones.
    Every kernel computes frame by frame, so the chunk length never shows in the values."""
    verts = max(1, sum(m.vertex_count for m in program.meshes))
    frames = max(1, min(2000, CHUNK_BYTES // (verts * 3 * 8)))
    if fast and chained_deformers(program):
        frames = min(frames, max(CACHE_CHUNK_FRAMES, CACHE_CHUNK_BYTES // (verts * 3 * 4)))
    return int(frames)


def chained_deformers(program: Program) -> bool:
    """Whether, in the mesh part, a deformer (an op reading and writing mesh points) reads
    points another deformer wrote: blend shapes or correctives before a skin."""
    _, mesh, _ = program.stages()

    def points(slots) -> bool:
        return any(mesh_stage(s) is not None for s in slots)

    deformers = [op for op in mesh if points(op.inputs) and points(op.outputs)]
    deformed = {s for op in deformers for s in op.outputs}
    return any(s in deformed for op in deformers for s in op.inputs)


def rig_chunk_size(program: Program) -> int:
    """Frames per part and per pass of the rig (Program.evaluate_chunks): as many as
    RIG_BYTES of its slots allow (a world matrix is 128 bytes a frame, a scalar 8, a small
    mesh 24 a vertex), up to MAX_RIG_FRAMES, and never fewer than a mesh sub-chunk."""
    rig, _, _ = program.stages()
    sizes = {m.name: m.vertex_count for m in program.meshes}
    per_frame = sum(_bytes_per_frame(s, sizes) for op in rig for s in op.outputs)
    frames = min(MAX_RIG_FRAMES, RIG_BYTES // max(1, per_frame))
    return int(max(chunk_size(program), frames))


def _bytes_per_frame(key: str, sizes: dict[str, int]) -> int:
    """A rig slot's bytes per frame: a world matrix 128, a mesh's points 24 a vertex, else 8."""
    staged = mesh_stage(key)
    if staged is not None:
        return 24 * sizes.get(staged[0], 0)
    return 128 if is_world(key) else 8


def parts_folder(out: Path) -> Path:
    return out.parent / (out.name + ".parts")


def settings_of(program: Program, overrides: dict[str, float] | None, kernels: bool) -> dict:
    """What a part's or an interrupted output's values depend on, besides its frames
    (JSON-ready; in each part's metadata, so an assembly can say which one differs): rigc's
    version and code (a hash of its source), the spec hash (the bytes of the spec and of
    every file the compile read, --anim included), units, fps, the --set values by the
    slot they set (so `wrist.tx` and `wrist.translateX` are one override; the last one
    given wins, as in Program.evaluate), and the evaluation path (kernel_choice: the
    compiled kernels round differently from the reference). Raises the SpecError of an
    unknown --set attribute."""
    slots = {program.resolve_override(k): float(v) for k, v in (overrides or {}).items()}
    return {"rigc": __version__, "code": code_hash(), "spec_hash": program.spec_hash,
            "units": program.units, "fps": program.fps,
            "set": [[k, v] for k, v in sorted(slots.items())], "kernels": kernel_name(kernels)}


def bake_key(program: Program, overrides: dict[str, float] | None, kernels: bool) -> str:
    """One hash of settings_of: the key parts and an interrupted output are reused by."""
    raw = json.dumps(settings_of(program, overrides, kernels), sort_keys=True)
    return hashlib.sha256(raw.encode()).hexdigest()


def part_path(folder: Path, frames: np.ndarray) -> Path:
    return folder / f"part_{frames[0]:g}_{frames[-1]:g}.npz"


@dataclass
class BakePlan:
    """What a bake still has to do. `streamed` frames are already in the output being
    filled (an interrupted bake's); `done` are valid parts for later frames; `todo`
    are the index ranges to evaluate, in chunks; `other_path` are parts that would have
    been valid but were made with the other evaluation path (recomputed: one bake, one
    path); `rebaked` are the spans of `done` parts that could not be read whole when the
    bake came to them (damaged since the plan read their stamps), evaluated again."""

    frames: np.ndarray
    kernels: bool = False  # the bake's evaluation path (kernel_choice)
    streamed: int = 0
    stream_state: dict | None = None
    done: list[tuple[int, int, Path]] = field(default_factory=list)  # (start, stop, part)
    todo: list[tuple[int, int]] = field(default_factory=list)
    other_path: list[Path] = field(default_factory=list)
    rebaked: list[tuple[int, int]] = field(default_factory=list)

    @property
    def resumed(self) -> int:
        """Frames taken from an interrupted bake's output or from parts, not evaluated."""
        return (self.streamed + sum(b - a for a, b, _ in self.done)
                - sum(b - a for a, b in self.rebaked))

    def spans(self) -> list[tuple[int, int, Path | None]]:
        """Everything after the streamed prefix, in frame order: a part or None (evaluate)."""
        return sorted(self.done + [(a, b, None) for a, b in self.todo], key=lambda s: s[0])


def plan(frames: np.ndarray, folder: Path, chunk: int, members: list[Member],
         key: str, kernels: bool, other_key: str | None = None) -> BakePlan:
    """Resume an interrupted bake's output, reuse valid parts after it; chunk the rest.
    Only what was made with `key` (bake_key), and for the output `kernels`, counts; parts
    stamped `other_key` (the same bake on the other path) are listed in other_path."""
    result = BakePlan(frames=frames, kernels=kernels)
    journal = _read_journal(folder, frames, members, key, kernels)
    if journal is not None:
        result.streamed, result.stream_state = journal["streamed"], journal["state"]
    covered = np.zeros(len(frames), dtype=bool)
    covered[:result.streamed] = True
    for path in sorted(folder.glob("part_*.npz")) if folder.is_dir() else []:
        meta = read_part_meta(path)
        if meta is not None and other_key is not None and meta.get("key") == other_key:
            result.other_path.append(path)
        if meta is None or meta.get("key") != key:
            continue
        pf = meta["frames"]
        hits = np.flatnonzero(frames == pf[0])
        if len(hits) == 0:
            continue
        a = int(hits[0])
        b = a + len(pf)
        if b <= len(frames) and np.array_equal(frames[a:b], pf) and not covered[a:b].any():
            covered[a:b] = True
            result.done.append((a, b, path))
    i = 0
    while i < len(frames):
        if covered[i]:
            i += 1
            continue
        j = i
        while j < len(frames) and not covered[j] and j - i < chunk:
            j += 1
        result.todo.append((i, j))
        i = j
    return result


def read_part_meta(path: Path) -> dict | None:
    """A part's stamp (its __meta__ record and frames), or None: a damaged or foreign file
    is simply recomputed."""
    arrays = read_own_npz(path, ["__meta__", "frames"])
    if arrays is None:
        return None
    try:
        meta = json.loads(bytes(arrays["__meta__"]).decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(meta, dict):
        return None
    meta["frames"] = arrays["frames"]
    return meta


def evaluate_float32(program: Program, frames: np.ndarray,
                     overrides: dict[str, float] | None, fast: bool | None):
    """Yield (start, stop, float32 meshes) of `frames`, in mesh sub-chunks: the bake's
    values (here, in a farm job and in every worker)."""
    for a, b, meshes in program.evaluate_chunks(frames, overrides, chunk_size(program, fast),
                                                fast=fast):
        yield a, b, {name: np.asarray(p, dtype=np.float32) for name, p in meshes.items()}


def write_part(program: Program, frames: np.ndarray, folder: Path,
               overrides: dict[str, float] | None, kernels: bool) -> Path:
    """Evaluate one chunk on the bake's evaluation path (`kernels`: True compiled, False
    reference; kernel_choice) and write it atomically as a part file (a farm job's
    output), stamped with its bake_key."""
    key = bake_key(program, overrides, kernels)
    pieces = [m for _, _, m in evaluate_float32(program, frames, overrides, kernels)]
    arrays = {name: np.concatenate([p[name] for p in pieces]) for name in pieces[0]}
    arrays["frames"] = np.asarray(frames, dtype=np.float64)
    meta = {"rigc": __version__, "spec_hash": program.spec_hash, "key": key,
            "kernels": kernel_name(kernels), "settings": settings_of(program, overrides, kernels)}
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    path = part_path(folder, frames)
    atomic_save_npz(path, arrays, durable=False)  # a cache: validated when read back
    return path


def _members(program: Program, frames: np.ndarray) -> list[Member]:
    return [Member(m.name, "<f4", (len(frames), m.vertex_count, 3)) for m in program.meshes] \
        + [Member("frames", "<f8", (len(frames),))]


def _frames_key(frames: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(frames, dtype="<f8").tobytes()).hexdigest()


def _write_journal(folder: Path, key: str, kernels: bool, frames: np.ndarray,
                   members: list[Member], streamed: int, state: dict, parts: list[Path]) -> None:
    """manifest.json: what is finished, rewritten (atomically, not fsync'ed) after each chunk."""
    data = {"rigc": __version__, "key": key, "kernels": kernels,
            "frames": {"first": float(frames[0]), "last": float(frames[-1]),
                       "count": int(len(frames)), "sha256": _frames_key(frames)},
            "members": [[m.name, m.dtype, list(m.shape)] for m in members],
            "parts": sorted(p.name for p in parts),
            "stream": {"file": STREAM, "streamed": streamed, "state": state}}
    atomic_write_text(folder / "manifest.json", json.dumps(data, indent=1) + "\n",
                      durable=False)


def _read_journal(folder: Path, frames: np.ndarray, members: list[Member], key: str,
                  kernels: bool) -> dict | None:
    """The interrupted output's progress, if it belongs to this bake (same key, kernels,
    frames and layout) and its bytes check out."""
    try:
        data = json.loads((folder / "manifest.json").read_text())
        stream = data["stream"]
        ok = (data["key"] == key and data["kernels"] == kernels
              and data["frames"]["sha256"] == _frames_key(frames)
              and data["members"] == [[m.name, m.dtype, list(m.shape)] for m in members]
              and 0 < int(stream["streamed"]) <= len(frames))
        if not ok or not _stream_intact(folder / STREAM, members, stream["state"]):
            return None
        return {"streamed": int(stream["streamed"]), "state": stream["state"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _stream_intact(path: Path, members: list[Member], state: dict) -> bool:
    """Re-read what the journal says is written and compare CRCs (cheap next to a re-bake)."""
    with NpzStream(path, members, state) as probe:
        return probe.verify()


def bake(program: Program, frames: np.ndarray, out: str | Path,
         overrides: dict[str, float] | None = None, progress: bool | None = None,
         chunk: int | None = None, executor=None, part_of: bool = False,
         durable: bool = True, fast: bool | None = None) -> BakePlan:
    """Bake `frames` to `out` (or, with part_of, write only this job's part).

    The bake's evaluation path is decided once (kernel_choice) and every part on every
    executor takes it: `fast` True/False is the caller's choice (--kernels, RIGC_FAST);
    None decides by the length of the whole bake: `frames`, or for a farm job (part_of),
    which sees only its own part, the spec's frame range, so that every job of a default
    bake agrees. `durable=False` skips the final fsync (benchmarks: it measures the disk,
    ~330 MB/s here, not rigc); the rename is atomic either way."""
    out = Path(out)
    frames = np.asarray(frames, dtype=np.float64)
    folder = parts_folder(out)
    # a farm job sees only its own part: it judges the whole bake by the spec's range
    judged = whole_frames(*program.frame_range) if part_of else frames
    kernels = kernel_choice(program, len(judged), fast)
    key = bake_key(program, overrides, kernels)  # an unknown --set fails here, before any file
    if part_of:
        with _naming(out, folder):
            try:
                write_part(program, frames, folder, overrides, kernels)
            except BaseException:  # other jobs' parts stay; an empty folder need not
                with suppress(OSError):
                    folder.rmdir()
                raise
        return BakePlan(frames=frames, kernels=kernels)
    with _naming(out, folder), BakeLock(folder, out):
        try:
            the_plan = _bake_locked(program, frames, out, folder, key, overrides, progress,
                                    chunk or rig_chunk_size(program), executor, durable,
                                    kernels)
        except KeyboardInterrupt:  # Ctrl-C: keep the folder, to resume
            raise
        except BaseException:  # a failed bake leaves nothing behind
            _remove(folder)
            raise
        _remove(folder)
    return the_plan


def _remove(folder: Path) -> None:
    """Remove the working folder (lock held): renamed aside first, atomically, so that a
    bake starting meanwhile makes a fresh folder instead of working in one being deleted."""
    aside = folder.with_name(f".{folder.name}.removing-{os.getpid()}")
    try:
        os.rename(folder, aside)
    except OSError:  # e.g. already gone
        aside = folder
    shutil.rmtree(aside, ignore_errors=True)


def _bake_locked(program: Program, frames: np.ndarray, out: Path, folder: Path, key: str,
                 overrides, progress, chunk: int, executor, durable: bool,
                 kernels: bool) -> BakePlan:
    """Plan, evaluate (or collect parts), fill the output and rename it into place;
    `kernels`: the bake's evaluation path (kernel_choice)."""
    members = _members(program, frames)
    the_plan = plan(frames, folder, chunk, members, key, kernels,
                    other_key=bake_key(program, overrides, not kernels))
    show = sys.stderr.isatty() if progress is None else progress
    remote = None
    if executor is not None and the_plan.todo:
        remote = (executor, program, BakeJob(
            spec=executor.spec, program_hash=program.spec_hash,
            stream=str((folder / STREAM).resolve()), members=tuple(members),
            frames=tuple(frames.tolist()),
            overrides=tuple(sorted((overrides or {}).items())), kernels=kernels))
    if remote is not None and hasattr(executor, "launch"):  # forks: before our threads start
        executor.launch(program, remote[2], the_plan.todo)
    parts = len(the_plan.todo) if remote is not None else 0
    with BakeProgress(show, len(frames), program.name, parts) as bar:
        bar.resume(the_plan.resumed)
        _fill(program, the_plan, folder, members, overrides, bar, durable,
              lambda *done: _write_journal(folder, key, kernels, *done), kernels, remote)
    commit_file(folder / STREAM, out, durable)
    return the_plan


@contextmanager
def _naming(out: Path, folder: Path):
    """An OSError about a file in the working folder names the output instead: the user
    asked for OUT.npz and never heard of OUT.npz.parts/bake.npz.tmp."""
    root = Path(os.path.abspath(folder))
    try:
        yield
    except OSError as exc:
        names = [Path(os.path.abspath(f)) for f in (exc.filename, exc.filename2)
                 if isinstance(f, (str, os.PathLike))]
        if exc.errno is None or not any(f == root or root in f.parents for f in names):
            raise
        raise OSError(exc.errno, exc.strerror, str(out)) from None


def _fill(program: Program, the_plan: BakePlan, folder: Path, members: list[Member],
          overrides: dict[str, float] | None, bar: BakeProgress, durable: bool, journal,
          fast: bool | None, remote=None) -> None:
    """Write every span after the streamed prefix into the output, in frame order;
    `journal(frames, members, streamed, state, parts)` records the progress; `fast`: the
    bake's kernel option; `remote`: (executor, BakeJob), whose workers evaluate the spans
    to do and write them into the output themselves.

    A writer thread does the writes, CRCs and journal (zlib and pwrite release
    the GIL) while this thread evaluates the next chunk; at most one chunk
    waits in between, so memory stays at two chunks. Spans written by workers
    are folded in (their CRCs chained, NpzStream.advance) in frame order too,
    so the journal always describes a prefix of the output.
    """
    frames, names = the_plan.frames, [m.name for m in members[:-1]]
    folder.mkdir(parents=True, exist_ok=True)
    parts = [p for _, _, p in the_plan.done]
    with NpzStream(folder / STREAM, members, the_plan.stream_state) as stream:
        if stream.written["frames"] == 0:
            stream.write("frames", frames)
        throttled = _Journal(lambda b: journal(frames, members, b, stream.state(), parts))
        with _Writer(stream, names, throttled) as writer, \
                _Remote(remote, the_plan.todo, bar) as workers:
            for a, b, part in the_plan.spans():
                # a part's meshes, or None if it cannot be read whole (CRCs checked)
                arrays = read_own_npz(part, names) if part is not None else None
                if arrays is not None:
                    writer.put(arrays, b)
                    continue
                if part is not None:  # its stamp read, its meshes not: evaluate it again
                    the_plan.rebaked.append((a, b))
                if part is None and workers is not None:
                    writer.put(workers.wait(a), b)
                    continue
                for start, stop, arrays in evaluate_float32(program, frames[a:b], overrides,
                                                            fast):
                    writer.put(arrays, a + stop)
                    if part is None:
                        bar.advance(stop - start)
        stream.finish(durable)


class _Remote:
    """The spans an executor's workers evaluate: started on entry (every task submitted
    at once), their SpanDone collected as they finish, in any order; `wait(start)` gives
    the one starting at `start`. Progress counts from the workers advance the bar. Leaving
    closes the executor (its processes or Dask client), also on an error."""

    def __init__(self, remote, todo: list[tuple[int, int]], bar: BakeProgress):
        self.remote, self.todo, self.bar = remote, todo, bar
        self.finished: dict[int, SpanDone] = {}
        self.events = None
        self.counts = False  # whether progress arrives within spans (else per finished span)

    def __enter__(self) -> _Remote | None:
        if self.remote is None:
            return None
        executor, program, job = self.remote
        self.events = executor(job, phases(program, self.todo))
        return self

    def wait(self, start: int) -> SpanDone:
        while start not in self.finished:
            event = next(self.events, None)
            if event is None:
                raise RigcError(f"the bake's workers never returned frame index {start}")
            if isinstance(event, SpanDone):
                self.finished[event.start] = event
                self.bar.part_done(event.stop - event.start, counted=self.counts)
            else:
                self.counts = True  # this executor reports progress within spans
                self.bar.advance(event)
        return self.finished.pop(start)

    def __exit__(self, *exc) -> None:
        if self.events is not None:
            self.events.close()
class _Journal:
    """Rewrite the journal after the first chunk, then at most every JOURNAL_SECONDS:
    renames are not free (each commits the file system's journal)."""

    def __init__(self, write):
        self.write, self.last = write, None

    def __call__(self, streamed: int) -> None:
        now = time.monotonic()
        if self.last is None or now - self.last >= JOURNAL_SECONDS:
            self.write(streamed)
            self.last = now


class _Writer:
    """One background thread writing chunks into the stream, in order.

    Ctrl-C (KeyboardInterrupt in the evaluating thread) may land inside the queue's
    locking and lose a wake-up, so neither side waits on the queue without a timeout,
    and leaving always waits for the writer: the stream's descriptor must not close
    (and its number be reused) while a chunk is being written to it.
    """

    POLL = 0.1  # seconds

    def __init__(self, stream: NpzStream, names: list[str], journal: _Journal):
        self.stream, self.names, self.journal = stream, names, journal
        self.queue: queue.Queue = queue.Queue(maxsize=1)
        self.error: BaseException | None = None
        self.closing = False  # the evaluating thread left: write what is queued, then stop
        self.thread = threading.Thread(target=self._loop, name="rigc-bake-writer", daemon=True)

    def _loop(self) -> None:
        while True:
            try:
                item = self.queue.get(timeout=self.POLL)
            except queue.Empty:
                if self.closing:
                    return
                continue
            if item is None:
                return
            if self.error is None:
                try:
                    arrays, streamed = item
                    if isinstance(arrays, SpanDone):  # a worker wrote it: chain its CRCs
                        for name, nbytes, crc in arrays.crcs:
                            self.stream.advance(name, nbytes, crc)
                    else:
                        for name in self.names:
                            self.stream.write(name, arrays[name])
                    self.journal(streamed)
                except BaseException as exc:  # handed to the evaluating thread
                    self.error = exc

    def put(self, arrays: dict[str, np.ndarray] | SpanDone, streamed: int) -> None:
        self._raise()
        self.queue.put((arrays, streamed))

    def _raise(self) -> None:
        if self.error is not None:
            raise self.error

    def __enter__(self) -> _Writer:
        self.thread.start()
        return self

    def __exit__(self, kind, *_) -> None:
        interrupted = None
        try:
            if kind is None:
                self.queue.put(None)  # after every chunk: the writer finishes them all
        except KeyboardInterrupt as exc:
            interrupted = exc
        self.closing = True
        while self.thread.is_alive():
            try:
                self.thread.join(timeout=self.POLL)
            except KeyboardInterrupt as exc:  # a second Ctrl-C: still wait for the writer
                interrupted = exc
        if interrupted is not None:
            raise interrupted
        if kind is None:
            self._raise()


def kernel_choice(program: Program, frames: int, fast: bool | None = None) -> bool:
    """The evaluation path of a whole bake of `frames` frames, decided once by whoever
    plans it and passed to every part: True for the compiled kernels (rigc.kernels.
    skin_fast and friends), False for the numpy path. Never "let each call choose by its
    size" (None): the two round differently (~1e-6 m), so a chunk's length would show in
    the bytes. The caller's `fast` (--kernels, RIGC_FAST through the CLI) wins; else the
    cost model (rigc.io.kernel_cost) takes the compiled kernels when they are faster end
    to end, numba's start-up included. The tests-only RIGC_BAKE_COMPILED_WORK (vertex-
    frames) moves linear skinning's break-even there. Without numba it is always the
    numpy path. It is also in bake_key and the journal: a bake reuses only parts and
    output made on its own path."""
    from rigc.io import kernel_cost
    from rigc.kernels import skin_fast

    if not skin_fast.numba_available():
        return False
    if fast is not None:
        return bool(fast)
    tests_only = os.environ.get("RIGC_BAKE_COMPILED_WORK")
    startup = None if not tests_only else kernel_cost.linear_break_even(int(tests_only))
    return kernel_cost.compiled_is_faster(program, frames, startup)


def requested_kernels(name: str) -> bool:
    """`--kernels compiled|reference` as kernel_choice's `fast`; compiled needs numba."""
    from rigc.kernels import skin_fast

    if name == "compiled" and not skin_fast.numba_available():
        raise SpecError("--kernels compiled needs numba (a rigc dependency): pip install numba",
                        Mark("--kernels"))
    return name == "compiled"


def bake_summary(frames: int, resumed: int, seconds: float) -> str:
    """The line a bake ends with on stderr: frames, seconds, and the rate of the frames
    this run computed (resumed ones are not counted in it)."""
    computed = frames - resumed
    rate = computed / seconds if seconds > 0 else 0.0
    note = f", {resumed} resumed" if resumed else ""
    return f"baked {frames} frames in {seconds:.1f} s ({rate:,.0f} frames/s{note})"


def kernel_name(kernels: bool) -> str:
    """The evaluation path as `--kernels` spells it."""
    return "compiled" if kernels else "reference"
