"""Compiled world matrices of a transform batch (rigc.ops.transforms.TransformBatchOp).

The reference is rigc.kernels.xform (local_matrix, then compose with the parent): numpy
builds each member's Euler rotation as stacked (F, 3, 3) products of axis matrices and
allocates a few (F, 4, 4) temporaries per member, so 100 legs over 10,000 frames spend
seconds in allocation and tiny matmuls. Here one pass per member and frame, in
registers:

    local = T · IS · JO · R(rotateOrder) · RA · S,   world = parentWorld · local

R is built by turning the identity about the order's first, middle and last axis (the
closed form of R_last · R_middle · R_first, no matrix products); a member's joint orient
and rotate axis are built once when they are constant over frames (skipped when zero);
IS divides the rows by the parent's scale (segment scale compensation).

Inputs (all float64 / int64; column vectors, angles in degrees as spec channels):

* values (V,): every scalar channel input of the batch, concatenated; input k's value at
  frame f is values[start[k] + step[k] · f] (step 0: a constant, one value);
* channels (N, 18): per member the input index of translate (0-2), rotate (3-5), scale
  (6-8), rotateAxis (9-11), jointOrient (12-14), the parent's scale (15-17); -1 for
  absent joint orient (zero) and parent scale (no compensation);
* axes (N, 3): the rotate order's (first, middle, last applied) axis, 0 = x;
* parent (N,): the member's row in `parents`, or -1 (a root);
* parents (P, b - a, 4, 4): the parents' world matrices of frames [a, b), or (P, 1, 4, 4)
  for parents constant over frames.

Output: out (N, F, 4, 4), frames [a, b) written. Every member-frame is computed by the
same instructions whatever the block (no fastmath, no reductions across frames), so a
chunk's length never shows in the bits (issue 23). The difference to the reference is
a few float64 roundings (tests/test_xform_jit.py: ≤ 1e-12 relative).
"""

from __future__ import annotations

import numpy as np

from rigc.kernels.numba_start import njit  # cached kernels load without numba's registries


_RAD = np.pi / 180.0  # as np.radians
IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _mix(p, q, c, s):
    """The rows (c·p - s·q, s·p + c·q) of a turn mixing rows p and q (3-tuples)."""
    return ((c * p[0] - s * q[0], c * p[1] - s * q[1], c * p[2] - s * q[2]),
            (s * p[0] + c * q[0], s * p[1] + c * q[1], s * p[2] + c * q[2]))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _turn(m, axis, angle):
    """R_axis(angle) · m (right hand; m a row-major 9-tuple): rows axis+1 and axis+2
    (mod 3) mix."""
    c, s = np.cos(angle), np.sin(angle)
    r0, r1, r2 = (m[0], m[1], m[2]), (m[3], m[4], m[5]), (m[6], m[7], m[8])
    if axis == 0:
        r1, r2 = _mix(r1, r2, c, s)
    elif axis == 1:
        r2, r0 = _mix(r2, r0, c, s)
    else:
        r0, r1 = _mix(r0, r1, c, s)
    return (r0[0], r0[1], r0[2], r1[0], r1[1], r1[2], r2[0], r2[1], r2[2])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def euler(x, y, z, first, middle, last):
    """R_last · R_middle · R_first of the channel angles (x, y, z) in degrees, as a
    row-major 9-tuple (kept in registers: no scratch arrays the compiler must assume
    aliased with the output)."""
    m = IDENTITY
    angles = (x, y, z)
    for axis in (first, middle, last):
        if angles[axis] != 0.0:  # a zero angle turns nothing: no sin, cos
            m = _turn(m, axis, angles[axis] * _RAD)
    return m


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def matmul3(a, b):
    """a · b of row-major 9-tuples."""
    return (a[0] * b[0] + a[1] * b[3] + a[2] * b[6], a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
            a[0] * b[2] + a[1] * b[5] + a[2] * b[8], a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
            a[3] * b[1] + a[4] * b[4] + a[5] * b[7], a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
            a[6] * b[0] + a[7] * b[3] + a[8] * b[6], a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
            a[6] * b[2] + a[7] * b[5] + a[8] * b[8])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _read3(values, start, step, channels, n, first, f):
    """The member's three inputs channels[n, first:first + 3] at frame f."""
    k0, k1, k2 = channels[n, first], channels[n, first + 1], channels[n, first + 2]
    return (values[start[k0] + step[k0] * f], values[start[k1] + step[k1] * f],
            values[start[k2] + step[k2] * f])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _varies(step, channels, n, first):
    """Whether any of the member's inputs channels[n, first:first + 3] varies over frames."""
    for c in range(3):
        if step[channels[n, first + c]] != 0:
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _xyz(values, start, step, channels, n, first, f):
    """The xyz rotation (9-tuple) of the member's angle inputs at `first`, frame f."""
    x, y, z = _read3(values, start, step, channels, n, first, f)
    return euler(x, y, z, 0, 1, 2)


@njit(cache=True, nogil=True, error_model="numpy")
def world_matrices(values, start, step, channels, axes, parent, parents, a, b, out):
    """World matrices of frames [a, b) of every member into out (N, F, 4, 4); see the
    module docstring for the inputs. What is constant over frames (a member's rotation,
    its scaled 3x3) is computed at the block's first frame and reused."""
    for n in range(channels.shape[0]):
        has_jo, has_ips = channels[n, 12] >= 0, channels[n, 15] >= 0
        jo_varies = has_jo and _varies(step, channels, n, 12)
        ra_varies = _varies(step, channels, n, 9)
        jo = _xyz(values, start, step, channels, n, 12, 0) if has_jo else IDENTITY
        ra = _xyz(values, start, step, channels, n, 9, 0)
        has_jo = jo_varies or (has_jo and jo != IDENTITY)  # exactly: all angles zero
        has_ra = ra_varies or ra != IDENTITY
        rot_varies = jo_varies or ra_varies or _varies(step, channels, n, 3)
        lin_varies = rot_varies or _varies(step, channels, n, 6) or (
            has_ips and _varies(step, channels, n, 15))
        i, j, k = axes[n, 0], axes[n, 1], axes[n, 2]
        row = parent[n]
        rot, lin, ips = IDENTITY, IDENTITY, (1.0, 1.0, 1.0)
        for f in range(a, b):
            if f == a or lin_varies:
                if f == a or rot_varies:
                    x, y, z = _read3(values, start, step, channels, n, 3, f)
                    rot = euler(x, y, z, i, j, k)
                    if has_ra:
                        if ra_varies:
                            ra = _xyz(values, start, step, channels, n, 9, f)
                        rot = matmul3(rot, ra)
                    if has_jo:
                        if jo_varies:
                            jo = _xyz(values, start, step, channels, n, 12, f)
                        rot = matmul3(jo, rot)
                sx, sy, sz = _read3(values, start, step, channels, n, 6, f)
                if has_ips:
                    ips = _read3(values, start, step, channels, n, 15, f)
                lin = (rot[0] * sx / ips[0], rot[1] * sy / ips[0], rot[2] * sz / ips[0],
                       rot[3] * sx / ips[1], rot[4] * sy / ips[1], rot[5] * sz / ips[1],
                       rot[6] * sx / ips[2], rot[7] * sy / ips[2], rot[8] * sz / ips[2])
            t = _read3(values, start, step, channels, n, 0, f)
            world = out[n, f]
            if row < 0:
                for r in range(3):
                    world[r, 0], world[r, 1], world[r, 2] = lin[3 * r], lin[3 * r + 1], \
                        lin[3 * r + 2]
                    world[r, 3] = t[r]
                world[3, 0], world[3, 1], world[3, 2], world[3, 3] = 0.0, 0.0, 0.0, 1.0
                continue
            p = parents[row, f - a if parents.shape[1] > 1 else 0]
            for r in range(4):
                p0, p1, p2, p3 = p[r, 0], p[r, 1], p[r, 2], p[r, 3]
                for c in range(3):  # · local: rows (lin | t), (0 0 0 1)
                    world[r, c] = p0 * lin[c] + p1 * lin[3 + c] + p2 * lin[6 + c] + p3 * 0.0
                world[r, 3] = p0 * t[0] + p1 * t[1] + p2 * t[2] + p3 * 1.0
