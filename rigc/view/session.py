"""One viewed spec: its last good program, the compile error if the file is broken now,
and a bounded cache of frame blocks.

The server (rigc.view.server) owns one Session; everything the page asks about goes
through it. A request's `--set` values and frames are checked here, as numbers against
the program's known channels (Program.resolve_overrides), never evaluated as text.
Frame blocks are cached per (compile version, --set values, frame): scrubbing back over
frames already seen costs a dictionary lookup. Evaluation is serialised by a lock (the
server answers requests on worker threads; simulation ops keep state between frames).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

from rigc.errors import Mark, RigcError, SpecError
from rigc.view import scene as scenes

CACHE_BYTES = 256 * 2**20  # frame blocks kept per session
MAX_REQUEST_FRAMES = 2000  # frames one request may ask for


class FrameCache:
    """A least-recently-used map (version, sets key, frame) -> (stride,) float32 block,
    bounded by total bytes."""

    def __init__(self, limit: int = CACHE_BYTES):
        self.limit = limit
        self.size = 0
        self.blocks: OrderedDict[tuple, np.ndarray] = OrderedDict()

    def get(self, key: tuple) -> np.ndarray | None:
        block = self.blocks.get(key)
        if block is not None:
            self.blocks.move_to_end(key)
        return block

    def put(self, key: tuple, block: np.ndarray) -> None:
        if key in self.blocks:
            return
        self.blocks[key] = block
        self.size += block.nbytes
        while self.size > self.limit and len(self.blocks) > 1:
            _, old = self.blocks.popitem(last=False)
            self.size -= old.nbytes


class Session:
    """The spec being viewed. `reload()` recompiles it; until a compile succeeds again the
    last good program stays (its scene and frames), and `error` holds rigc's located
    message for the broken file."""

    def __init__(self, spec: str | Path, base_sets: dict[str, float] | None = None):
        self.spec = Path(spec)
        self.base_sets = dict(base_sets or {})
        self.version = 0
        self.program = None
        self.plan: scenes.Plan | None = None
        self.scene: dict | None = None
        self.error: str | None = None
        self.cache = FrameCache()
        self.lock = threading.Lock()
        self.last_frame: float | None = None  # the first frame of the last request
        self.reload(strict=True)

    # -- compiling ---------------------------------------------------------------
    def reload(self, strict: bool = False) -> bool:
        """Recompile the spec. Returns whether the program changed; a spec error is raised
        when `strict` (start-up: `rigc view` of a broken spec is exit 2), else kept in
        `error` with the last good program left in place."""
        from rigc.compile.compiler import program_from_path as load

        try:
            program = load(self.spec)
            program.resolve_overrides(self.base_sets)  # --set given on the command line
            plan = scenes.plan(program)
            scene = scenes.scene(program, plan, self.version + 1)
            # the frame on screen (the last one asked for), evaluated with the compile: the
            # page's first request after a reload is then a cache hit
            shown = program.frame_range[0] if self.last_frame is None else self.last_frame
            first = scenes.frame_blocks(program, plan, [shown], self.base_sets)
            scene["size"] = scenes.rig_size(first[0], plan)
        except RigcError as exc:
            if strict:
                raise
            self.error = exc.format()
            return False
        with self.lock:
            self.program, self.plan, self.scene = program, plan, scene
            self.version += 1
            self.error = None
            self.scene["baseSets"] = self.base_sets
            self.cache.put((self.version, tuple(sorted(self.base_sets.items())), float(shown)),
                           first[0])
        return True

    def watched(self) -> set[Path]:
        """Every file the last good compile read (Program.sources), and the spec itself."""
        files = {self.spec.resolve()}
        if self.program is not None:
            files |= {Path(s).resolve() for s in self.program.sources}
        return files

    # -- requests ----------------------------------------------------------------
    def checked_request(self, sets, frames) -> tuple[dict[str, float], np.ndarray]:
        """A page's `sets` ({"node.attr": number}) and `frames` (a list of numbers) as
        overrides and a frame array; anything else is a SpecError naming what is wrong."""
        if not isinstance(sets, dict) or not all(isinstance(k, str) for k in sets):
            raise SpecError("sets must map node.attribute to a number", Mark("request"))
        if not isinstance(frames, list) or not 0 < len(frames) <= MAX_REQUEST_FRAMES:
            raise SpecError(f"frames must be a list of 1 to {MAX_REQUEST_FRAMES} numbers",
                            Mark("request"))
        values = {}
        for address, value in {**self.base_sets, **sets}.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise SpecError(f"{address}: value must be a finite number", Mark("request"))
            values[address] = float(value)
        if any(isinstance(f, bool) or not isinstance(f, (int, float)) for f in frames):
            raise SpecError("frames must be numbers", Mark("request"))
        program = self.program
        program.resolve_overrides(values)  # unknown, driven or out-of-range: SpecError
        frames = np.asarray(frames, dtype=np.float64)
        program.check_frames(frames, Mark("request"))
        return values, frames

    def frames(self, sets, frames) -> tuple[int, np.ndarray]:
        """(version, (F, stride) float32 blocks) for the page's request: cached blocks are
        reused, the missing frames evaluated in one batch."""
        with self.lock:
            values, frames = self.checked_request(sets, frames)
            self.last_frame = float(frames[0])
            key = (self.version, tuple(sorted(values.items())))
            blocks = [self.cache.get((*key, float(f))) for f in frames]
            missing = sorted({float(f) for f, b in zip(frames, blocks) if b is None})
            if missing:
                new = scenes.frame_blocks(self.program, self.plan, np.asarray(missing), values)
                fresh = dict(zip(missing, new))
                for f, block in fresh.items():
                    self.cache.put((*key, f), block)
                blocks = [fresh[float(f)] if b is None else b for f, b in zip(frames, blocks)]
            return self.version, np.stack(blocks)
