"""Batch independent ops of the same kind: one op per topological level.

Why: a rig has hundreds of transforms; run one by one, each costs ~50 µs
of Python and small-array overhead per chunk, more than its arithmetic. An
op class that can run many instances at once has a `fuse(ops)` static method
returning one op; here every op gets a level (1 + the deepest level of the
ops it reads from), fusable ops of the same class and level become one, and
the program is ordered by level — a valid topological order, since every op
reads only from lower levels.
"""

from __future__ import annotations

from rigc.evaluate.ops import Op


def fuse(ops: list[Op], minimum: int = 2) -> list[Op]:
    """`ops` (already scheduled) with same-level fusable ops batched (≥ `minimum` each)."""
    if not any(hasattr(op, "fuse") for op in ops):
        return ops
    level_of: dict[str, int] = {}
    levels: list[int] = []
    for op in ops:
        level = 1 + max((level_of[s] for s in op.inputs if s in level_of), default=-1)
        levels.append(level)
        for slot in op.outputs:
            level_of[slot] = level
    groups: dict[tuple, list[Op]] = {}
    for op, level in zip(ops, levels):
        if hasattr(op, "fuse"):
            groups.setdefault((level, type(op)), []).append(op)
    out: list[tuple[int, int, Op]] = []
    for position, (op, level) in enumerate(zip(ops, levels)):
        group = groups.get((level, type(op)))
        if group is None or len(group) < minimum:
            out.append((level, position, op))
        elif group[0] is op:
            out.append((level, position, type(op).fuse(group)))
    return [op for _, _, op in sorted(out, key=lambda item: item[:2])]
