"""Order ops so every slot is written before it is read; name cycles by path."""

from __future__ import annotations

import heapq

from rigc.errors import Mark, SpecError
from rigc.evaluate.ops import Op


def schedule(ops: list[Op]) -> list[Op]:
    """Topological order, stable: among ready ops, the one emitted first runs first."""
    producer: dict[str, int] = {}
    for i, op in enumerate(ops):
        for slot in op.outputs:
            if slot in producer:
                other = ops[producer[slot]]
                raise SpecError(f"'{slot.split('@')[0]}' is written by both {other.label} "
                                f"(line {other.origin[1]}) and {op.label}", _mark(op))
            producer[slot] = i
    deps: list[set[int]] = []
    in_order = True  # every op reads only what earlier ops wrote (usual): the heap below
    # would give the emitted order back, so skip it
    for i, op in enumerate(ops):
        try:
            d = {producer[slot] for slot in op.inputs}
        except KeyError:
            slot = next(s for s in op.inputs if s not in producer)
            raise SpecError(f"{op.label} reads '{slot}', which nothing computes",
                            _mark(op)) from None
        if in_order and d and max(d) >= i:
            in_order = False
        deps.append(d)
    if in_order:
        return list(ops)
    users: list[list[int]] = [[] for _ in ops]
    for i, d in enumerate(deps):
        for j in d:
            users[j].append(i)
    waiting = [len(d) for d in deps]
    ready = [i for i, n in enumerate(waiting) if n == 0]
    heapq.heapify(ready)
    order: list[int] = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        for u in users[i]:
            waiting[u] -= 1
            if waiting[u] == 0:
                heapq.heappush(ready, u)
    if len(order) != len(ops):
        raise _cycle_error(ops, deps, producer, {i for i, n in enumerate(waiting) if n > 0})
    return [ops[i] for i in order]


def _mark(op: Op) -> Mark:
    return Mark(*op.origin)


def _cycle_error(ops, deps, producer, stuck: set[int]) -> SpecError:
    """Find one cycle among the stuck ops and describe it edge by edge."""
    start = min(stuck)
    seen: dict[int, int] = {}
    path: list[int] = []
    i = start
    while i not in seen:
        seen[i] = len(path)
        path.append(i)
        i = min(j for j in deps[i] if j in stuck)
    cycle = path[seen[i]:] + [i]
    # cycle[k] depends on cycle[k+1]: present it in data-flow order
    flow = list(reversed(cycle))
    steps = []
    for a, b in zip(flow, flow[1:]):
        slot = next(s for s in ops[b].inputs if producer.get(s) == a)
        steps.append((ops[a], slot, ops[b]))
    text = " -> ".join([steps[0][0].label] + [f"{s} -> {b.label}" for _, s, b in steps])
    more = tuple((f"  {b.label} reads '{s}' (written by {a.label})", _mark(b)) for a, s, b in steps)
    return SpecError(f"dependency cycle: {text}", _mark(steps[0][0]), more=more)
