"""BVH motion capture (read with bvhio) mapped onto a rig's joints by name.

Retargeting by world-space rotation deltas, so the rig's joint orients and
rotate orders need not match the capture's: BVH's rest pose has every
rotation zero, so a BVH joint's world rotation W_b(t) is its delta from rest.
A rig joint j matched to BVH joint b takes D_j = W_b(t); an unmatched joint
inherits its parent's delta (it stays at its rest local rotation). The rig
joint's world rotation is D_j · Wr_j (Wr: the rig's rest world rotation), so
its local rotation is Wr_p⁻¹ · D_p⁻¹ · D_j · Wr_j and its rotate channels
are R = JO⁻¹ · local · RA⁻¹, as Euler angles in its rotate order, unwrapped
frame to frame. The matched root also gets the capture's translation,
relative to the BVH rest offset, scaled by `scale` (BVH units -> rig units)
and expressed in its parent's rest frame. Rig scale and unmatched joints that
are animated in the spec are not accounted for.

BVH frame k (0-based) is at time k · frameTime, so at rig frame
k · frameTime · fps (rigc's time convention: frame f at f / fps); keys are
linear. Matching is by exact name, then case-insensitively.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rigc.bounds import MAX_FRAMES
from rigc.errors import Mark, SpecError
from rigc.io.bvh_values import read_values
from rigc.io.rotation_keys import euler_keys, node_rotation
from rigc.kernels.rotation import orthonormalize
from rigc.regular_files import read_regular

MAX_BVH_BYTES = 512 << 20  # ~100,000 frames of a 100-joint capture: beyond, bvhio runs out of memory


@dataclass
class Motion:
    names: list[str]
    parents: list[int]  # -1 for the root
    offsets: np.ndarray  # (J, 3) rest offsets from the parent
    frame_time: float
    rotations: np.ndarray  # (F, J, 3, 3) local rotations
    positions: np.ndarray  # (F, J, 3) local positions (offset unless position channels)
    has_position: list[bool]


def _check_before_bvhio(path: str | Path, where: Mark) -> bytes:
    """Before bvhio reads it: a regular file of at most MAX_BVH_BYTES whose hierarchy closes
    before a MOTION section that begins with its `Frames:` and `Frame Time:` lines, and whose
    frame count is at most MAX_FRAMES and no more than the motion lines it holds (bvhio
    reads what it is told is there, and waits forever at the end of a file that lacks it).
    Returns its bytes."""
    try:
        text = read_regular(path, MAX_BVH_BYTES, "BVH file")
    except OSError as exc:
        raise SpecError(f"cannot read '{path}': {exc.strerror or exc}", where) from None
    head, sep, motion = text.partition(b"\nMOTION")
    _check_hierarchy_closes(head, bool(sep), path, where)
    lines = motion.splitlines()
    header = [ln.strip() for ln in lines if ln.strip()][:2]
    if len(header) < 2 or not header[0].startswith(b"Frames:") \
            or not header[1].startswith(b"Frame Time:"):  # bvhio would wait for them forever
        raise SpecError(f"'{path}' is not a readable BVH file (its MOTION section must begin "
                        "with a 'Frames:' and a 'Frame Time:' line)", where)
    count = header[0].split(b":", 1)[1].strip()
    try:
        claimed = int(count)
    except ValueError:
        return text  # bvhio's own error names the line
    held = sum(1 for ln in lines if ln.strip()) - 2  # minus "Frames:" and "Frame Time:"
    if claimed > MAX_FRAMES:
        raise SpecError(f"'{path}' claims {claimed} frames; rigc reads at most {MAX_FRAMES}",
                        where)
    if claimed > held:
        raise SpecError(f"'{path}' claims {claimed} frames but holds {max(held, 0)} lines of "
                        "motion", where)
    return text


def _check_hierarchy_closes(head: bytes, has_motion: bool, path, where: Mark) -> None:
    """bvhio reads the hierarchy until its braces close and waits forever at the end of a
    file where they do not (a cut file): the hierarchy must close, each brace after one
    it closes, and a MOTION section must follow."""
    depth = 0
    for brace in re.findall(rb"[{}]", head):
        depth += 1 if brace == b"{" else -1
        if depth < 0:
            raise SpecError(f"'{path}' is not a readable BVH file (a '}}' closes nothing in "
                            "its HIERARCHY)", where)
    if depth or not has_motion:
        raise SpecError(f"'{path}' is not a readable BVH file (its HIERARCHY does not close "
                        "before a MOTION section: is the file cut short?)", where)


def read_bvh(path: str | Path) -> Motion:
    """Parse a BVH file with bvhio; any parse problem is a SpecError."""
    import warnings

    with warnings.catch_warnings():  # bvhio imports PyGLM the old way
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        import bvhio

    where = Mark(str(path))
    if not Path(path).exists():
        raise SpecError(f"BVH file '{path}' not found", where)
    text = _check_before_bvhio(path, where)
    try:
        data = bvhio.readAsBvh(str(path))
    except (SyntaxError, ValueError, IndexError, TypeError, OSError) as exc:
        raise SpecError(f"'{path}' is not a readable BVH file ({exc})", where) from None
    layout = data.Root.layout()
    names = [j.Name for j, _, _ in layout]
    index = {id(j): i for i, (j, _, _) in enumerate(layout)}
    parents = [-1] * len(layout)
    for j, i, _ in layout:
        for c in j.Children:
            parents[index[id(c)]] = i
    frames = data.FrameCount
    if frames < 1 or data.FrameTime <= 0:
        raise SpecError(f"'{path}' has no motion (frames {frames}, frame time {data.FrameTime})",
                        where)
    try:
        values = read_values(text.decode("utf-8", "replace"), frames)
    except (ValueError, IndexError) as exc:
        raise SpecError(f"'{path}': the motion data does not match the hierarchy ({exc})",
                        where) from None
    if values.names != names or values.rotations.shape[0] != frames:
        raise SpecError(f"'{path}': the motion data does not match the hierarchy", where)
    return Motion(names=names, parents=parents, offsets=values.offsets,
                  frame_time=float(data.FrameTime), rotations=values.rotations,
                  positions=values.positions, has_position=values.has_position)


def world_rotations(m: Motion) -> np.ndarray:
    """(F, J, 3, 3) world rotations, parents first (BVH lists them so)."""
    out = np.empty_like(m.rotations)
    for j, p in enumerate(m.parents):
        out[:, j] = m.rotations[:, j] if p < 0 else out[:, p] @ m.rotations[:, j]
    return out


def match_joints(bvh_names: list[str], rig_names: list[str]) -> dict[str, str]:
    """rig joint -> BVH joint, by exact name, then case-insensitively."""
    out = {n: n for n in rig_names if n in bvh_names}
    lower = {b.lower(): b for b in bvh_names if b not in out.values()}
    for n in rig_names:
        if n not in out and n.lower() in lower:
            out[n] = lower.pop(n.lower())
    return out


def bvh_layer(path: str | Path, scale: float = 1.0):
    """An AnimationLayer mapping the BVH onto the rig being compiled (see module doc)."""
    from rigc.nodes.animation import AnimationLayer, CurveSpec

    motion = read_bvh(path)
    layer = AnimationLayer(source=Path(path), curves=lambda b: [])

    def curves(b):
        found = _curves(motion, b, scale, layer.notes)
        mark = Mark(str(path))
        return [(address, CurveSpec.model_validate(c), mark) for address, c in found.items()]

    layer.curves = curves
    return layer


def _curves(m: Motion, b, scale: float, notes: list[str]) -> dict[str, dict]:
    rig = [n for n in b.nodes.values() if n.is_transform and not n.world_op]
    match = match_joints(m.names, [n.name for n in rig])
    unmatched_bvh = [n for n in m.names if n not in match.values()]
    unmatched_rig = [n.name for n in rig if n.kind == "joint" and n.name not in match]
    notes.append(f"BVH: {len(match)} of {len(m.names)} joints matched the rig by name")
    if unmatched_bvh:
        notes.append(f"BVH joints not in the rig (ignored): {', '.join(unmatched_bvh)}")
    if unmatched_rig:
        notes.append(f"rig joints not in the BVH (kept at rest): {', '.join(unmatched_rig)}")
    if not match:
        raise SpecError("no BVH joint matches a joint of the rig by name", Mark(b.doc.file))
    bvh_world = world_rotations(m)
    index = {n: i for i, n in enumerate(m.names)}
    frames = np.arange(m.rotations.shape[0]) * m.frame_time * b.spec.fps
    delta: dict[str, np.ndarray] = {}
    rest = {n.name: orthonormalize(b.rest_world[n.name][:3, :3]) for n in rig}
    out: dict[str, dict] = {}
    eye = np.broadcast_to(np.eye(3), bvh_world.shape[:1] + (3, 3))
    for name in _parents_first(rig):
        node = b.nodes[name]
        parent = node.parent
        if name in match:
            delta[name] = bvh_world[:, index[match[name]]]
        else:
            delta[name] = delta[parent] if parent in delta else eye
        if name not in match:
            continue
        d_p = delta[parent] if parent in delta else eye
        r_p = rest[parent] if parent is not None else np.eye(3)
        local = r_p.T @ np.swapaxes(d_p, -1, -2) @ delta[name] @ rest[name]
        rot = node_rotation(node, "jointOrient").T @ local @ node_rotation(node, "rotateAxis").T
        euler = euler_keys(rot, node.rotate_order)
        for axis, attr in enumerate(("rotateX", "rotateY", "rotateZ")):
            out[f"{name}.{attr}"] = _keys(frames, euler[:, axis])
        j = index[match[name]]
        if m.has_position[j]:
            shift = (m.positions[:, j] - m.offsets[j]) * scale
            if m.parents[j] >= 0:
                shift = np.einsum("fij,fj->fi", bvh_world[:, m.parents[j]], shift)
            frame = d_p @ r_p  # the rig parent's world rotation per frame
            local_shift = np.einsum("fji,fj->fi", frame, shift)
            for axis, attr in enumerate(("translateX", "translateY", "translateZ")):
                base = node.attrs[attr].default
                out[f"{name}.{attr}"] = _keys(frames, base + local_shift[:, axis])
    return out


def _parents_first(rig) -> list[str]:
    by = {n.name: n for n in rig}
    order, seen = [], set()

    def visit(n):
        if n in seen or n not in by:
            return
        seen.add(n)
        visit(by[n].parent)
        order.append(n)

    for n in by:
        visit(n)
    return order


def _keys(frames: np.ndarray, values: np.ndarray) -> dict:
    return {"keys": [[float(f), float(v)] for f, v in zip(frames, values)], "tangents": "linear"}
