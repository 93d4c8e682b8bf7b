"""core.stopping.SignalStop: SIGINT/SIGTERM ask to stop, and the handler takes no lock
(an Event.set() handler deadlocked a recorder when a second signal came during it)."""

from __future__ import annotations

import signal
import sys
import threading

from core.stopping import SignalStop


def _locks_taken(handler) -> list[str]:
    """The lock methods a call of ``handler(SIGTERM, None)`` calls (sys.setprofile)."""
    taken = []

    def profile(frame, event, arg):
        if event == "c_call" and type(getattr(arg, "__self__", None)).__name__ in (
            "lock", "RLock", "_RLock"):  # fmt: skip
            taken.append(f"{type(arg.__self__).__name__}.{arg.__name__}")

    sys.setprofile(profile)
    try:
        handler(signal.SIGTERM, None)
    finally:
        sys.setprofile(None)
    return taken


def test_sigterm_asks_to_stop_and_restore_puts_the_previous_handlers_back():
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    stop = SignalStop()
    try:
        assert not stop.is_set()
        signal.raise_signal(signal.SIGTERM)
        signal.raise_signal(signal.SIGINT)  # a second one does not change the first
        assert stop.is_set() and stop.signum == signal.SIGTERM
    finally:
        stop.restore()
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_the_handler_takes_no_lock_where_an_event_handler_does():
    stop = SignalStop()
    stop.restore()
    assert _locks_taken(stop._handle) == []
    event = threading.Event()
    assert _locks_taken(lambda *_: event.set())  # what the recorder's handler was
