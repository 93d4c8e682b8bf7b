"""Progress of a transfer: a bar redrawn in place on a terminal, plain lines otherwise."""

from __future__ import annotations

import sys
from typing import TextIO

BAR_WIDTH = 30
PLAIN_STEPS = 4  # off a terminal: a line at each quarter (and the last)


class Progress:
    """`progress(done, total)` for upload_mission/download_mission; writes to `stream`
    (stderr by default, so that what a command prints on stdout stays clean)."""

    def __init__(self, what: str, stream: TextIO | None = None, tty: bool | None = None) -> None:
        self.what = what
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self._last_step = -1

    def __call__(self, done: int, total: int) -> None:
        if total <= 0:
            return
        fraction = min(1.0, done / total)
        if self.tty:
            filled = round(fraction * BAR_WIDTH)
            bar = "#" * filled + "-" * (BAR_WIDTH - filled)
            end = "\n" if done >= total else ""
            self.stream.write(f"\r{self.what} [{bar}] {done}/{total}{end}")
        else:
            step = int(fraction * PLAIN_STEPS)
            if step == self._last_step:
                return
            self._last_step = step
            self.stream.write(f"{self.what}: {done}/{total} items\n")
        self.stream.flush()
