"""The viewer (issue 19). Targets: scrubbing the creature, a new frame's data reaches the
page in <= 50 ms after the first pass; edit -> updated page <= 2 s for the creature; >= 30
fps of drawing with a 50k-vertex mesh.

Cases (a viewer server in this process, on a free loopback port; headless Chromium
through Playwright when it is installed, else the browser cases are skipped and say so):
* scrub_cached_ms: after the first pass (the page's prefetch of the spec's range), one
  frame the server has evaluated, asked for over HTTP from Python (httpx): the round trip
  (median over frames); scrub_fetch_ms: the same request made by the page (fetch, timed
  in the page until the bytes are in); scrub_page_ms: the frame set in the page
  (setFrame: from the page's cache, copied into the geometry), timed inside the page;
* new_frame_ms: a fractional frame nobody has asked for (evaluated by rigc, one frame):
  the HTTP round trip, median;
* edit_to_page_s: a copy of specs/ in a temporary folder; from the save of creature.yaml
  (a line appended: a full recompile) to the page showing the recompiled rig (its version
  changes), median; each save waits 2 s after the last, as a rigger's saves do, so the
  page's background prefetch of the previous compile is not competing for the CPU;
* fps_50k: drawing rate of a 224 x 224 grid (50,176 vertices) skinned to one joint,
  drawing every animation frame for 2 s, idle and while playing (new positions each
  frame). SwiftShader (software WebGL) in headless Chromium: a GPU draws far faster.
loadavg: the 1-minute load when the suite started (the machine is shared).

Run: python -m benchmarks.bench_view [--quick]
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

GRID = """\
rigc: 1
name: bench_grid
fps: 24
frames: "1:48"
joints:
  - {name: root, translate: [0, 0, 0]}
meshes:
  - {name: sheet, grid: {size: [100, 100], divisions: [223, 223], center: [0, 50, 0]}}
deformers:
  - {type: skinCluster, mesh: sheet, influences: [root]}
animation:
  root.rotateY: {keys: [[1, 0], [48, 360]]}
"""


def _server(spec: Path, watch: bool = False):
    """(session, server, thread, origin) of a viewer on a free port."""
    import asyncio
    import threading

    from rigc.view.server import bind, make_server
    from rigc.view.session import Session

    session = Session(spec)
    sock = bind(0)
    server = make_server(session, sock, watch=watch)
    thread = threading.Thread(target=lambda: asyncio.run(server.serve(sockets=[sock])),
                              daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.01)
    return session, server, thread, f"http://127.0.0.1:{sock.getsockname()[1]}"


def _stop(server, thread) -> None:
    server.should_exit = True
    thread.join(10)


def _post(client, origin: str, version: int, frames: list[float]) -> float:
    start = time.perf_counter()
    reply = client.post(f"{origin}/api/frames", json={"version": version, "sets": {},
                                                      "frames": frames},
                        headers={"Origin": origin})
    assert reply.status_code == 200, reply.text
    return (time.perf_counter() - start) * 1000


def _browser():
    """(playwright, browser) or None when Playwright or Chromium is missing."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    if chromium is None:
        return None
    p = sync_playwright().start()
    return p, p.chromium.launch(executable_path=chromium, args=["--enable-unsafe-swiftshader"])


def _page(browser, url: str):
    page = browser.new_page(viewport={"width": 1000, "height": 640})
    page.goto(url)
    page.wait_for_function("window.rigcView && window.rigcView.ready", timeout=120000)
    return page


def scrub(quick: bool, browser) -> dict:
    import httpx

    session, server, thread, origin = _server(ROOT / "specs" / "creature.yaml")
    try:
        a, b = session.program.frame_range
        frames = [float(f) for f in np.arange(a, b + 1)]
        client = httpx.Client(timeout=120)
        first = _post(client, origin, session.version, frames)  # the first pass
        picks = frames[:: 4 if quick else 1][:10 if quick else 40]
        cached = [_post(client, origin, session.version, [f]) for f in picks]
        fresh = [_post(client, origin, session.version, [f + 0.5])
                 for f in picks[: 3 if quick else 10]]
        out = {"first_pass_ms": first, "frames": len(frames),
               "scrub_cached_ms": statistics.median(cached),
               "new_frame_ms": statistics.median(fresh)}
        if browser is not None:
            page = _page(browser, origin + "/")
            page.evaluate("() => window.rigcView.setFrame(2)")
            page.wait_for_timeout(500)
            times = page.evaluate("""async (frames) => {
                const out = [];
                for (const f of frames) {
                    const t = performance.now();
                    await window.rigcView.setFrame(f);
                    out.push(performance.now() - t);
                }
                return out;
            }""", picks)
            out["scrub_page_ms"] = statistics.median(times)
            fetched = page.evaluate("""async (frames) => {
                const out = [], version = window.rigcView.version();
                for (const f of frames) {
                    const t = performance.now();
                    const r = await fetch("/api/frames", { method: "POST",
                        body: JSON.stringify({ version, sets: {}, frames: [f] }) });
                    await r.arrayBuffer();
                    out.push(performance.now() - t);
                }
                return out;
            }""", picks)
            out["scrub_fetch_ms"] = statistics.median(fetched)
            page.close()
        return out
    finally:
        _stop(server, thread)


def edit_to_page(quick: bool, browser) -> dict:
    if browser is None:
        return {"skipped": "no Chromium/Playwright"}
    folder = Path(tempfile.mkdtemp(prefix="rigc-bench-view-"))
    try:
        shutil.copytree(ROOT / "specs", folder / "specs")
        spec = folder / "specs" / "creature.yaml"
        text = spec.read_text()
        session, server, thread, origin = _server(spec, watch=True)
        page = _page(browser, origin + "/")
        times = []
        try:
            for k in range(1 if quick else 3):
                page.wait_for_timeout(2000)  # the page's prefetch of the last compile is done
                version = page.evaluate("window.rigcView.version()")
                marker = f"\n# edit {k}\n"  # a real recompile: the spec's hash changes
                start = time.perf_counter()
                spec.write_text(text + marker)
                page.wait_for_function(f"window.rigcView.version() > {version}",
                                       timeout=60000)
                times.append(time.perf_counter() - start)
        finally:
            page.close()
            _stop(server, thread)
        return {"edit_to_page_s": statistics.median(times), "runs": len(times)}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def fps_50k(quick: bool, browser) -> dict:
    if browser is None:
        return {"skipped": "no Chromium/Playwright"}
    folder = Path(tempfile.mkdtemp(prefix="rigc-bench-view-"))
    try:
        spec = folder / "grid.yaml"
        spec.write_text(GRID)
        session, server, thread, origin = _server(spec)
        page = _page(browser, origin + "/")
        try:
            vertices = session.program.meshes[0].vertex_count
            page.wait_for_timeout(1000)  # the prefetch of the 48 frames
            idle = page.evaluate("() => window.rigcView.fps(2000)")
            page.click("#play")
            playing = page.evaluate("() => window.rigcView.fps(2000)")
            page.click("#play")
        finally:
            page.close()
            _stop(server, thread)
        return {"vertices": vertices, "fps_idle": idle, "fps_playing": playing}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def run(quick: bool = False) -> dict:
    load = os.getloadavg()[0]
    opened = _browser()
    browser = None if opened is None else opened[1]
    try:
        return {"loadavg": load, "scrub": scrub(quick, browser),
                "edit": edit_to_page(quick, browser), "draw": fps_50k(quick, browser)}
    finally:
        if opened is not None:
            opened[1].close()
            opened[0].stop()


if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv), indent=1, default=float))
