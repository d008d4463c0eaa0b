"""A bake's progress: a rich bar on a terminal (frames done of total, frames/s, time
left, and for parallel bakes the parts done), nothing when piped or quiet.

Frames resumed from an interrupted bake or finished parts count as done but not in the
rate: frames/s is what this run computes (and the time left follows from it).
"""

from __future__ import annotations

import time


class BakeProgress:
    """`with BakeProgress(show, total, name, parts) as bar: bar.advance(n)`.

    `parts`: how many spans workers evaluate (0: none; the parts field is then left
    out); `part_done(frames, counted)` counts one, and its frames unless the workers
    already reported them within the span (`counted`). `console`: a rich Console to draw
    on (tests record one); default: rich's, on stderr."""

    REFRESH = 4  # redraws per second (rich's own timer: the fields age at most 0.25 s)

    def __init__(self, show: bool, total: int, name: str, parts: int = 0, console=None):
        self.show, self.total, self.name, self.parts = show, total, name, parts
        self.console = console
        self.done = self.resumed = self.parts_done = 0
        self.start = time.monotonic()
        self._bar = self._task = None

    def fields(self) -> dict[str, str]:
        """The bar's text fields now: frames, rate, left, parts."""
        elapsed = time.monotonic() - self.start
        computed = self.done - self.resumed
        rate = computed / elapsed if elapsed > 0 and computed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else None
        return {"frames": f"{self.done}/{self.total} frames",
                "rate": f"{rate:,.0f} frames/s" if rate else "- frames/s",
                "left": f"{_clock(left)} left" if left is not None else "- left",
                "parts": f"{self.parts_done}/{self.parts} parts" if self.parts else ""}

    def resume(self, frames: int) -> None:
        """Frames found done before this run (an interrupted output, finished parts)."""
        self.resumed += int(frames)
        self.advance(frames)

    def advance(self, frames: int) -> None:
        self.done += int(frames)
        self._update()

    def part_done(self, frames: int, counted: bool) -> None:
        self.parts_done += 1
        if counted:
            self._update()
        else:
            self.advance(frames)

    def _update(self) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, **self.fields())

    def __enter__(self) -> BakeProgress:
        if self.show:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn

            self._bar = Progress(
                TextColumn("{task.description}"), BarColumn(),
                TextColumn("{task.fields[frames]}"), TextColumn("{task.fields[rate]}"),
                TextColumn("{task.fields[left]}"), TextColumn("{task.fields[parts]}"),
                console=self.console or Console(stderr=True), transient=True,
                refresh_per_second=self.REFRESH)
            self._bar.start()
            self._task = self._bar.add_task(f"baking {self.name}", total=self.total,
                                            **self.fields())
        return self

    def __exit__(self, *exc) -> bool:
        if self._bar is not None:
            self._bar.stop()
        return False


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"
