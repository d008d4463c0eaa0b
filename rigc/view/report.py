"""`rigc view SPEC --static`: one self-contained HTML file a supervisor opens from disk,
with no rigc, no server and no network.

The file is the viewer's own page (static/index.html, viewer.js, viewer.css) with
three.js and OrbitControls inlined as base64 `data:` modules in the import map, and
the scene plus the baked frame blocks (rigc.view.scene) embedded as JSON: the blocks'
float32 bytes, deflated (zlib; the page inflates them with DecompressionStream) when
that makes them at least 10 % smaller, then base64. Sliders are read-only there; the
frame field shows the nearest baked frame.

The file may not exceed `max_bytes` (200 MB by default): an estimate is made before
the frames are evaluated (from one chunk's compressed size), and the written size is
checked again; either way the refusal is exit 2 and says how many frames would fit.
Written atomically (rigc.io.atomic), never over a file the spec reads (rigc.io.clobber).
"""

from __future__ import annotations

import base64
import json
import zlib
from pathlib import Path

import numpy as np

from rigc.bounds import frames_option
from rigc.errors import Mark, SpecError
from rigc.view import scene as scenes

STATIC = Path(__file__).resolve().parent / "static"
CHUNK = 64  # frames evaluated per batch
MAX_BYTES = 200 * 10**6


def write_report(spec: str | Path, out: str | Path, frame_range: str | None = None,
                 overrides: dict[str, float] | None = None, max_bytes: int = MAX_BYTES) -> int:
    """Write the report of `spec` to `out`; returns the number of frames in it."""
    from rigc.compile.compiler import program_from_path as load
    from rigc.io.atomic import atomic_write_text
    from rigc.io.clobber import refuse_program_clobbering

    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise SpecError(f"report '{out}' must end in .html", Mark("-o"))
    program = load(spec)
    frames = frames_option(frame_range, program.frame_range)
    program.check_frames(frames, Mark("--frames"))
    program.resolve_overrides(overrides)
    refuse_program_clobbering(spec, program, [("-o", out)])
    plan = scenes.plan(program)
    shell = page_shell()
    scene = scenes.scene(program, plan, 1)
    fixed = len(shell) + len(json.dumps(scene)) + 1000
    row = plan.layout.stride * 4  # bytes of one frame block

    def refuse(per_frame: float) -> SpecError:
        fit = max(0, int((max_bytes - fixed) // per_frame))
        return SpecError(f"the report of {len(frames)} frames would be about "
                         f"{(fixed + per_frame * len(frames)) / 1e6:.1f} MB, over the "
                         f"{max_bytes / 1e6:g} MB limit (--max-size): {fit} frames would fit "
                         "(--frames)", Mark("--frames"))

    if fixed > max_bytes:
        raise refuse(row)
    blocks = []
    for k in range(0, len(frames), CHUNK):
        blocks.append(scenes.frame_blocks(program, plan, frames[k:k + CHUNK], overrides))
        if k == 0 and fixed + len(frames) * row * 4 / 3 > max_bytes:
            ratio = min(1.0, len(zlib.compress(blocks[0].tobytes(), 6)) / blocks[0].nbytes)
            if fixed + len(frames) * row * ratio * 4 / 3 > max_bytes:
                raise refuse(row * ratio * 4 / 3)
    raw = np.concatenate(blocks).astype("<f4").tobytes()
    packed = zlib.compress(raw, 6)
    compressed = len(packed) < 0.9 * len(raw)
    data = base64.b64encode(packed if compressed else raw).decode("ascii")
    if fixed + len(data) > max_bytes:
        raise refuse(len(data) / len(frames))
    scene["size"] = scenes.rig_size(blocks[0][0], plan)
    scene["range"] = [float(frames[0]), float(frames[-1])]
    scene["baseSets"] = dict(overrides or {})
    embedded = {"scene": scene, "frames": frames.tolist(), "compressed": compressed,
                "data": data}
    text = shell.replace("<!-- rigc:data -->", '<script id="rigc-data" type="application/json">'
                         + json.dumps(embedded).replace("<", "\\u003c") + "</script>")
    atomic_write_text(out, text)
    return len(frames)


def _data_url(path: Path) -> str:
    return "data:text/javascript;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def page_shell() -> str:
    """The viewer page with its assets inlined and a `<!-- rigc:data -->` placeholder."""
    html = (STATIC / "index.html").read_text(encoding="utf-8")
    imports = {"three": _data_url(STATIC / "vendor" / "three.module.js"),
               "three/addons/controls/OrbitControls.js": _data_url(STATIC / "vendor" /
                                                                   "OrbitControls.js")}
    css = (STATIC / "viewer.css").read_text(encoding="utf-8")
    script = (STATIC / "viewer.js").read_text(encoding="utf-8")
    if "</script" in script.lower():
        raise AssertionError("viewer.js cannot be inlined: it contains '</script'")
    head_start, head_end = html.index("<link rel=\"stylesheet\""), html.index("</head>")
    licence = (STATIC / "vendor" / "LICENSE").read_text(encoding="utf-8")
    head = (f"<style>{css}</style>\n"
            f"<!-- three.js r170, inlined below; its licence:\n{licence.replace('--', '- -')}\n-->\n"
            f'<script type="importmap">{json.dumps({"imports": imports})}</script>\n'
            "<!-- rigc:data -->\n"
            f'<script type="module">{script}</script>\n')
    return html[:head_start] + head + html[head_end:]
