"""Progress of long batch work: a redrawn bar on a terminal, throttled lines elsewhere."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """``bar.update(done)`` shows ``label [####....] done/total unit, elapsed, ETA``.

    On a terminal the bar is redrawn in place; in a log or CI (``stream`` not a TTY) a
    plain line is written at most every ``every_s`` seconds and at the end, so a log
    holds a few lines instead of one carriage-return line per update. Writes to
    ``stream`` (stderr by default); ``enabled=False`` makes it silent. As a context
    manager it ends the line on exit::

        with ProgressBar(0, "precompute", "speeds") as bar:
            predictor.prepare(jobs=2, progress=bar.progress)
    """

    def __init__(
        self,
        total: int,
        label: str,
        unit: str,
        stream=None,
        enabled: bool = True,
        every_s: float = 10.0,
    ):
        self.total = max(int(total), 1)
        self.label, self.unit = label, unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.every_s = every_s
        self.start = time.perf_counter()
        isatty = getattr(self.stream, "isatty", None)
        self.terminal = bool(isatty and isatty())
        self._last_line = -float("inf")

    def update(self, done: int) -> None:
        """Show ``done`` of ``total``."""
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if not self.terminal and done < self.total and elapsed - self._last_line < self.every_s:
            return
        width = 30
        filled = int(width * done / self.total)
        eta = elapsed / done * (self.total - done) if done else float("nan")
        text = (
            f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} "
            f"{self.unit}, {elapsed:5.0f} s, ETA {eta:5.0f} s"
        )
        if self.terminal:
            self.stream.write(f"\r{text}")
        else:
            self.stream.write(f"{text}\n")
            self._last_line = elapsed
        self.stream.flush()

    def progress(self, done: int, total: int) -> None:
        """A ``progress(done, total)`` callback: show ``done`` of a total known late."""
        self.total = max(int(total), 1)
        self.update(done)

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """End the line (on a terminal)."""
        if self.enabled and self.terminal:
            self.stream.write("\n")
            self.stream.flush()
