"""Warnings for IK handles out of reach: once per handle, with frames and shortfall.

An IK op that can tell how far its handle lies beyond its chain's full length
says so with a method `reach_shortfall(env) -> (F,)` (rigc.ops.ik; a fused batch of them
lists its members with `member_ops()`). This
module evaluates just those ops' inputs over the frames a command uses and
turns each handle's out-of-reach frames into one located warning: the frame
ranges and the largest shortfall, in spec units. Build checks the spec's
frame range; pose its frame; bake its frames.
"""

from __future__ import annotations

import numpy as np

from rigc.evaluate.ops import unfused
from rigc.evaluate.program import Program

REACH_TOL = 1e-9  # spec units: a straight chain exactly at full length is within reach
MAX_RANGES = 4  # frame ranges listed per handle before "..."
CHUNK_FRAMES = 10_000  # frames per evaluation of the handles' inputs


def reach_warnings(program: Program, frames, overrides: dict[str, float] | None = None,
                   fast: bool | None = None) -> list[str]:
    """`file:line:col: warning: ...` lines, one per handle out of reach at any of `frames`.
    `fast`: the evaluation's kernel path (EvalContext.fast); a bake passes its own, so a
    simulation upstream of a handle runs once, on the bake's path, and the bake reuses it
    from the simulation cache (whose key holds the path) instead of simulating again."""
    ops = [op for op in unfused(program.ops) if hasattr(op, "reach_shortfall")]
    if not ops:
        return []
    frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
    slots = {program.resolve_override(k): float(v) for k, v in (overrides or {}).items()}
    inputs = sorted({s for op in ops for s in op.inputs})
    shortfalls: list[list[np.ndarray]] = [[] for _ in ops]
    for a in range(0, len(frames), CHUNK_FRAMES):  # a long bake's frames, in bounded memory
        part = frames[a:a + CHUNK_FRAMES]
        env = program.evaluate_slots(part, inputs, slots, fast=fast)
        for k, op in enumerate(ops):
            shortfalls[k].append(np.broadcast_to(op.reach_shortfall(env), part.shape))
    out = []
    for op, parts in zip(ops, shortfalls):
        short = np.concatenate(parts)
        hit = short > REACH_TOL
        if not hit.any():
            continue
        file, line, col = op.origin
        out.append(f"{file}:{line}:{col}: warning: {op.label}: the handle is out of reach at "
                   f"{_ranges(frames, hit)}, falling short by up to {float(short.max()):.3g} "
                   f"{program.units}")
    return out


def _ranges(frames: np.ndarray, hit: np.ndarray) -> str:
    """'frames 7-11, 20' for the runs of consecutive `frames` where `hit`."""
    idx = np.flatnonzero(hit)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    stops = np.concatenate([idx[breaks], [idx[-1]]])
    runs = [f"{frames[a]:g}" if a == b else f"{frames[a]:g}-{frames[b]:g}"
            for a, b in zip(starts, stops)]
    shown = ", ".join(runs[:MAX_RANGES]) + (f", ... ({len(runs)} ranges)"
                                            if len(runs) > MAX_RANGES else "")
    return ("frame " if len(idx) == 1 else "frames ") + shown
