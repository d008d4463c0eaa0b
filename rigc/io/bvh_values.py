"""A BVH file's numbers in float64: offsets and per-frame channel values.

bvhio (which rigc.io.bvh uses to check and lay out the hierarchy) keeps
offsets, positions and rotations in PyGLM's float32 types, which rounds a
rotation by up to ~5e-8 and an offset of 12.3 by ~4e-7. rigc keeps
transforms in float64, so the numbers are re-read here from the text, in the
order bvhio lays the joints out (file order, DFS pre-order, End Sites left
out), and the caller checks the two layouts agree.

A joint's local rotation is its rotation channels composed in the order
they are listed, each about the joint's own (rotated) axes: channels
`Zrotation Xrotation Yrotation` with values (a, b, c) give
R = Rz(a) · Rx(b) · Ry(c). Position channels replace the offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rigc.kernels.rotation import euler_to_matrix

_AXIS = {"x": 0, "y": 1, "z": 2}
_CHANNELS = {f"{axis}{kind}" for axis in _AXIS for kind in ("position", "rotation")}


@dataclass
class BvhValues:
    names: list[str]  # joints in file order (End Sites left out)
    offsets: np.ndarray  # (J, 3) rest offsets from the parent
    rotations: np.ndarray  # (F, J, 3, 3) local rotations
    positions: np.ndarray  # (F, J, 3) local positions (the offset unless position channels)
    has_position: list[bool]


def read_values(text: str, frames: int) -> BvhValues:
    """Parse the numbers of a BVH text bvhio has already accepted (so its syntax is sound),
    its first `frames` motion lines (the count its `Frames:` line gives).

    Raises ValueError when the numbers do not fit the hierarchy."""
    head, _, motion = text.partition("MOTION")
    tokens = head.split()
    names: list[str] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    owner = None  # "joint" or "end": whose OFFSET comes next
    k = 0
    while k < len(tokens):
        tok = tokens[k]
        if tok in ("ROOT", "JOINT"):
            names.append(tokens[k + 1])
            channels.append([])
            owner, k = "joint", k + 2
        elif tok == "End":
            owner, k = "end", k + 2
        elif tok == "OFFSET":
            if owner == "joint":
                offsets.append([float(x) for x in tokens[k + 1:k + 4]])
            k += 4
        elif tok == "CHANNELS":
            n = int(tokens[k + 1])
            channels[-1] = [c.lower() for c in tokens[k + 2:k + 2 + n]]
            unknown = [c for c in channels[-1] if c not in _CHANNELS]
            if unknown:
                raise ValueError(f"joint '{names[-1]}' has a channel {unknown[0]!r} that is not "
                                 "Xposition..Zposition or Xrotation..Zrotation")
            k += 2 + n
        else:
            k += 1
    lines = [ln for ln in motion.splitlines() if ln.strip()]
    body = [ln for ln in lines if not ln.strip().startswith(("Frames:", "Frame Time:"))]
    data = np.array([[float(x) for x in ln.split()] for ln in body[:frames]], dtype=np.float64)
    width = sum(len(c) for c in channels)
    if data.ndim != 2 or data.shape[1] != width:
        raise ValueError(f"motion lines do not hold the {width} channel values the "
                         "hierarchy declares")
    off = np.array(offsets, dtype=np.float64).reshape(-1, 3)
    rot = np.broadcast_to(np.eye(3), (frames, len(names), 3, 3)).copy()
    pos = np.broadcast_to(off, (frames, len(names), 3)).copy()
    col = 0
    for j, chans in enumerate(channels):
        for c in chans:
            axis = _AXIS[c[0]]
            if c.endswith("rotation"):
                angles = np.zeros((frames, 3))
                angles[:, axis] = np.radians(data[:, col])
                rot[:, j] = rot[:, j] @ euler_to_matrix(angles, "xyz")
            else:
                pos[:, j, axis] = data[:, col]
            col += 1
    return BvhValues(names=names, offsets=off, rotations=rot, positions=pos,
                     has_position=[any(c.endswith("position") for c in chans)
                                   for chans in channels])
