"""The companion's side of the simulator's MAVLink HIL interface (PX4 simulator API).

In: HIL_SENSOR (the clock: one pipeline step per sample), HIL_GPS, DISTANCE_SENSOR.
Out: HIL_ACTUATOR_CONTROLS stamped with the sensor time it answers, motors 1..4 as a
fraction of the pulse range, the armed flag in `mode`, lockstep flag set.
HIL_STATE_QUATERNION (truth) is ignored: the flight stack never sees truth.

Batched lockstep (docs/SITL.md): with `answer_period_us`, the hello carries a
MESSAGE_INTERVAL saying that HIL_ACTUATOR_CONTROLS comes every `answer_period_us` of
sensor time (the control period), and only these samples are answered: a control step,
and any sample at or past the last answer + the period (the simulator waits exactly
there, and streams the samples between). The pulses change only at control steps, so
the simulator flies the same commands as when every sample is answered. Without it
(the per-sample lockstep) every sample is answered and no period is announced.

MAVLink's scaled integers (1e-7 deg, mm, cm/s, cdeg) are converted by `core.mavlink`.
"""

from __future__ import annotations

import math
import socket
from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from core.mavlink import cdeg_to_deg, cm_to_m, e7_to_deg, mm_to_m

ARMED_FLAG = 128
LOCKSTEP_FLAG = 1
SENSOR_IDS = frozenset((
    mavlink.MAVLINK_MSG_ID_HIL_SENSOR,
    mavlink.MAVLINK_MSG_ID_HIL_GPS,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR,
))  # fmt: skip


@dataclass(frozen=True, slots=True)
class ImuSample:
    time_us: int
    gyro_rad_s: tuple[float, float, float]
    accel_mps2: tuple[float, float, float]
    mag_gauss: tuple[float, float, float]
    baro_alt_m: float
    baro_pressure_hpa: float


@dataclass(frozen=True, slots=True)
class GpsReading:
    time_us: int
    fix_type: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    speed_mps: float
    course_deg: float | None  # None: unknown (cog 65535)
    eph_m: float
    epv_m: float
    satellites: int


@dataclass(frozen=True, slots=True)
class SonarReading:
    time_us: int
    range_m: float | None  # None: nothing in range
    min_m: float
    max_m: float


def parse_udp_url(url: str, want: str) -> tuple[str, int]:
    scheme, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if scheme != want or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{url!r}: expected {want}:HOST:PORT")
    return host, int(port)


class VehicleLink:
    """UDP link to the simulator: `receive()` returns new sensor data, `send()` answers."""

    def __init__(
        self,
        sim_url: str,
        *,
        pulse_min_ms: float = 0.9,
        pulse_max_ms: float = 2.0,
        answer_period_us: int | None = None,
    ):
        if answer_period_us is not None and answer_period_us <= 0:
            raise ValueError(f"answer_period_us must be > 0, got {answer_period_us!r}")
        self.answer_period_us = answer_period_us  # None: answer every sample
        self.sim_addr = parse_udp_url(sim_url, "udpout")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if self.sim_addr[0].startswith("127.") else "0.0.0.0", 0))
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self._pulse_min, self._pulse_span = pulse_min_ms, pulse_max_ms - pulse_min_ms
        self.last_time_us = -1
        self.stats: Counter[str] = Counter()
        self._last_out: bytes | None = None
        self._last_answered_us = -1

    def fileno(self) -> int:
        return self.sock.fileno()

    def hello(self) -> None:
        """Tell the simulator where we are (it answers whoever talks first)."""
        hb = self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR,
                                       mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                       mavlink.MAV_STATE_BOOT)  # fmt: skip
        data = hb.pack(self.mav)
        if self.answer_period_us is not None:
            data += self.mav.message_interval_encode(
                mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS, self.answer_period_us
            ).pack(self.mav)
        self.sock.sendto(data, self.sim_addr)

    def receive(self) -> list[tuple[ImuSample, GpsReading | None, SonarReading | None]]:
        """Every new step waiting on the socket, oldest first; never blocks.

        A step sent again by the simulator (its answer was late) is answered again with
        the same actuator bytes and not run twice."""
        steps = []
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, InterruptedError):
                return steps
            except OSError:
                self.stats["socket errors"] += 1
                return steps
            msgs = self._wanted(data)
            if msgs is None:  # not a clean run of frames: the forgiving parser
                try:
                    msgs = self._rx.parse_buffer(data) or []
                except Exception:  # pymavlink raises assorted errors on garbage
                    self.stats["malformed"] += 1
                    continue
            imu = gps = sonar = None
            for m in msgs:
                kind = m.get_type()
                if kind == "HIL_SENSOR":
                    imu = ImuSample(m.time_usec, (m.xgyro, m.ygyro, m.zgyro),
                                    (m.xacc, m.yacc, m.zacc), (m.xmag, m.ymag, m.zmag),
                                    m.pressure_alt, m.abs_pressure)  # fmt: skip
                elif kind == "HIL_GPS":
                    gps = GpsReading(
                        m.time_usec, m.fix_type, e7_to_deg(m.lat), e7_to_deg(m.lon),
                        mm_to_m(m.alt), (cm_to_m(m.vn), cm_to_m(m.ve), cm_to_m(m.vd)),
                        cm_to_m(m.vel), cdeg_to_deg(m.cog), cm_to_m(m.eph), cm_to_m(m.epv),
                        m.satellites_visible,
                    )  # fmt: skip
                elif kind == "DISTANCE_SENSOR":
                    valid = m.min_distance <= m.current_distance <= m.max_distance
                    sonar = SonarReading(
                        m.time_boot_ms * 1000,
                        cm_to_m(m.current_distance) if valid else None,
                        cm_to_m(m.min_distance),
                        cm_to_m(m.max_distance),
                    )
                elif kind == "BAD_DATA":
                    self.stats["malformed"] += 1
            if imu is None:
                continue
            if imu.time_us <= self.last_time_us:
                self.stats["repeated steps"] += 1
                # Sent again: our answer was late or lost. Batched, the last answer is
                # what the simulator waits for, whichever sample it answered.
                again = imu.time_us == self._last_answered_us or self.answer_period_us
                if again and self._last_out is not None:
                    self.sock.sendto(self._last_out, self.sim_addr)
                continue
            if not all(math.isfinite(v) for v in (*imu.gyro_rad_s, *imu.accel_mps2)):
                self.stats["non-finite imu"] += 1
            self.last_time_us = imu.time_us
            steps.append((imu, gps, sonar))

    def answer_due(self, time_us: int, *, control: bool) -> bool:
        """Whether the sample at `time_us` is answered (`control`: the controller ran)."""
        period = self.answer_period_us
        return period is None or control or time_us >= self._last_answered_us + period

    def _wanted(self, data: bytes) -> list | None:
        """The sensor messages of a datagram of whole MAVLink frames, decoded (CRC checked)
        by pymavlink; the rest (truth, heartbeats) skipped undecoded. None when the
        datagram is not such a run of frames, or a frame does not decode."""
        msgs = []
        i, n = 0, len(data)
        while i < n:
            magic = data[i]
            if magic == 0xFD and i + 10 <= n:  # MAVLink 2: 10-byte header, 2 CRC, 13 signature
                end = i + 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
                msg_id = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            elif magic == 0xFE and i + 6 <= n:  # MAVLink 1: 6-byte header, 2 CRC
                end = i + 8 + data[i + 1]
                msg_id = data[i + 5]
            else:
                return None
            if end > n:
                return None
            if msg_id in SENSOR_IDS:
                try:
                    msgs.append(self._rx.decode(bytearray(data[i:end])))
                except Exception:  # noqa: BLE001 - pymavlink's MAVError and struct errors
                    return None
            i = end
        return msgs

    def send(self, time_us: int, pulse_ms: tuple[float, ...] | None) -> None:
        """Answer the step at `time_us` with four pulse widths (None: motors stopped)."""
        if pulse_ms is None:
            controls, mode = [0.0] * 4, 0
        else:
            controls = [
                min(1.0, max(0.0, (p - self._pulse_min) / self._pulse_span)) for p in pulse_ms
            ]
            mode = ARMED_FLAG
        msg = self.mav.hil_actuator_controls_encode(
            time_us, controls + [0.0] * 12, mode, LOCKSTEP_FLAG
        )
        self._last_out = msg.pack(self.mav)
        self._last_answered_us = time_us
        try:
            self.sock.sendto(self._last_out, self.sim_addr)
        except OSError:
            self.stats["send errors"] += 1

    def close(self) -> None:
        self.sock.close()
