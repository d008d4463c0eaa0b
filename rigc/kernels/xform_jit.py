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
from numba import njit

_RAD = np.pi / 180.0  # as np.radians


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _turn(m, axis, angle):
    """m = R_axis(angle) · m in place (right hand): rows axis+1 and axis+2 (mod 3) mix."""
    c, s = np.cos(angle), np.sin(angle)
    p, q = (axis + 1) % 3, (axis + 2) % 3
    for col in range(3):
        mp, mq = m[p, col], m[q, col]
        m[p, col] = c * mp - s * mq
        m[q, col] = s * mp + c * mq


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def euler_into(m, angles_deg, first, middle, last):
    """m (3, 3) = R_last · R_middle · R_first of angles_deg (3,) (rx, ry, rz) in degrees."""
    for r in range(3):
        for c in range(3):
            m[r, c] = 1.0 if r == c else 0.0
    for axis in (first, middle, last):
        if angles_deg[axis] != 0.0:  # a zero angle turns nothing: no sin, cos
            _turn(m, axis, angles_deg[axis] * _RAD)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def matmul3_into(out, a, b):
    """out (3, 3) = a · b (out distinct from a and b)."""
    for r in range(3):
        for c in range(3):
            out[r, c] = a[r, 0] * b[0, c] + a[r, 1] * b[1, c] + a[r, 2] * b[2, c]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _read3(dst, values, start, step, channels, n, first, f):
    """dst (3,) = the member's three inputs channels[n, first:first + 3] at frame f."""
    for c in range(3):
        k = channels[n, first + c]
        dst[c] = values[start[k] + step[k] * f]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _varies(step, channels, n, first):
    """Whether any of the member's inputs channels[n, first:first + 3] varies over frames."""
    for c in range(3):
        if step[channels[n, first + c]] != 0:
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _constant_rotation(m, values, start, step, channels, n, first, angles):
    """m = the xyz rotation of the member's (constant) inputs at `first`; whether nonzero."""
    _read3(angles, values, start, step, channels, n, first, 0)
    euler_into(m, angles, 0, 1, 2)
    return angles[0] != 0.0 or angles[1] != 0.0 or angles[2] != 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _rotation(rot, tmp, jo, ra, vec, values, start, step, channels, n, f, has_jo, has_ra,
              jo_varies, ra_varies, axes):
    """rot = JO · R(rotateOrder) · RA of member n at frame f (jo, ra: its constant ones)."""
    _read3(vec, values, start, step, channels, n, 3, f)
    euler_into(rot, vec, axes[n, 0], axes[n, 1], axes[n, 2])
    if has_ra:
        if ra_varies:
            _read3(vec, values, start, step, channels, n, 9, f)
            euler_into(ra, vec, 0, 1, 2)
        matmul3_into(tmp, rot, ra)
        rot[:, :] = tmp
    if has_jo:
        if jo_varies:
            _read3(vec, values, start, step, channels, n, 12, f)
            euler_into(jo, vec, 0, 1, 2)
        matmul3_into(tmp, jo, rot)
        rot[:, :] = tmp


@njit(cache=True, nogil=True, error_model="numpy")
def world_matrices(values, start, step, channels, axes, parent, parents, a, b, out):
    """World matrices of frames [a, b) of every member into out (N, F, 4, 4); see the
    module docstring for the inputs. What is constant over frames (a member's rotation,
    its scaled 3x3) is computed at the block's first frame and reused."""
    rot = np.empty((3, 3))
    tmp = np.empty((3, 3))
    jo = np.empty((3, 3))
    ra = np.empty((3, 3))
    local = np.zeros((4, 4))
    local[3, 3] = 1.0
    vec = np.empty(3)
    scale = np.empty(3)
    ips = np.ones(3)
    for n in range(channels.shape[0]):
        has_jo = channels[n, 12] >= 0
        has_ips = channels[n, 15] >= 0
        jo_varies = has_jo and _varies(step, channels, n, 12)
        ra_varies = _varies(step, channels, n, 9)
        if has_jo and not jo_varies:
            has_jo = _constant_rotation(jo, values, start, step, channels, n, 12, vec)
        has_ra = ra_varies or _constant_rotation(ra, values, start, step, channels, n, 9, vec)
        rot_varies = jo_varies or ra_varies or _varies(step, channels, n, 3)
        lin_varies = rot_varies or _varies(step, channels, n, 6) or (
            has_ips and _varies(step, channels, n, 15))
        row = parent[n]
        ips[:] = 1.0
        for f in range(a, b):
            if f == a or lin_varies:
                if f == a or rot_varies:
                    _rotation(rot, tmp, jo, ra, vec, values, start, step, channels, n, f,
                              has_jo, has_ra, jo_varies, ra_varies, axes)
                _read3(scale, values, start, step, channels, n, 6, f)
                if has_ips:
                    _read3(ips, values, start, step, channels, n, 15, f)
                for r in range(3):
                    for c in range(3):
                        local[r, c] = rot[r, c] * scale[c] / ips[r]
            _read3(vec, values, start, step, channels, n, 0, f)
            for r in range(3):
                local[r, 3] = vec[r]
            world = out[n, f]
            if row < 0:
                world[:, :] = local
                continue
            p = parents[row, f - a if parents.shape[1] > 1 else 0]
            for r in range(4):
                for c in range(4):
                    world[r, c] = (p[r, 0] * local[0, c] + p[r, 1] * local[1, c]
                                   + p[r, 2] * local[2, c] + p[r, 3] * local[3, c])
