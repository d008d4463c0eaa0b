"""The compiled strand solver advances strands in lock-step blocks (strands_jit.LOCKSTEP):
strands are independent, so a strand's numbers must be the same bits whichever strands it
is solved with: alone, in any subset, across block and thread boundaries (given the
same substeps: the stability bound takes the shortest segment of all the strands)."""

from __future__ import annotations

import numpy as np
import pytest

from rigc.kernels import strands, strands_fast

pytestmark = pytest.mark.skipif(not strands_fast.numba_available(),
                                reason="numba (rigc[fast]) not installed")


def solve(rest, spheres, caps, rows, lengths):
    """Positions (C, S, N, 3) of the compiled solver over two chunks, base locked."""
    inv = np.ones(rest.shape[2])
    inv[0] = 0.0
    k = strands.StrandKernel(lengths, inv, np.array([4.0]), np.array([2.5]))
    k.fast = True
    state = k.initial(rest[0], spheres[0], caps[0])
    a, state = k.advance(state, rest[:13], rows[:13], spheres[:13], caps[:13], 24.0)
    b, state = k.advance(state, rest[13:], rows[13:], spheres[13:], caps[13:], 24.0)
    return np.concatenate([a, b])


def test_a_strand_gives_the_same_bits_alone_and_in_any_block():
    rng = np.random.default_rng(5)
    s, n, c = 37, 9, 30  # 37 strands: blocks of 16 and a remainder, on two threads
    rest0 = np.zeros((s, n, 3))
    rest0[:, :, 0] = np.arange(n) * 2.0  # one segment length: one stability bound
    rest0[:, :, 1] = np.arange(n) * rng.uniform(-0.3, 0.3, (s, 1))  # own shapes
    rest0[:, :, 2] = np.arange(s)[:, None] * 0.3
    rest = np.broadcast_to(rest0, (c, s, n, 3)).copy()
    rest[..., 1] += 5 * np.sin(np.linspace(0, 1.5, c)[:, None, None]
                               + rng.uniform(0, 3, (1, s, 1)))
    spheres = np.zeros((c, 1, 3))
    spheres[:, 0] = [6, -4, 5]
    caps = np.zeros((c, 1, 2, 3))
    caps[:, 0, 0], caps[:, 0, 1] = [10, -6, -5], [10, -6, 20]
    rows = np.tile([0, -980, 0, 30, 0.1, 1, 0.2, 4, 3], (c, 1)).astype(float)
    lengths = np.linalg.norm(np.diff(rest0, axis=1), axis=-1)
    every = solve(rest, spheres, caps, rows, lengths)
    assert np.abs(every - rest).max() > 1.0  # they moved (and hit the colliders' region)
    for pick in ([0], [15], [16], [36], list(range(3, 20)), [36, 2, 17]):
        alone = solve(rest[:, pick], spheres, caps, rows, lengths[pick])
        np.testing.assert_array_equal(alone, every[:, pick])
