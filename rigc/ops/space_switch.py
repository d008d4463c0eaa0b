"""The space switch's weights op (spec and semantics: rigc.nodes.space_switch)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigc.evaluate.ops import Op


def space_weights(value: np.ndarray, count: int) -> np.ndarray:
    """(F, count) weights of the spaces for the enum value (F,): the value clipped to
    [0, count - 1], weight max(0, 1 - |value - i|) for space i. A whole value picks one
    space; a fractional one splits between the two neighbours, linearly."""
    v = np.clip(np.asarray(value, dtype=np.float64), 0.0, count - 1.0)
    return np.maximum(0.0, 1.0 - np.abs(v[..., None] - np.arange(count)))


@dataclass
class SpaceWeightsOp(Op):
    """inputs: the node's enum attribute; outputs: the switch's weight attributes w0..,
    one per space, read by the parent constraint op that places the switch's group.
    `node`, `spaces` (names, "world" for the scene origin) and `group` say what it switches,
    for `rigc match --space`."""

    OPCODE = "spaceSwitchWeights"
    node: str = ""
    group: str = ""
    spaces: list = field(default_factory=list)

    def run(self, env, ctx) -> None:
        weights = space_weights(env[self.inputs[0]], len(self.outputs))
        for i, slot in enumerate(self.outputs):
            env[slot] = np.ascontiguousarray(weights[..., i])
