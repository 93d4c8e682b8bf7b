"""Stopping on SIGINT and SIGTERM with a handler that takes no lock.

``threading.Event.set()`` in a signal handler takes the Event's lock. Python runs a
handler between two bytecodes of the main thread, so a second signal that arrives while
the first handler holds that lock runs the second handler inside the first, and it
waits for the lock forever: the process never ends. A recorder of the suite's "harness
killed outright" test did that (PR_SET_PDEATHSIG's SIGTERM and a second signal at the
harness's death, on a loaded machine) and was left running, an orphan. The handler here
only stores the signal's number; the loops that should stop read ``is_set()``.
"""

from __future__ import annotations

import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalStop:
    """Installs handlers for ``signals`` that ask to stop; ``restore()`` puts the previous
    ones back. ``signum`` is the first signal received, or None."""

    def __init__(self, signals: tuple[int, ...] = STOP_SIGNALS) -> None:
        self.signum: int | None = None
        self._previous = {s: signal.signal(s, self._handle) for s in signals}

    def _handle(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum

    def is_set(self) -> bool:
        return self.signum is not None

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
