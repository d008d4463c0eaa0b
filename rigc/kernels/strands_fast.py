"""The dynamic-curves solver compiled with numba; rigc.kernels.strands is the reference.

Why: the reference is vectorised over strands but loops along each strand (the
Thomas solve, the bending colours) in Python, hundreds of small numpy calls per
substep: ~5 frames/s for 1,000 strands of 16 points. Here one compiled call runs
a whole chunk of frames, threads taking blocks of strands, each block through
all the chunk's frames 16 strands at a time in lock-step (strands are independent,
so neither this order, the lock-step nor the threads change a bit of the result:
tests/test_strands_lockstep.py),
with the reference's arithmetic in nearly the same order (a reciprocal
multiplied where the reference divides, passes fused). The two agree to round-off (not
bit-for-bit: numpy's reductions may associate differently);
tests/test_dynamic_curves.py asserts 1e-9 of the strand's size.

When: numba is optional (`rigc[fast]`). A simulation must give the same bits
whichever command asks for a frame (`pose` of one frame, a bake, a farm worker),
so the choice never depends on the call's size, nor on RIGC_FAST (which chooses the
skinning kernels, read once by the CLI): the compiled kernel is used whenever numba can be
imported. (A disk cache written with
one path and read on a machine with the other holds results that differ from a
fresh simulation there by round-off.)
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.skin_fast import numba_available


def wanted() -> bool:
    """Use the compiled solver: numba importable (a process-independent choice, so a pose
    and a bake of the same frame agree)."""
    return numba_available()


def _plain(a, dtype=np.float64) -> np.ndarray:
    """A C-contiguous, writable array: numba compiles (and caches) one version per
    array type, and a read-only array (np.load, broadcast_to) is another type."""
    return np.require(a, dtype, ["C", "W"])


def advance(x, v, r_prev, s_prev, c_prev, rest, per_frame, spheres, sphere_r, capsules,
            capsule_r, w, lengths, started) -> np.ndarray:
    """Advance in place (x, v, r_prev (S, N, 3), s_prev (Ks, 3), c_prev (Kc, 2, 3): the
    state) over the chunk's frames; per_frame: the reference's per-frame constants
    (strands.StrandKernel.per_frame). Returns positions (C, S, N, 3) float64."""
    out = np.empty(rest.shape)
    if len(rest) == 0:
        return out
    g, stiffness, a_h, keep_rel, keep_abs, substeps, iterations, h = (
        _plain(a, np.int64 if k in (5, 6) else np.float64) for k, a in enumerate(per_frame))
    s_all = np.concatenate([s_prev[None], np.asarray(spheres, dtype=np.float64)])
    c_all = np.concatenate([c_prev[None], np.asarray(capsules, dtype=np.float64)])
    from rigc.kernels.strands_jit import advance as compiled

    compiled(x, v, r_prev, s_all, c_all, _plain(rest), g, stiffness, a_h, keep_rel, keep_abs,
             substeps, iterations, h, _plain(sphere_r), _plain(capsule_r), _plain(w),
             _plain(lengths), bool(started), out)
    s_prev[:], c_prev[:] = s_all[-1], c_all[-1]
    return out
