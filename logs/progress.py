"""A progress bar on standard error for the long commands (report, replay, tune).

Nothing is drawn during the first ``delay_s`` (1 s): a command that finishes sooner
prints nothing. It is drawn only on a terminal unless ``force``; redrawn at most 10
times a second; ``close()`` ends the line if anything was drawn.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    def __init__(
        self,
        label: str,
        *,
        stream: TextIO | None = None,
        delay_s: float = 1.0,
        force: bool = False,
        clock=time.monotonic,
    ) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.delay_s = delay_s
        self.clock = clock
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = force or bool(isatty and isatty())
        self._start = clock()
        self._last_draw = -1.0
        self._stage = ""
        self._fraction = 0.0
        self.drawn = False

    def stage(self, name: str) -> None:
        """Name what is being done now (shown after the label)."""
        self._stage = name
        self._draw()

    def update(self, done: float, total: float) -> None:
        """``done`` of ``total`` of the current stage."""
        self._fraction = 0.0 if total <= 0 else min(1.0, max(0.0, done / total))
        self._draw()

    def _draw(self, final: bool = False) -> None:
        if not self.enabled:
            return
        now = self.clock()
        if now - self._start < self.delay_s or (not final and now - self._last_draw < 0.1):
            return
        self._last_draw = now
        width = 30
        filled = int(round(self._fraction * width))
        bar = "#" * filled + "-" * (width - filled)
        text = f"\r{self.label} [{bar}] {100 * self._fraction:5.1f}% {self._stage[:40]:<40}"
        self.stream.write(text)
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self._draw(final=True)
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
