"""The viewer's local web server: starlette (routing, WebSocket) served by uvicorn, with
watchfiles pushing a recompile when the spec or any file it reads is saved.

What it serves, and nothing else (any other path is a 404, whatever `..`, `%2e%2e` or
absolute-path spelling it uses: paths are looked up in a fixed table, never joined onto
a folder):

* `GET /` — the page; `GET /static/<file>` — the page's own assets (rigc/view/static,
  listed once at start-up);
* `GET /api/scene` — the scene JSON of the last good compile (rigc.view.scene);
* `POST /api/frames` — body `{"version": V, "sets": {"node.attr": x}, "frames": [f, ...]}`,
  answered with the frame blocks as little-endian float32 (F × stride), the compile
  version in the `X-Rigc-Version` header (409 if the page's version is stale);
* `WS /ws` — pushes `{"type": "reload", "version": V}` after a good recompile and
  `{"type": "error", "message": "file:line:col: error: ..."}` after a broken one.

Guards (a web page in the same browser must not drive the server): the socket binds to
127.0.0.1 only; every request's Host header must be `127.0.0.1:PORT` or `localhost:PORT`
(DNS rebinding); POSTs and WebSocket upgrades must carry an Origin that is the page's own.
Request bodies are JSON numbers checked by the Session; nothing sent is executed.
"""

from __future__ import annotations

import asyncio
import json
import socket
from pathlib import Path

from rigc.errors import RigcError
from rigc.view.session import Session

STATIC = Path(__file__).resolve().parent / "static"
MAX_BODY = 1 << 20  # bytes of a POST body
LOOPBACK = "127.0.0.1"


def static_table() -> dict[str, Path]:
    """URL path under /static/ -> file, for every asset shipped in rigc/view/static."""
    return {p.relative_to(STATIC).as_posix(): p for p in sorted(STATIC.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts}


def bind(port: int = 0) -> socket.socket:
    """A listening TCP socket on the loopback address (port 0: a free one)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    # small replies at once (accepted sockets inherit it): no 40 ms delayed-ACK stall
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        sock.bind((LOOPBACK, port))
    except OSError as exc:
        sock.close()
        from rigc.errors import Mark, SpecError

        raise SpecError(f"cannot listen on {LOOPBACK}:{port}: {exc.strerror}",
                        Mark("--port")) from None
    sock.listen(64)
    sock.setblocking(False)
    return sock


class Hub:
    """The open WebSockets, for pushing reload and error messages to every page."""

    def __init__(self):
        self.sockets: set = set()

    async def send(self, message: dict) -> None:
        text = json.dumps(message)
        for ws in list(self.sockets):
            try:
                await ws.send_text(text)
            except Exception:  # a page that went away mid-send
                self.sockets.discard(ws)


class Guard:
    """ASGI middleware: Host header, Origin on POST and WebSocket, and no `..` paths."""

    def __init__(self, app, port: int):
        self.app = app
        self.hosts = {f"{LOOPBACK}:{port}", f"localhost:{port}"}
        self.origins = {f"http://{h}" for h in self.hosts}

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        raw = scope.get("raw_path") or scope["path"].encode()
        status = None
        if headers.get("host") not in self.hosts:
            status = 403
        elif (scope["type"] == "websocket" or scope.get("method") == "POST") \
                and headers.get("origin") not in self.origins:
            status = 403
        elif b".." in raw or b"%2e" in raw.lower() or b"//" in raw or b"\\" in raw:
            status = 404
        if status is None:
            return await self.app(scope, receive, send)
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008})
            return
        body = b"forbidden" if status == 403 else b"not found"
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"text/plain"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


def build_app(session: Session, port: int, watch: bool = True):
    """The starlette application for `session`, guarded for `port`."""
    from starlette.applications import Starlette
    from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    assets = static_table()
    hub = Hub()
    types = {".js": "text/javascript", ".css": "text/css", ".html": "text/html",
             "LICENSE": "text/plain"}

    def kind(path: Path) -> str:
        return types.get(path.suffix, types.get(path.name, "application/octet-stream"))

    async def index(request):
        return FileResponse(assets["index.html"], media_type="text/html",
                            headers={"Cache-Control": "no-store"})

    async def static(request):
        path = assets.get(request.path_params["name"])
        if path is None:
            return PlainTextResponse("not found", status_code=404)
        return FileResponse(path, media_type=kind(path), headers={"Cache-Control": "no-store"})

    async def scene(request):
        return JSONResponse({**session.scene, "error": session.error})

    async def frames(request):
        body = await request.body()
        if len(body) > MAX_BODY:
            return PlainTextResponse("request too large", status_code=413)
        try:
            data = json.loads(body)
            if not isinstance(data, dict):
                raise ValueError
        except ValueError:
            return PlainTextResponse("body must be a JSON object", status_code=400)
        if data.get("version") != session.version:
            return JSONResponse({"version": session.version}, status_code=409)
        try:
            version, blocks = await asyncio.to_thread(session.frames, data.get("sets", {}),
                                                      data.get("frames"))
        except RigcError as exc:
            return PlainTextResponse(exc.format(), status_code=400)
        return Response(blocks.astype("<f4").tobytes(), media_type="application/octet-stream",
                        headers={"X-Rigc-Version": str(version), "Cache-Control": "no-store"})

    async def events(ws):
        await ws.accept()
        hub.sockets.add(ws)
        try:
            await ws.send_text(json.dumps({"type": "hello", "version": session.version,
                                           "error": session.error}))
            while True:
                await ws.receive_text()  # the page sends nothing that matters; keep alive
        except WebSocketDisconnect:
            pass
        finally:
            hub.sockets.discard(ws)

    async def watcher(stop: asyncio.Event):
        from watchfiles import awatch

        while not stop.is_set():
            files = session.watched()
            folders = sorted({str(f.parent) for f in files})
            async for changes in awatch(*folders, stop_event=stop, debounce=60, step=20,
                                        recursive=False):
                if not any(Path(p).resolve() in files for _, p in changes):
                    continue
                changed = await asyncio.to_thread(session.reload)
                if changed:
                    await hub.send({"type": "reload", "version": session.version})
                else:
                    await hub.send({"type": "error", "message": session.error})
                if session.watched() != files:
                    break  # the spec reads other files now: watch those

    from contextlib import asynccontextmanager

    @asynccontextmanager
    async def lifespan(app):
        stop = asyncio.Event()
        task = asyncio.create_task(watcher(stop)) if watch else None
        try:
            yield
        finally:
            stop.set()
            for ws in list(hub.sockets):
                try:
                    await ws.close()
                except Exception:
                    pass
            if task is not None:
                task.cancel()
                try:
                    await task
                except (asyncio.CancelledError, Exception):
                    pass

    app = Starlette(routes=[
        Route("/", index),
        Route("/static/{name:path}", static),
        Route("/api/scene", scene),
        Route("/api/frames", frames, methods=["POST"]),
        WebSocketRoute("/ws", events),
    ], lifespan=lifespan)
    return Guard(app, port)


def make_server(session: Session, sock: socket.socket, watch: bool = True):
    """A uvicorn server for `session` on the bound socket `sock` (run it with
    `server.serve(sockets=[sock])`; set `server.should_exit` to stop it)."""
    import uvicorn

    port = sock.getsockname()[1]
    config = uvicorn.Config(build_app(session, port, watch), log_level="warning",
                            lifespan="on", timeout_graceful_shutdown=2, ws_ping_interval=None)
    return uvicorn.Server(config)


def serve(session: Session, sock: socket.socket, on_ready=None) -> None:
    """Serve until Ctrl-C (uvicorn handles the signal and shuts down gracefully);
    `on_ready()` runs once the server accepts connections."""
    asyncio.run(_serve(make_server(session, sock), sock, on_ready))


async def _serve(server, sock, on_ready) -> None:
    task = asyncio.create_task(server.serve(sockets=[sock]))
    while not server.started and not task.done():
        await asyncio.sleep(0.02)
    if on_ready is not None and server.started:
        on_ready()
    await task
