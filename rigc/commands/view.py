"""`rigc view SPEC`: the live viewer in the browser, or a static HTML report (rigc.view)."""

from __future__ import annotations

import click

from rigc.commands.guard import guard
from rigc.errors import Mark, SpecError


def _require_server() -> None:
    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
        import watchfiles  # noqa: F401
    except ImportError as exc:
        raise SpecError(f"the viewer needs {exc.name}: pip install 'rigc[view]'",
                        Mark("view")) from None


@click.command()
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="Port on 127.0.0.1 to serve on (0: a free one).")
@click.option("--no-browser", is_flag=True, help="Print the URL only; do not open a browser.")
@click.option("--set", "sets", multiple=True, metavar="NODE.ATTR=VALUE",
              help="Start with an attribute's base value overridden (repeatable); the page's "
                   "sliders add their own.")
@click.option("--static", "static", is_flag=True,
              help="Write one self-contained HTML report of the baked frames instead of "
                   "serving (opens from disk with no rigc and no network).")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="--static: the HTML file to write (default out/<stem>.html).")
@click.option("--frames", "frame_range", default=None, metavar="A:B",
              help="--static: frames to bake into the report, both ends included (default: "
                   "the spec's range).")
@click.option("--max-size", type=click.FloatRange(min=0, min_open=True), default=200.0,
              show_default=True, metavar="MB",
              help="--static: refuse (exit 2) a report larger than this many megabytes, "
                   "saying how many frames would fit.")
@guard
def view(spec, port, no_browser, sets, static, output, frame_range, max_size) -> None:
    """Show SPEC in the browser: meshes, skeleton, handles, timeline and attribute sliders,
    recompiled and updated whenever the spec or a file it reads is saved.

    The server listens on 127.0.0.1 only and stops on Ctrl-C. With --static, write
    a self-contained HTML report instead."""
    from pathlib import Path

    from rigc.commands.options import parse_sets

    overrides = parse_sets(sets)
    if static:
        from rigc.view.report import write_report

        out = Path(output or Path("out") / (Path(spec).stem + ".html"))
        frames = write_report(spec, out, frame_range, overrides, max_bytes=int(max_size * 1e6))
        click.echo(f"wrote {out} ({frames} frames)")
        return
    for option, given in (("-o", output), ("--frames", frame_range)):
        if given is not None:
            raise SpecError(f"{option} is for --static reports", Mark(option))
    _require_server()
    from rigc.view.server import bind, serve
    from rigc.view.session import Session

    session = Session(spec, overrides)
    sock = bind(port)
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"

    def ready() -> None:
        click.echo(f"rigc view: {session.scene['name']} at {url} (Ctrl-C to stop)")
        if not no_browser:
            import webbrowser

            webbrowser.open(url)

    try:
        serve(session, sock, on_ready=ready)
    except KeyboardInterrupt:  # uvicorn shut down gracefully, then re-raised the Ctrl-C
        pass
    click.echo("stopped")
