"""The viewer in a real browser: headless Chromium (Debian's `chromium`, launched through
Playwright for Python with executable_path; Playwright's own browser downloads are never
used), marker `browser`. Run locally with

    python3 -m pytest -q -m browser -n 0

A missing Chromium or Playwright skips locally and fails under CI=true (tests/tools.py).
The page's geometry is read through its test hook `window.rigcView` (page.evaluate), and
compared with what rigc computes here, independently of the server: `rigc pose` and
`rigc bake` run in-process, never the server's cache. One browser serves the module;
each spec gets its own server. Screenshots are kept in .artefacts/view/<spec>.png.
"""

from __future__ import annotations

import json
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, rigc_in_process
from tools import require_module, require_tool

pytestmark = pytest.mark.browser

ARTEFACTS = ROOT / ".artefacts" / "view"
SPECS = sorted(p.stem for p in (ROOT / "specs").glob("*.yaml"))
BONE = np.array([255, 176, 0])  # viewer.js BONE_COLOUR


@pytest.fixture(scope="module")
def browser():
    executable = require_tool("chromium", "run the viewer's browser tests")
    require_module("playwright", "drive Chromium")
    require_module("starlette", "serve the viewer (rigc[view])")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=executable,
                                     args=["--enable-unsafe-swiftshader"])
        yield chromium
        chromium.close()


class Page:
    """A page of `browser` on a running viewer (or a file), recording console errors."""

    def __init__(self, browser, url: str, offline: bool = False):
        self.errors: list[str] = []
        self.page = browser.new_page(viewport={"width": 1000, "height": 640})
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        if offline:  # everything but the file itself is refused: no network at all
            self.page.route("**/*", lambda route: route.continue_()
                            if route.request.url.startswith("file://") else route.abort())
        self.page.goto(url)
        self.page.wait_for_function("window.rigcView && window.rigcView.ready", timeout=60000)

    def __call__(self, script: str, arg=None):
        return self.page.evaluate(script, arg)

    def positions(self, mesh: str) -> np.ndarray:
        return np.array(self("(m) => window.rigcView.positions(m)", mesh)).reshape(-1, 3)

    def close(self):
        self.page.close()


def served(spec: Path, watch: bool = False):
    from test_view_server import Running

    return Running(spec, watch=watch)


def pose(spec: Path, frame: float, tmp_path: Path, *sets: str) -> dict[str, np.ndarray]:
    out = tmp_path / f"pose_{frame}.npz"
    args = [a for s in sets for a in ("--set", s)]
    code, err = rigc_in_process("pose", spec, "--frame", frame, "-o", out, *args)
    assert code == 0, err
    with np.load(out) as data:
        return {k: data[k][0] for k in data.files if k != "frames"}


def bone_pixels(png: bytes) -> tuple[float, int]:
    """(pixel variance, how many pixels have the bone colour) of a screenshot."""
    from PIL import Image
    import io

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int64)
    bone = (np.abs(image - BONE).max(axis=-1) <= 40).sum()
    return float(image.var()), int(bone)


@pytest.mark.parametrize("name", SPECS)
def test_every_shipped_spec_draws_rigcs_pose(browser, name, tmp_path):
    """No console errors; the page's vertex positions at frames 1, 12 and 12.5 are `rigc
    pose`'s within 1e-5 × the rig's size; a screenshot is not blank and shows the bones."""
    spec = ROOT / "specs" / f"{name}.yaml"
    running = served(spec)
    page = Page(browser, running.origin + "/")
    try:
        meshes = page("window.rigcView.meshes()")
        for frame in (1.0, 12.0, 12.5):
            page("(f) => window.rigcView.setFrame(f)", frame)
            expected = pose(spec, frame, tmp_path)
            assert sorted(meshes) == sorted(expected)
            size = np.ptp(np.concatenate(list(expected.values())), axis=0).max()
            for mesh in meshes:
                np.testing.assert_allclose(page.positions(mesh), expected[mesh],
                                           atol=1e-5 * size, err_msg=f"{mesh} at {frame}")
        page("() => window.rigcView.setFrame(12)")
        page.page.wait_for_timeout(100)
        png = page.page.screenshot()
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        (ARTEFACTS / f"{name}.png").write_bytes(png)
        variance, bone = bone_pixels(png)
        assert variance > 100, f"screenshot of {name} is blank (variance {variance:.1f})"
        page("() => window.rigcView.toggle('joint', false)")  # the skeleton overlay off
        page.page.wait_for_timeout(100)
        without = bone_pixels(page.page.screenshot())[1]
        has_bones = any(n["kind"] == "joint" and n["parent"] >= 0
                        for n in running.session.scene["nodes"])
        assert (bone - without > 30) == has_bones, f"{bone} bone-coloured pixels, {without} " \
                                                   "without the skeleton"
        assert page.errors == []
    finally:
        page.close()
        running.stop()


def test_a_slider_is_a_live_set(browser, tmp_path):
    """wrist.rotateX to 90 on arm_wrist_twist: twist_1's world matrix in the page is what
    `rigc pose --set wrist.rotateX=90 --joints` writes."""
    spec = ROOT / "specs" / "arm_wrist_twist.yaml"
    running = served(spec)
    page = Page(browser, running.origin + "/")
    try:
        before = np.array(page("() => window.rigcView.worldMatrix('twist_1')"))
        page("() => window.rigcView.setAttribute('wrist.rotateX', 90)")
        after = np.array(page("() => window.rigcView.worldMatrix('twist_1')"))
        joints = tmp_path / "joints.json"
        code, err = rigc_in_process("pose", spec, "--frame", 1, "--set", "wrist.rotateX=90",
                                    "--joints", joints, "-o", tmp_path / "p.npz")
        assert code == 0, err
        expected = np.array(json.loads(joints.read_text())["twist_1"])
        np.testing.assert_allclose(after, expected, atol=1e-4)
        assert not np.allclose(before, expected, atol=1e-2)
        assert page("() => window.rigcView.setText()") == "--set wrist.rotateX=90"
        page("() => window.rigcView.select('wrist')")
        slider = page.page.locator('input[type=range][data-address="wrist.rotateX"]')
        assert slider.count() == 1 and float(slider.input_value()) == 90
        assert "wrist (joint)" in page("() => window.rigcView.pickText()")
        assert page.errors == []
    finally:
        page.close()
        running.stop()


def test_the_timeline_keys_field_and_play(browser):
    """Arrow keys step one frame, the frame field takes 12.5, play advances at the fps;
    clicking a joint picks it (its name, parent and its channels' sliders)."""
    running = served(ROOT / "specs" / "walk_cycle.yaml")
    page = Page(browser, running.origin + "/")
    try:
        page.page.locator("canvas").click(position={"x": 5, "y": 5})
        page.page.keyboard.press("ArrowRight")
        _wait(page, "window.rigcView.frame() === 2", 3)
        page.page.keyboard.press("ArrowLeft")
        _wait(page, "window.rigcView.frame() === 1", 3)
        page.page.fill("#frame-field", "12.5")
        page.page.press("#frame-field", "Enter")
        _wait(page, "window.rigcView.frame() === 12.5", 3)
        assert page.page.locator("#frame-label").inner_text() == "12.5"
        page.page.click("#play")
        _wait(page, "window.rigcView.frame() >= 16", 5)
        page.page.click("#play")
        x, y = page("() => window.rigcView.screen('knee_L')")
        page.page.mouse.click(x, y)  # picking: a click on the joint's point
        text = page("() => window.rigcView.pickText()")
        assert text.startswith("knee_L (joint)\nparent: hip_L"), text
        assert page.page.locator('input[type=range][data-address="knee_L.rotateZ"]').count()
        assert page.errors == []
    finally:
        page.close()
        running.stop()


def _wait(page: Page, condition: str, seconds: float) -> float:
    start = time.time()
    page.page.wait_for_function(condition, timeout=seconds * 1000)
    return time.time() - start


def test_live_reload_shows_edits_and_located_errors(browser, tmp_path):
    """Edit a copy of arm_fk: the page shows the new pose within 3 s, keeping its frame;
    a broken edit shows rigc's located error and keeps the mesh; the fix clears it."""
    spec = tmp_path / "arm.yaml"
    text = (ROOT / "specs" / "arm_fk.yaml").read_text()
    spec.write_text(text)
    running = served(spec, watch=True)
    page = Page(browser, running.origin + "/")
    try:
        page("() => window.rigcView.setFrame(5)")
        mesh = page("window.rigcView.meshes()")[0]
        before = page.positions(mesh)
        edited = re.sub(r"(name: shoulder[^\n]*translate: \[)([-\d.]+)", lambda m: m.group(1) +
                        str(float(m.group(2)) + 10), text, count=1)
        assert edited != text
        spec.write_text(edited)
        _wait(page, "window.rigcView.version() === 2", 3)
        assert page("window.rigcView.frame()") == 5
        moved = page.positions(mesh)
        np.testing.assert_allclose(moved - before, np.tile([10.0, 0, 0], (len(before), 1)),
                                   atol=1e-3)
        spec.write_text(edited.replace("joints:", "joints: [", 1))
        _wait(page, "window.rigcView.error() !== null", 3)
        error = page("window.rigcView.error()")
        assert re.match(rf"{re.escape(str(spec))}:\d+:\d+: error: ", error), error
        assert page.page.locator("#error").is_visible()
        np.testing.assert_array_equal(page.positions(mesh), moved)  # the last good rig
        spec.write_text(text)
        _wait(page, "window.rigcView.error() === null && window.rigcView.version() === 3", 3)
        np.testing.assert_allclose(page.positions(mesh), before, atol=1e-5)
        assert not page.page.locator("#error").is_visible()
        assert page.errors == []
    finally:
        page.close()
        running.stop()


def test_the_static_report_works_offline_and_matches_the_bake(browser, tmp_path):
    spec = ROOT / "specs" / "creature.yaml"
    report, bake = tmp_path / "review.html", tmp_path / "bake.npz"
    code, err = rigc_in_process("view", spec, "--static", "-o", report, "--frames", "1:24")
    assert code == 0, err
    code, err = rigc_in_process("bake", spec, "--frames", "1:24", "-o", bake)
    assert code == 0, err
    page = Page(browser, report.as_uri(), offline=True)
    try:
        with np.load(bake) as baked:
            for frame in (1, 13, 24):
                page("(f) => window.rigcView.setFrame(f)", frame)
                for mesh in page("window.rigcView.meshes()"):
                    expected = baked[mesh][frame - 1]
                    size = np.ptp(expected, axis=0).max()
                    np.testing.assert_allclose(page.positions(mesh), expected,
                                               atol=1e-5 * size, err_msg=f"{mesh} at {frame}")
        page("() => window.rigcView.setFrame(12.6)")  # a report holds the baked frames only
        assert page("window.rigcView.frame()") == 13
        assert "static report" in page.page.locator("#title").inner_text()
        assert page.errors == []
    finally:
        page.close()
