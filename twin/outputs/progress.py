"""Progress of long commands on stderr: a bar redrawn in place on a terminal, a plain line at
every tenth of the work when stderr is not a terminal (a CI log), nothing when quiet."""

from __future__ import annotations

import sys
import time
from typing import IO, Any


class Progress:
    """`update(done, note)` as work finishes; `close()` ends the bar's line."""

    #: A terminal's bar is redrawn at most this often (s).
    REDRAW_S = 0.2

    def __init__(self, total: int, label: str, quiet: bool = False,
                 stream: IO[str] | None = None, start: float | None = None) -> None:  # fmt: skip
        self.total = max(int(total), 1)
        self.label = label
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_draw = 0.0
        self._next_tenth = 1
        self._start = time.monotonic() if start is None else start
        self._drawn = False

    def update(self, done: int, note: str = "") -> None:
        if self.quiet:
            return
        fraction = min(done / self.total, 1.0)
        elapsed = time.monotonic() - self._start
        if self.tty:
            now = time.monotonic()
            if now - self._last_draw < self.REDRAW_S and done < self.total:
                return
            self._last_draw = now
            filled = round(30 * fraction)
            self.stream.write(
                f"\r  {self.label} [{'#' * filled}{'.' * (30 - filled)}] {done}/{self.total} "
                f"{elapsed:5.1f} s {note:<30.30}"
            )
            self._drawn = True
        elif fraction * 10 >= self._next_tenth:
            self._next_tenth = int(fraction * 10) + 1
            self.stream.write(
                f"  {self.label}: {done}/{self.total} ({fraction:.0%}) after {elapsed:.1f} s"
                f"{f'; {note}' if note else ''}\n"
            )
        self.stream.flush()

    def close(self) -> None:
        if self._drawn and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


class ProgressSink:
    """A run's samples as progress (a `twin.engine.loop.BlockSink`)."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.samples = 0

    def write_block(self, block: dict[str, Any]) -> None:
        self.samples += len(block["time_s"])
        self.progress.update(self.samples, f"t = {float(block['time_s'][-1]):.3f} s")


class Bar:
    """A progress callback ``(done, total, note="")`` for work whose total is known as it
    starts (a sweep's batches, a study's cases): one `Progress` per batch."""

    def __init__(self, label: str, quiet: bool = False) -> None:
        self.label, self.quiet = label, quiet
        self._current: Progress | None = None
        self._start = time.monotonic()  # the work began before its first result

    def __call__(self, done: int, total: int, note: str = "") -> None:
        if self._current is None or self._current.total != max(total, 1):
            self._current = Progress(total, self.label, self.quiet, start=self._start)
        self._current.update(done, note)
        if done >= total:
            self._current.close()
            self._current = None
