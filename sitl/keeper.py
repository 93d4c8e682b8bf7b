"""A ground station that stays: heartbeats at 1 Hz and notes how the mission ends.

Started by the harness when ``quad-gcs fly`` has stopped following the flight (it exits
when the vehicle leaves AUTO, for example to hold through a GPS loss), so that the
vehicle keeps a live ground-station link, as it would with a person at the ground
station, and so that the harness can tell whether the vehicle finished the mission:
MISSION_CURRENT with mission_state COMPLETE, then on the ground (EXTENDED_SYS_STATE)
and disarmed (HEARTBEAT). It goes through the same relay as ``fly``, so it suffers the
same link faults, and signs with the harness's key when there is one (an unsigned
heartbeat does not hold off a signed vehicle's ground-station failsafe).
"""

from __future__ import annotations

import threading
import time

from core.signing import SigningKey
from gcs.link import Link

MISSION_STATE_COMPLETE = 5
LANDED_ON_GROUND = 1


class LinkKeeper:
    def __init__(
        self, *, url: str, sysid: int | None = None, key: SigningKey | None = None
    ) -> None:
        self._link = Link(url=url, sysid=sysid, timeout_s=10.0, key=key)
        self.mission_complete = False
        self.landed: bool | None = None
        self.armed: bool | None = None
        self.mode: str | None = None
        self.messages = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="link-keeper", daemon=True)

    def start(self) -> LinkKeeper:
        self._link.send_heartbeat()
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._link.receive(time.monotonic() + 0.2)
            if msg is None:
                continue
            self.messages += 1
            kind = msg.get_type()
            if kind == "MISSION_CURRENT":
                if getattr(msg, "mission_state", 0) == MISSION_STATE_COMPLETE:
                    self.mission_complete = True
            elif kind == "EXTENDED_SYS_STATE":
                self.landed = msg.landed_state == LANDED_ON_GROUND
            elif kind == "HEARTBEAT":
                self.armed = self._link.armed
                self.mode = self._link.mode

    def finished(self) -> bool:
        """The vehicle says: mission complete, on the ground, disarmed."""
        return self.mission_complete and self.landed is True and self.armed is False

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._link.close()
