"""Pictures of meshes, headless: contact sheets of posed frames and error heat-maps.

Drawn with matplotlib's Agg canvas (no display, no GPU, no pyplot state):
an orthographic camera (azimuth about +Y, elevation above the horizon; Y up),
triangles sorted back to front and shaded by how squarely they face the
camera. The framing is shared by every panel of a sheet, so motion reads
across panels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rigc.errors import Mark, SpecError
from rigc.evaluate.program import Program
from rigc.io.atomic import atomic_write_bytes

CAMERAS = {"front": (0.0, 0.0), "side": (90.0, 0.0), "top": (0.0, 89.9),
           "three-quarter": (35.0, 20.0)}
MESH_COLOURS = ("#9ab8d8", "#e3a87c", "#a7cf9a", "#d39ad3", "#d8d08a")
HANDLE_COLOUR = "#00b050"  # an IK handle: a green square
POLE_COLOUR = "#ff00ff"  # its pole: a magenta diamond
POLE_LINE = "#7d3c98"  # from the pole to the chain's mid joint
_DPI = 100


def camera_axes(azimuth: float, elevation: float) -> np.ndarray:
    """(3, 3) rows: screen right, screen up, towards the viewer (world coordinates)."""
    az, el = np.radians(azimuth), np.radians(elevation)
    back = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(back, right), back])


def _camera(camera: str) -> np.ndarray:
    if camera in CAMERAS:
        return camera_axes(*CAMERAS[camera])
    try:
        az, el = (float(x) for x in camera.split(","))
    except ValueError:
        raise SpecError(f"camera '{camera}' is not one of {', '.join(CAMERAS)} or "
                        "'AZIMUTH,ELEVATION' in degrees", Mark("--camera")) from None
    if not (math.isfinite(az) and math.isfinite(el)):
        raise SpecError(f"camera '{camera}': azimuth and elevation must be finite numbers of "
                        "degrees", Mark("--camera"))
    return camera_axes(az, max(-89.9, min(89.9, el)))


def _draw(ax, points: np.ndarray, faces: np.ndarray, axes: np.ndarray, colours,
          ambient: float = 0.35) -> None:
    """Project, depth-sort and fill the triangles of one mesh on an Axes."""
    from matplotlib.collections import PolyCollection

    view = points @ axes.T
    tri = view[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    facing = np.abs(normal[:, 2]) / np.where(length > 0, length, 1.0)
    order = np.argsort(tri[:, :, 2].mean(axis=1))
    base = np.broadcast_to(np.asarray(colours, dtype=np.float64), (len(faces), 4)).copy()
    base[:, :3] *= (ambient + (1.0 - ambient) * facing)[:, None]
    ax.add_collection(PolyCollection(tri[order, :, :2], facecolors=base[order],
                                     edgecolors="none", antialiased=False))


def _figure(panels: int, width: float, size: tuple[int, int] | None = None):
    """A figure of up to 4 panels a row; `size` (W, H) in pixels fixes the picture's size."""
    from matplotlib.figure import Figure

    cols = min(panels, 4)
    rows = -(-panels // cols)
    figsize = (width, width / cols * rows * 1.05 + 0.4) if size is None else \
        (size[0] / _DPI, size[1] / _DPI)
    fig = Figure(figsize=figsize, dpi=_DPI)
    return fig, [fig.add_subplot(rows, cols, i + 1) for i in range(panels)]


def visible_meshes(program: Program, hide=()) -> list[int]:
    """Indices of the meshes not hidden by any of the `hide` names or fnmatch patterns;
    a pattern that hides nothing, or hiding every mesh, is an error on --hide."""
    import difflib
    import fnmatch

    names = [m.name for m in program.meshes]
    for pattern in hide:
        if not any(fnmatch.fnmatchcase(n, pattern) for n in names):
            close = difflib.get_close_matches(pattern, names, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else \
                f" (the meshes are {', '.join(names)})"
            raise SpecError(f"--hide '{pattern}' matches no mesh{hint}", Mark("--hide"))
    shown = [i for i, n in enumerate(names)
             if not any(fnmatch.fnmatchcase(n, p) for p in hide)]
    if not shown:
        raise SpecError("--hide hides every mesh: nothing is left to render", Mark("--hide"))
    return shown


def _frame_axes(ax, lo: np.ndarray, hi: np.ndarray) -> None:
    pad = 0.05 * max(float(np.max(hi - lo)), 1e-9)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _save(fig, path: Path) -> None:
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor="white")
    atomic_write_bytes(path, buf.getvalue())


def bone_segments(program: Program, matrices: dict[str, np.ndarray], axes: np.ndarray,
                  k: int) -> np.ndarray:
    """(B, 2, 2) screen segments from each skeleton node's parent to the node at panel k,
    read off the rig description (nodes whose world matrix their own op computes, such as
    muscles, are left out)."""
    sk = program.rig.skeleton
    segments = []
    for i, name in enumerate(sk.names):
        p = int(sk.parents[i])
        if p >= 0 and not sk.computed[i]:
            ends = np.stack([matrices[sk.names[p]][k][:3, 3], matrices[name][k][:3, 3]])
            segments.append((ends @ axes.T)[:, :2])
    return np.array(segments).reshape(-1, 2, 2)


@dataclass(frozen=True)
class HandleMarks:
    """Where one IK handle's marks go, world positions over F frames."""

    handle: np.ndarray  # (F, 3) the handle
    pole: np.ndarray | None  # (F, 3) its pole (None: a single-chain handle has none)
    mid: np.ndarray  # (F, 3) the chain's mid joint, joints[len // 2] (the end for one bone)


def handle_marks(program: Program, frames: np.ndarray, matrices: dict) -> list[HandleMarks]:
    """The rotate-plane and single-chain IK handles' marks at `frames` (`matrices`: the
    evaluation's world matrices, (F, 4, 4) per node). The handle and pole slots are the
    op's own answer (RotatePlaneOp.handle_slots); spline handles have no position."""
    from rigc.evaluate.ops import unfused
    from rigc.ops.ik import RotatePlaneOp

    ops = [op for op in unfused(program.ops) if isinstance(op, RotatePlaneOp)]
    if not ops:
        return []
    wanted = [s for op in ops for s in (op.handle_slots()[0], *op.handle_slots()[1])]
    env = program.evaluate_slots(frames, wanted, {})
    count = len(frames)
    out = []
    for op in ops:
        handle, pole = op.handle_slots()
        where = np.broadcast_to(env[handle], (count, 4, 4))[:, :3, 3]
        pole_at = np.stack([np.broadcast_to(env[s], (count,)) for s in pole], axis=-1) \
            if pole else None
        out.append(HandleMarks(where, pole_at, matrices[op.joints[len(op.joints) // 2]][:, :3, 3]))
    return out


def _draw_handles(ax, marks: list[HandleMarks], axes: np.ndarray, k: int) -> None:
    """Panel k's handle squares, pole diamonds and pole-to-mid-joint lines, over the meshes."""
    from matplotlib.collections import LineCollection

    for m in marks:
        if m.pole is not None:
            line = np.stack([m.pole[k], m.mid[k]]) @ axes.T
            ax.add_collection(LineCollection([line[:, :2]], colors=POLE_LINE, linewidths=1.0,
                                             zorder=4))
            ax.plot(line[0, 0], line[0, 1], marker="D", markersize=7, color=POLE_COLOUR,
                    linestyle="none", zorder=5)
        x, y = (m.handle[k] @ axes.T)[:2]
        ax.plot(x, y, marker="s", markersize=7, color=HANDLE_COLOUR, linestyle="none", zorder=5)


def contact_sheet(program: Program, frames, path: str | Path, camera: str = "three-quarter",
                  width: float = 12.0, hide=(), size: tuple[int, int] | None = None,
                  skeleton: bool = False, handles: bool = False) -> Path:
    """A PNG with one panel per frame showing the rig's meshes posed: all but those the
    `hide` names or patterns match (a mesh keeps its colour), `size` (W, H) pixels, and,
    with `skeleton`, a line from every node to its parent over the meshes; with `handles`,
    every IK handle and its pole (HandleMarks). The framing fits the shown meshes only."""
    from matplotlib.collections import LineCollection

    from matplotlib.colors import to_rgba

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise SpecError(f"render output '{path}' must end in .png", Mark("-o"))
    frames = np.atleast_1d(np.asarray(frames, dtype=np.float64))
    if not program.meshes:
        raise SpecError("the rig has no mesh to render", Mark(program.spec_file))
    shown = visible_meshes(program, hide)
    axes = _camera(camera)
    result = program.evaluate(frames)
    marks = handle_marks(program, frames, result.matrices) if handles else []
    every = np.concatenate([result.meshes[program.meshes[i].name].reshape(-1, 3)
                            for i in shown])
    flat = every @ axes.T
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    fig, panels = _figure(len(frames), width, size)
    for k, ax in enumerate(panels):
        for i in shown:
            m = program.meshes[i]
            _draw(ax, result.meshes[m.name][k], m.faces, axes,
                  to_rgba(MESH_COLOURS[i % len(MESH_COLOURS)]))
        if skeleton:
            ax.add_collection(LineCollection(bone_segments(program, result.matrices, axes, k),
                                             colors="#c0392b", linewidths=1.5, zorder=3))
        _draw_handles(ax, marks, axes, k)
        _frame_axes(ax, lo, hi)
        ax.set_title(f"frame {frames[k]:g}", fontsize=10)
    fig.suptitle(f"{program.name} ({camera})", fontsize=12)
    _save(fig, path)
    return path


def heatmap(points: np.ndarray, faces: np.ndarray, error: np.ndarray, path: str | Path,
            title: str, units: str = "") -> Path:
    """A PNG of per-vertex error on a mesh, front and side views, with a colour bar."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    path = Path(path)
    top = float(np.max(error)) if np.max(error) > 0 else 1.0
    norm = Normalize(0.0, top)
    cmap = colormaps["inferno"]
    fig, panels = _figure(2, 10.0)
    face_err = error[faces].mean(axis=1)
    for ax, cam in zip(panels, ("front", "side")):
        axes = _camera(cam)
        flat = points @ axes.T
        _draw(ax, points, faces, axes, cmap(norm(face_err)), ambient=0.75)
        _frame_axes(ax, flat.min(axis=0), flat.max(axis=0))
        ax.set_title(cam, fontsize=10)
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=panels, shrink=0.8)
    bar.set_label(f"vertex error ({units})" if units else "vertex error")
    fig.suptitle(title, fontsize=11)
    _save(fig, path)
    return path
