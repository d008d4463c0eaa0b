"""Random blend-shape tables for the tests: shapes stored CSR-like (rigc.ops.blend_shape)."""

import numpy as np


def random_shapes(rng, vertices: int, count: int, most: int | None = None):
    """(index, delta, ptr) of `count` shapes, each over a random sorted set of up to `most`
    vertices (default a third of them), deltas N(0, 2)."""
    most = most or vertices // 3
    index, delta, ptr = [], [], [0]
    for _ in range(count):
        touched = np.sort(rng.choice(vertices, size=int(rng.integers(1, most)), replace=False))
        index.append(touched)
        delta.append(rng.normal(0.0, 2.0, (len(touched), 3)))
        ptr.append(ptr[-1] + len(touched))
    return np.concatenate(index), np.concatenate(delta), np.array(ptr)
