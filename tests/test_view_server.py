"""The viewer's server and data without a browser (rigc.view): the security rules of issue
19 over real sockets, the frame blocks against rigc's own evaluation, the guides against
the nodes they name, the session's cache and live reload, and the static report's cap.
The page itself is tested in Chromium: tests/test_view_browser.py (marker `browser`)."""

from __future__ import annotations

import asyncio
import base64
import json
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, rigc_in_process
from tools import require_module

require_module("starlette", "serve the viewer (rigc[view])")
require_module("uvicorn", "serve the viewer (rigc[view])")
require_module("httpx", "talk to the viewer's server")

from rigc.api import load  # noqa: E402
from rigc.errors import SpecError  # noqa: E402
from rigc.view import scene as scenes  # noqa: E402
from rigc.view.report import write_report  # noqa: E402
from rigc.view.server import bind, make_server  # noqa: E402
from rigc.view.session import Session  # noqa: E402

SPECS = ROOT / "specs"


class Running:
    """A viewer server on a free loopback port, in a thread of this process."""

    def __init__(self, spec, watch=False):
        self.session = Session(spec)
        self.sock = bind(0)
        self.port = self.sock.getsockname()[1]
        self.server = make_server(self.session, self.sock, watch=watch)
        self.thread = threading.Thread(
            target=lambda: asyncio.run(self.server.serve(sockets=[self.sock])), daemon=True)
        self.thread.start()
        deadline = time.time() + 20
        while not self.server.started and time.time() < deadline:
            time.sleep(0.02)
        assert self.server.started
        self.origin = f"http://127.0.0.1:{self.port}"

    def raw(self, request_line: str, headers: dict[str, str] | None = None) -> int:
        """Send one HTTP request byte for byte (no client normalises the path); its status."""
        head = {"Host": f"127.0.0.1:{self.port}", "Connection": "close", **(headers or {})}
        text = request_line + "\r\n" + "".join(f"{k}: {v}\r\n" for k, v in head.items()) + "\r\n"
        with socket.create_connection(("127.0.0.1", self.port), timeout=10) as s:
            s.sendall(text.encode("latin-1"))
            reply = s.recv(4096).decode("latin-1")
        return int(reply.split()[1])

    def stop(self):
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture(scope="module")
def arm():
    running = Running(SPECS / "arm_wrist_twist.yaml")
    yield running
    running.stop()


@pytest.mark.parametrize("path", [
    "/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/static/../../pyproject.toml",
    "/static/%2E%2E/server.py", "/static/..%2fserver.py", "/etc/passwd", "//etc/passwd",
    "/static//etc/passwd", "/static/%2fetc%2fpasswd", "/static/vendor/../../session.py",
    "/static/C:\\Windows\\win.ini", "/api/../../pyproject.toml", "/specs/arm_wrist_twist.yaml",
    "/static/server.py", "/static/__init__.py", "/api/nothing",
])
def test_only_the_pages_assets_and_the_specs_data_are_served(arm, path):
    assert arm.raw(f"GET {path} HTTP/1.1") == 404


def test_the_page_and_its_assets_are_served(arm):
    for path in ("/", "/static/viewer.js", "/static/viewer.css", "/static/vendor/three.module.js",
                 "/static/vendor/OrbitControls.js", "/static/vendor/LICENSE", "/api/scene"):
        assert arm.raw(f"GET {path} HTTP/1.1") == 200, path


@pytest.mark.parametrize("host", ["evil.example:80", "127.0.0.1", "localhost", "127.0.0.1:1",
                                  "0.0.0.0:{port}", "[::1]:{port}", ""])
def test_a_foreign_host_header_is_refused(arm, host):
    """DNS rebinding: a hostile name resolving to 127.0.0.1 still sends its own Host."""
    assert arm.raw("GET / HTTP/1.1", {"Host": host.format(port=arm.port)}) == 403
    assert arm.raw("GET / HTTP/1.1", {"Host": f"localhost:{arm.port}"}) == 200


def _post(arm, body: dict, origin: str | None):
    import httpx

    headers = {} if origin is None else {"Origin": origin}
    return httpx.post(f"{arm.origin}/api/frames", json=body, headers=headers, timeout=30)


def test_posts_need_the_pages_own_origin(arm):
    body = {"version": arm.session.version, "sets": {}, "frames": [1]}
    assert _post(arm, body, None).status_code == 403
    assert _post(arm, body, "http://evil.example").status_code == 403
    assert _post(arm, body, f"http://127.0.0.1:{arm.port + 1}").status_code == 403
    ok = _post(arm, body, arm.origin)
    assert ok.status_code == 200
    assert _post(arm, body, f"http://localhost:{arm.port}").status_code == 200
    assert len(ok.content) == 4 * arm.session.scene["layout"]["stride"]


def test_a_websocket_with_a_foreign_origin_is_refused(arm):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    url = f"ws://127.0.0.1:{arm.port}/ws"
    for origin in ("http://evil.example", None):
        with pytest.raises(InvalidStatus) as refused:
            kwargs = {"origin": origin} if origin else {}
            connect(url, open_timeout=10, **kwargs).close()
        assert refused.value.response.status_code == 403
    with connect(url, origin=arm.origin, open_timeout=10) as ws:
        hello = json.loads(ws.recv(timeout=10))
    assert hello == {"type": "hello", "version": arm.session.version, "error": None}


def test_the_server_listens_on_loopback_only(arm):
    assert arm.sock.getsockname()[0] == "127.0.0.1"
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("10.255.255.255", 1))  # no packet is sent: picks the outward address
        address = probe.getsockname()[0]
    except OSError:
        address = None
    finally:
        probe.close()
    if address and not address.startswith("127."):
        with pytest.raises(OSError):
            socket.create_connection((address, arm.port), timeout=2).close()


@pytest.mark.parametrize("body, message", [
    ({"sets": {"wrist.rotateX": "__import__('os')"}, "frames": [1]}, "finite number"),
    ({"sets": {"wrist.rotateX": True}, "frames": [1]}, "finite number"),
    ({"sets": {"nowhere.rotateX": 1}, "frames": [1]}, "unknown attribute 'nowhere.rotateX'"),
    ({"sets": {}, "frames": ["1"]}, "frames must be numbers"),
    ({"sets": {}, "frames": []}, "frames must be a list"),
    ({"sets": {}, "frames": [1e300]}, "beyond frame"),
    ({"sets": [], "frames": [1]}, "sets must map"),
])
def test_request_values_are_numbers_for_known_channels(arm, body, message):
    reply = _post(arm, {"version": arm.session.version, **body}, arm.origin)
    assert reply.status_code == 400
    assert message in reply.text


def test_a_stale_version_is_told_the_current_one(arm):
    reply = _post(arm, {"version": -1, "sets": {}, "frames": [1]}, arm.origin)
    assert reply.status_code == 409 and reply.json() == {"version": arm.session.version}


# -- the data ---------------------------------------------------------------------------
def _unpack(program, plan, block):
    lay = plan.layout
    meshes = {m.name: block[a:a + 3 * m.vertex_count].reshape(-1, 3)
              for m, a in zip(program.meshes, lay.mesh_offsets)}
    n = len(program.rig.skeleton)
    worlds = block[lay.worlds:lay.locals].reshape(n, 4, 4).transpose(0, 2, 1)
    locals_ = block[lay.locals:lay.guides].reshape(n, 4, 4).transpose(0, 2, 1)
    guides = block[lay.guides:].reshape(-1, 3)
    return meshes, worlds, locals_, guides


@pytest.mark.parametrize("name", ["arm_wrist_twist", "leg_ikfk", "simple_muscle"])
def test_frame_blocks_are_rigcs_evaluation_frame_by_frame(name):
    """A batch of frames, as the page asks for it, against one evaluation per frame of a
    second program; world = parent world · local for every node."""
    program, reference = load(SPECS / f"{name}.yaml"), load(SPECS / f"{name}.yaml")
    plan = scenes.plan(program)
    frames = [1.0, 12.0, 12.5]
    blocks = scenes.frame_blocks(program, plan, frames, {})
    assert blocks.dtype == np.float32 and blocks.shape == (3, plan.layout.stride)
    skeleton = program.rig.skeleton
    for f, block in zip(frames, blocks):
        meshes, worlds, locals_, _ = _unpack(program, plan, block)
        one = reference.evaluate([f])
        size = np.ptp(np.concatenate(list(one.meshes.values()))[0], axis=0).max()
        for mesh, points in meshes.items():
            np.testing.assert_allclose(points, one.meshes[mesh][0], atol=1e-6 * size)
        for i, node in enumerate(skeleton.names):
            np.testing.assert_allclose(worlds[i], one.matrices[node][0], atol=1e-5 * size)
            p = skeleton.parents[i]
            parent = one.matrices[skeleton.names[p]][0] if p >= 0 else np.eye(4)
            np.testing.assert_allclose(parent @ locals_[i], one.matrices[node][0],
                                       atol=1e-4 * size)


def test_the_pole_line_runs_from_the_pole_locator_to_the_knee():
    """leg_ikfk: the pole-vector constraint makes the pole the knee_pole locator's world
    position (animated in translateX); the line's other end is the chain's middle joint."""
    program = load(SPECS / "leg_ikfk.yaml")
    plan = scenes.plan(program)
    scene = scenes.scene(program, plan, 1)
    (pole,) = [g for g in scene["guides"] if g["kind"] == "pole"]
    frames = [1.0, 12.0]
    blocks = scenes.frame_blocks(program, plan, frames, {})
    truth = load(SPECS / "leg_ikfk.yaml").evaluate(frames)
    for k, block in enumerate(blocks):
        guides = _unpack(program, plan, block)[3]
        np.testing.assert_allclose(guides[pole["points"][0]],
                                   truth.matrices["knee_pole"][k][:3, 3], atol=1e-4)
        np.testing.assert_allclose(guides[pole["points"][1]],
                                   truth.matrices["knee"][k][:3, 3], atol=1e-4)
    assert not np.allclose(truth.matrices["knee_pole"][0], truth.matrices["knee_pole"][1])


def test_a_sphere_collider_sits_at_its_offset_in_its_nodes_space():
    """hair_strands: a sphere of radius 10.5 at (0, 7, 0) in the head's space."""
    program = load(SPECS / "hair_strands.yaml")
    plan = scenes.plan(program)
    scene = scenes.scene(program, plan, 1)
    (sphere,) = [g for g in scene["guides"] if g["kind"] == "collider"]
    assert sphere["shape"] == "sphere" and sphere["radius"] == 10.5
    block = scenes.frame_blocks(program, plan, [1.0], {})[0]
    head = _unpack(program, plan, block)[1][program.rig.skeleton.index()["head"]]
    expected = head.astype(np.float64) @ np.array([0.0, 7.0, 0.0, 1.0])
    np.testing.assert_allclose(_unpack(program, plan, block)[3][0], expected[:3], atol=1e-4)


def test_the_scene_names_kinds_parents_layers_and_drivers():
    program = load(SPECS / "creature.yaml")
    scene = scenes.scene(program, scenes.plan(program), 3)
    nodes = {n["name"]: n for n in scene["nodes"]}
    names = [n["name"] for n in scene["nodes"]]
    skeleton = program.rig.skeleton
    assert names == skeleton.names and scene["version"] == 3
    assert nodes["knee_L"]["kind"] == "joint" and names[nodes["knee_L"]["parent"]] == "hip_L"
    assert {n["kind"] for n in scene["nodes"]} >= {"joint", "locator", "ikHandle", "muscle"}
    layers = {m["name"]: m["layer"] for m in scene["meshes"]}
    assert layers["bicep_L_mesh"] == "muscle" and layers["torso"] == "mesh"
    faces = np.frombuffer(base64.b64decode(scene["meshes"][0]["faces"]), "<u4").reshape(-1, 3)
    np.testing.assert_array_equal(faces, program.meshes[0].faces)
    channels = {c["address"]: c for c in scene["channels"]}
    driven = channels["elbow_corrective_L.bicep_bulge"]
    assert driven["driver"] and driven["value"] is None
    blend = channels["arm_half_L_orientConstraint.blend"]  # an orient constraint's blend
    assert blend["custom"] and blend["driver"] is None and (blend["min"], blend["max"]) == (0, 1)
    assert channels["knee_L.rotateX"]["custom"] is False
    assert {c["kind"] for c in scene["guides"]} == {"pole", "collider"}


# -- the session --------------------------------------------------------------------------
def test_frames_the_page_has_seen_are_not_evaluated_again(monkeypatch):
    session = Session(SPECS / "arm_fk.yaml")
    calls = []
    real = scenes.frame_blocks
    monkeypatch.setattr(scenes, "frame_blocks",
                        lambda p, plan, frames, sets: calls.append(list(frames)) or
                        real(p, plan, frames, sets))
    _, first = session.frames({}, [1, 2, 3])
    _, again = session.frames({}, [3, 2, 4])
    assert calls == [[2.0, 3.0], [4.0]]  # frame 1, the first on screen, came with the compile
    np.testing.assert_array_equal(again[:2], first[[2, 1]])
    session.frames({"elbow.rotateY": 30}, [1])
    assert calls[-1] == [1.0]  # other --set values: other blocks


def test_a_broken_edit_keeps_the_last_good_rig_and_a_fix_clears_the_error(tmp_path):
    spec = tmp_path / "arm.yaml"
    shutil.copy(SPECS / "arm_fk.yaml", spec)
    session = Session(spec)
    good = session.frames({}, [1])[1]
    text = spec.read_text()
    spec.write_text(text.replace("joints:", "joints: [", 1))
    assert session.reload() is False
    assert re.match(rf"{re.escape(str(spec))}:\d+:\d+: error: ", session.error)
    assert session.version == 1
    np.testing.assert_array_equal(session.frames({}, [1])[1], good)
    spec.write_text(text)
    assert session.reload() is True and session.error is None and session.version == 2


def test_rigc_view_of_a_broken_spec_is_exit_2(tmp_path):
    spec = tmp_path / "bad.yaml"
    spec.write_text("rigc: 1\nname: bad\njoints: [\n")
    code, err = rigc_in_process("view", spec, "--no-browser")
    assert code == 2 and re.search(r"bad\.yaml:\d+:\d+: error: ", err)


def test_report_options_without_static_are_exit_2():
    code, err = rigc_in_process("view", "specs/arm_fk.yaml", "--no-browser", "--frames", "1:3")
    assert code == 2 and "--frames is for --static" in err


def test_a_taken_port_is_exit_2():
    taken = bind(0)
    try:
        code, err = rigc_in_process("view", "specs/arm_fk.yaml", "--no-browser", "--port",
                                    taken.getsockname()[1])
    finally:
        taken.close()
    assert code == 2 and "cannot listen on 127.0.0.1:" in err


def test_ctrl_c_stops_the_server_cleanly(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "rigc.cli", "view", "specs/arm_fk.yaml",
                             "--no-browser"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert url, line + proc.stderr.read()
        import httpx

        assert httpx.get(url.group(0), timeout=10).status_code == 200
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill() if proc.poll() is None else None
    assert proc.returncode == 0, err
    assert "stopped" in out and "Traceback" not in err


# -- the static report ----------------------------------------------------------------------
def test_the_report_embeds_the_bake(tmp_path):
    out = tmp_path / "review.html"
    code, err = rigc_in_process("view", "specs/arm_wrist_twist.yaml", "--static", "-o", out,
                                "--frames", "1:12")
    assert code == 0, err
    code, err = rigc_in_process("bake", "specs/arm_wrist_twist.yaml", "--frames", "1:12",
                                "-o", tmp_path / "bake.npz")
    assert code == 0, err
    html = out.read_text()
    embedded = json.loads(re.search(r'<script id="rigc-data" type="application/json">(.*?)'
                                    r"</script>", html, re.S).group(1))
    raw = base64.b64decode(embedded["data"])
    data = zlib.decompress(raw) if embedded["compressed"] else raw
    stride = embedded["scene"]["layout"]["stride"]
    blocks = np.frombuffer(data, "<f4").reshape(-1, stride)
    baked = np.load(tmp_path / "bake.npz")["arm_skin"]
    assert embedded["frames"] == list(map(float, range(1, 13)))
    np.testing.assert_allclose(blocks[:, :baked.shape[1] * 3].reshape(baked.shape), baked,
                               atol=1e-5 * np.ptp(baked[0], axis=0).max())
    assert "https://" not in html.split("<!-- three.js")[0] and "src=\"http" not in html


def test_a_report_over_the_cap_is_refused_saying_how_many_frames_fit(tmp_path):
    """The cap is set halfway through the full report's frame data: refused (exit 2, no
    file), and the number of frames it names does fit under the same cap."""
    full = tmp_path / "full.html"
    assert rigc_in_process("view", "specs/arm_wrist_twist.yaml", "--static", "-o", full)[0] == 0
    data = len(re.search(r'"data": "([^"]*)"', full.read_text()).group(1))
    cap = (full.stat().st_size - data / 2) / 1e6
    out = tmp_path / "review.html"
    code, err = rigc_in_process("view", "specs/arm_wrist_twist.yaml", "--static", "-o", out,
                                "--max-size", f"{cap:.6f}")
    assert code == 2, err
    fit = int(re.search(r"(\d+) frames would fit", err).group(1))
    assert "MB limit (--max-size)" in err and not out.exists()
    assert 0 < fit < 48
    code, err = rigc_in_process("view", "specs/arm_wrist_twist.yaml", "--static", "-o", out,
                                "--max-size", f"{cap:.6f}", "--frames", f"1:{fit}")
    assert code == 0, err
    assert out.stat().st_size <= cap * 1e6


def test_write_report_refuses_a_non_html_output(tmp_path):
    with pytest.raises(SpecError, match="must end in .html"):
        write_report(SPECS / "arm_fk.yaml", tmp_path / "x.obj")


def test_command_line_sets_apply_under_the_pages_own():
    """`rigc view --set wrist.rotateX=90`: every block has it unless the page sets the same
    channel itself; the scene tells the page (baseSets)."""
    spec = SPECS / "arm_wrist_twist.yaml"
    session = Session(spec, {"wrist.rotateX": 90.0})
    assert session.scene["baseSets"] == {"wrist.rotateX": 90.0}
    twist = session.program.rig.skeleton.index()["twist_1"]
    lay = session.plan.layout

    def world(block):
        return block[lay.worlds + 16 * twist:lay.worlds + 16 * twist + 16].reshape(4, 4).T

    for page_sets, value in (({}, 90.0), ({"wrist.rotateX": -30.0}, -30.0)):
        block = session.frames(page_sets, [1])[1][0]
        truth = load(spec).evaluate([1], {"wrist.rotateX": value}).matrices["twist_1"][0]
        np.testing.assert_allclose(world(block), truth, atol=1e-4)
    with pytest.raises(SpecError, match="outside|unknown"):
        Session(spec, {"wrist.nothing": 1.0})


def test_the_vendored_three_js_is_the_pinned_release_unchanged():
    """rigc/view/static/vendor/VERSION.txt names the release and the files' sha256."""
    import hashlib

    vendor = ROOT / "rigc" / "view" / "static" / "vendor"
    note = (vendor / "VERSION.txt").read_text()
    assert "three 0.170.0" in note and "const REVISION = '170';" in (
        vendor / "three.module.js").read_text()
    for name in ("three.module.js", "OrbitControls.js"):
        digest = hashlib.sha256((vendor / name).read_bytes()).hexdigest()
        assert f"{digest}  {name}" in note
    assert "MIT License" in (vendor / "LICENSE").read_text()
