"""The harness's view of a running vehicle on Zenoh: simulated time, mode, arming.

Subscribes to ``quad/<id>/truth`` (the simulator's clock) and ``quad/<id>/mode`` (the
companion's mode, armed and landed flags); ``wait_until`` blocks on either changing.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from core import bus


@dataclass(frozen=True)
class ModeState:
    time_s: float
    mode: str
    armed: bool
    landed: bool


class BusWatch:
    def __init__(self, *, connect: list[str], vehicle_id: str) -> None:
        self._session = bus.open_session(connect=connect)
        self._changed = threading.Condition()
        self.sim_time_s = 0.0
        self.truth_count = 0
        self.mode: ModeState | None = None
        self.ever_armed = False
        self._subscribers = [
            self._session.declare_subscriber(bus.telemetry_key(vehicle_id, "truth"), self._truth),
            self._session.declare_subscriber(bus.telemetry_key(vehicle_id, "mode"), self._mode),
        ]

    def _truth(self, sample) -> None:
        try:
            time_us = json.loads(sample.payload.to_bytes())["time_us"]
        except (ValueError, KeyError, TypeError):
            return
        with self._changed:
            self.sim_time_s = max(self.sim_time_s, time_us / 1e6)
            self.truth_count += 1
            self._changed.notify_all()

    def _mode(self, sample) -> None:
        try:
            message = json.loads(sample.payload.to_bytes())
            state = ModeState(
                time_s=message["time_us"] / 1e6,
                mode=str(message["mode"]),
                armed=bool(message["armed"]),
                landed=bool(message["landed"]),
            )
        except (ValueError, KeyError, TypeError):
            return
        with self._changed:
            self.mode = state
            self.ever_armed = self.ever_armed or state.armed
            self._changed.notify_all()

    def on_ground_after_flight(self) -> bool:
        """The vehicle has been armed, and is now on the ground and disarmed."""
        mode = self.mode
        return self.ever_armed and mode is not None and mode.landed and not mode.armed

    def wait_until(self, condition: Callable[[BusWatch], bool], timeout_s: float) -> bool:
        """True once ``condition(self)`` holds, False after ``timeout_s`` of wall time."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while not condition(self):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._changed.wait(min(left, 0.2))
            return True

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._session.close()
