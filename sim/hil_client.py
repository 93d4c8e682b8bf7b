"""A minimal HIL peer: holds fixed pulse widths and answers the sensor steps.

For tests and benchmarks of the simulator alone (the companion is the real peer). With
`answer_period_us` it announces that period in its hello and answers as the companion
does in the batched lockstep (companion/vehicle_link.py): a sample at or past its last
answer + the period; without, every sample.
"""

from __future__ import annotations

import select
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from sim.link import ARMED_FLAG


class HilClient:
    def __init__(
        self,
        sim_addr: tuple[str, int],
        *,
        system_id: int = 1,
        component_id: int = 1,
        answer_period_us: int | None = None,
    ):
        self.sim_addr = sim_addr
        self.answer_period_us = answer_period_us
        self._last_answered_us: int | None = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self.sensor_bytes: list[bytes] = []  # raw datagrams as received

    def hello(self) -> None:
        hb = self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                       0, 0, mavlink.MAV_STATE_STANDBY)  # fmt: skip
        data = hb.pack(self.mav)
        if self.answer_period_us is not None:
            data += self.mav.message_interval_encode(
                mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS, self.answer_period_us
            ).pack(self.mav)
        self.sock.sendto(data, self.sim_addr)

    def actuators(self, time_us: int, controls: list[float], *, armed: bool = True) -> None:
        msg = self.mav.hil_actuator_controls_encode(
            time_us, list(controls) + [0.0] * (16 - len(controls)),
            ARMED_FLAG if armed else 0, 1,
        )  # fmt: skip
        self.sock.sendto(msg.pack(self.mav), self.sim_addr)
        self._last_answered_us = time_us

    def due(self, time_us: int) -> bool:
        """Whether the sample at `time_us` is answered."""
        last, period = self._last_answered_us, self.answer_period_us
        return period is None or last is None or time_us >= last + period

    def receive(self, timeout_s: float = 2.0, *, keep: bool = False) -> list:
        """Messages of the next datagram, or [] after `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self.sock], [], [], max(0.0, left))
            if not ready:
                return []
            data, _ = self.sock.recvfrom(65535)
            if keep:
                self.sensor_bytes.append(data)
            msgs = self._rx.parse_buffer(data) or []
            if msgs:
                return msgs

    def lockstep(self, steps: int, controls: list[float], *, keep: bool = False) -> list:
        """Answer `steps` sensor steps with `controls`; returns the HIL_SENSOR messages."""
        sensors = []
        while len(sensors) < steps:
            msgs = self.receive(keep=keep)
            if not msgs:
                raise TimeoutError(f"no sensor step from the simulator after {len(sensors)}")
            for m in msgs:
                if m.get_type() == "HIL_SENSOR":
                    sensors.append(m)
                    if self.due(m.time_usec):
                        self.actuators(m.time_usec, controls)
        return sensors

    def close(self) -> None:
        self.sock.close()
