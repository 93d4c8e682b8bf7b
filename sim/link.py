"""The simulator's MAVLink HIL interface, modelled on PX4's simulator API.

Out (simulator -> flight stack): HIL_SENSOR every IMU step, HIL_GPS at the GPS rate,
DISTANCE_SENSOR for the sonar, HIL_STATE_QUATERNION as truth, HEARTBEAT at 1 Hz.
In: HIL_ACTUATOR_CONTROLS. controls[0..3] are motors 1..4 as a fraction 0..1 of the
pulse range, pulse_ms = 0.9 + 1.1 * control; without the armed flag (mode & 128) the
motors are stopped.

Clocks:
- lockstep: sensors for step k are sent, then the simulator waits for the actuator
  message answering them (time_usec >= the step's time) and only then steps. A step
  whose answer does not come within `resend_s` is sent again, byte for byte. After
  `silence_s` of silence the simulator says so and runs on in real time holding the
  last command, until the flight stack answers again.
  Batched: a flight stack that announces its answer period P (MESSAGE_INTERVAL for
  HIL_ACTUATOR_CONTROLS, in its hello: its control period) is waited for only at the
  first step at or past its last answer + P, where its controller runs; the steps
  between are sent and flown on the last command without waiting. Its commands change
  only there, so the flight is the one of the per-sample lockstep, with a round trip
  per control period instead of per sample.
- real time with a speed factor: the simulator steps to keep simulated time at
  speed x wall time, applying the latest command, but never one that answers a step
  more than one control period old (the announced answer period, else one IMU step):
  the command a flight computer computes from the previous sample. A flight stack
  descheduled for 0.1 s of wall time at x4 would otherwise fly 0.4 s on a stale command
  (an unstable attitude loop, a crash); and 50 ms allowed (2.5 steps at 50 Hz) was a
  steady 40 ms actuator delay whenever the machine fell behind, which drove the
  attitude loop into a motor-saturating limit cycle and hard landings at x30. It waits
  for the answer instead, simulated time falls behind real time, and it says so (and
  how far behind it fell, at the end); it catches up when the flight stack does. It
  says so when the flight stack has been quiet for `silence_s`, and holds the last
  command meanwhile without waiting.
All timing is by the wall clock only for pacing; simulated time is the step count.
"""

from __future__ import annotations

import math
import select
import socket
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from sim.vehicle import SensorSample, Vehicle, Window

HIL_SENSOR_FIELDS = 0x1BFF  # accel 0x7, gyro 0x38, mag 0x1C0, baro 0x1A00
MAV_DISTANCE_SENSOR_ULTRASOUND = 1
MAV_SENSOR_ROTATION_PITCH_270 = 25  # facing down
HIL_ACTUATOR_CONTROLS_ID = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
ARMED_FLAG = 128
NO_ANSWER_US = -(1 << 62)  # lockstep: before the first answer every step waits


@dataclass(frozen=True, kw_only=True)
class LinkConfig:
    bind: tuple[str, int] = ("127.0.0.1", 4560)
    lockstep: bool = True
    speed: float = 1.0
    truth_hz: float = 50.0
    resend_s: float = 0.2
    silence_s: float = 2.0
    behind_note_s: float = 0.1  # real time: say so when this far behind it (wall s)
    link_drop: tuple[Window, ...] = ()
    system_id: int = 1
    component_id: int = 25  # MAV_COMP_ID_USER1: the simulator, not the autopilot


class SimLink:
    """Runs a Vehicle behind a UDP MAVLink socket until `stop()` or `duration_s`."""

    def __init__(
        self,
        vehicle: Vehicle,
        config: LinkConfig,
        *,
        log: Callable[[str], None] | None = None,
        on_step: Callable[[Vehicle], None] | None = None,
        on_idle: Callable[[], None] | None = None,
    ) -> None:
        if not (config.speed > 0 and math.isfinite(config.speed)):
            raise ValueError(f"speed must be a positive number, got {config.speed}")
        self.vehicle = vehicle
        self.config = config
        self._log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self._on_step = on_step
        self._on_idle = on_idle  # called when a lockstep answer is late (telemetry flush)
        self.mav = mavlink.MAVLink(
            None, srcSystem=config.system_id, srcComponent=config.component_id
        )
        self.mav.robust_parsing = True
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(config.bind)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.port = self.sock.getsockname()[1]
        self.peer: tuple[str, int] | None = None
        self.pulse_ms: tuple[float, ...] | None = None  # None: motors stopped
        self.rejected: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self._logged_kinds: set[str] = set()
        self._last_answer_time_us = -1
        self._last_answer_wall: float | None = None
        self.answers = 0  # valid actuator messages received
        self.answer_period_us = 0  # announced by the flight stack; 0: it answers every step
        self.behind_max_s = 0.0  # real time: the most simulated time fell behind (wall s)
        self._running = True
        self._unpublished = False  # a step not yet handed to on_step
        self._truth_every = max(1, round(vehicle.config.imu_hz / config.truth_hz))
        self._hb_every = max(1, round(vehicle.config.imu_hz))

    # -- receiving -----------------------------------------------------------------
    def _reject(self, kind: str, detail: str) -> None:
        self.rejected[kind] += 1
        if kind not in self._logged_kinds:
            self._logged_kinds.add(kind)
            self._log(f"sim: ignoring {kind}: {detail} (counted; logged once per kind)")

    def _handle(self, msg) -> None:
        name = msg.get_type()
        self.received[name] += 1
        if name == "BAD_DATA":
            self._reject("malformed MAVLink", getattr(msg, "reason", "bad data"))
            return
        if name == "HEARTBEAT":
            return
        if name == "MESSAGE_INTERVAL" and msg.message_id == HIL_ACTUATOR_CONTROLS_ID:
            period_us = max(0, msg.interval_us)
            if period_us != self.answer_period_us:
                self.answer_period_us = period_us
                self._log(
                    f"sim: the flight stack answers every {period_us / 1000:g} ms of sensor "
                    "time: lockstep waits only for those steps"
                    if period_us
                    else "sim: the flight stack answers every step"
                )
            return
        if name != "HIL_ACTUATOR_CONTROLS":
            self._reject(f"unexpected message {name}", "the simulator only takes actuators")
            return
        controls = list(msg.controls[:4])
        if not all(math.isfinite(c) and -1e-6 <= c <= 1.0 + 1e-6 for c in controls):
            self._reject("actuator value out of range", f"controls {controls} not in 0..1")
            return
        p = self.vehicle.params
        span = p.pulse_max_ms - p.pulse_min_ms
        armed = bool(msg.mode & ARMED_FLAG)
        self.pulse_ms = (
            tuple(p.pulse_min_ms + span * min(1.0, max(0.0, c)) for c in controls)
            if armed
            else None
        )
        self._last_answer_time_us = max(self._last_answer_time_us, msg.time_usec)
        self._last_answer_wall = time.monotonic()
        self.answers += 1

    def poll(self, timeout_s: float) -> bool:
        """Read whatever is waiting (up to `timeout_s`); True if anything came."""
        got = False
        while True:
            ready, _, _ = select.select([self.sock], [], [], timeout_s)
            if not ready:
                return got
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:
                return got
            got = True
            timeout_s = 0.0
            if self._dropping():
                continue
            try:
                msgs = self._rx.parse_buffer(data) or []
            except Exception as exc:  # pymavlink raises assorted errors on garbage
                self._reject("malformed MAVLink", f"{type(exc).__name__}: {exc}")
                continue
            if any(m.get_type() != "BAD_DATA" for m in msgs):
                self.peer = addr  # only a sender of valid MAVLink gets the sensor stream
            for msg in msgs:
                self._handle(msg)

    def _dropping(self) -> bool:
        t = self.vehicle.time_s
        return any(w.active(t) for w in self.config.link_drop)

    # -- sending -------------------------------------------------------------------
    def encode_step(self, s: SensorSample) -> bytes:
        """The bytes sent for one step: deterministic for a given vehicle history."""
        mav, veh = self.mav, self.vehicle
        out = [
            mav.hil_sensor_encode(
                s.time_us, *s.accel_mps2, *s.gyro_rad_s, *s.mag_gauss,
                s.baro_pressure_hpa, 0.0, s.baro_alt_m, s.temperature_c,
                HIL_SENSOR_FIELDS, 0,
            ).pack(mav)
        ]  # fmt: skip
        if s.gps is not None:
            g = s.gps
            out.append(
                mav.hil_gps_encode(
                    g.time_us, g.fix_type, round(g.lat_deg * 1e7), round(g.lon_deg * 1e7),
                    round(g.alt_msl_m * 1000), round(g.eph_m * 100), round(g.epv_m * 100),
                    round(g.speed_mps * 100), round(g.vel_ned_mps[0] * 100),
                    round(g.vel_ned_mps[1] * 100), round(g.vel_ned_mps[2] * 100),
                    round(g.course_deg * 100) % 36000, g.satellites,
                ).pack(mav)
            )  # fmt: skip
        if s.sonar_new:
            imu = veh.imu
            max_cm = round(imu.sonar_max_m * 100)
            cm = max_cm + 1 if s.sonar_m is None else round(s.sonar_m * 100)
            out.append(
                mav.distance_sensor_encode(
                    s.time_us // 1000, round(imu.sonar_min_m * 100), max_cm, cm,
                    MAV_DISTANCE_SENSOR_ULTRASOUND, 0, MAV_SENSOR_ROTATION_PITCH_270, 0,
                ).pack(mav)
            )  # fmt: skip
        k = veh.step_count
        if k % self._truth_every == 0:
            out.append(self._truth_bytes())
        if k % self._hb_every == 0:
            out.append(
                mav.heartbeat_encode(
                    mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                    mavlink.MAV_STATE_ACTIVE,
                ).pack(mav)
            )  # fmt: skip
        return b"".join(out)

    def _truth_bytes(self) -> bytes:
        tr = self.vehicle.truth
        a = tr.accel_ned_mps2
        return self.mav.hil_state_quaternion_encode(
            round(tr.time_s * 1e6), list(tr.quat_wxyz), *tr.rates_rad_s,
            round(tr.lat_deg * 1e7), round(tr.lon_deg * 1e7), round(tr.alt_msl_m * 1000),
            *(round(v * 100) for v in tr.vel_ned_mps), 0, 0,
            *(round(v / 9.81e-3) for v in a),
        ).pack(self.mav)  # fmt: skip

    def send(self, data: bytes) -> None:
        if self.peer is None or self._dropping():
            return
        try:
            self.sock.sendto(data, self.peer)
        except OSError as exc:
            self._reject("send failure", str(exc))

    # -- running -------------------------------------------------------------------
    def wait_for_peer(self, timeout_s: float | None = None) -> bool:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while self._running and self.peer is None:
            if deadline is not None and time.monotonic() > deadline:
                return False
            self.poll(0.1)
        return self.peer is not None

    def stop(self) -> None:
        self._running = False

    def _advance(self, *, publish: bool = True) -> None:
        self.vehicle.step(self.pulse_ms)
        self._unpublished = True
        if publish:
            self._publish_step()

    def _publish_step(self) -> None:
        """Hand the newest step to `on_step` (telemetry), once."""
        if self._unpublished and self._on_step is not None:
            self._on_step(self.vehicle)
        self._unpublished = False

    def run(self, duration_s: float | None = None) -> None:
        """Serve until stop(), or until simulated time reaches `duration_s`."""
        if not self.wait_for_peer():
            return
        self._last_answer_time_us = -1  # whatever came first does not answer step 0
        if self.config.lockstep:
            self._run_lockstep(duration_s)
        else:
            self._run_realtime(duration_s)

    def _done(self, duration_s: float | None) -> bool:
        return not self._running or (
            duration_s is not None and self.vehicle.time_s >= duration_s - 1e-9
        )

    def _answer_due(self, time_us: int) -> bool:
        """Lockstep: whether the step at `time_us` waits for the flight stack's answer."""
        last = self._last_answer_time_us
        period = self.answer_period_us
        return last < time_us if period == 0 else time_us >= last + period

    def _max_lag_us(self) -> int:
        """Real time: how far past the step its answer answers a command may be applied,
        one control period (the flight stack's announced period, else one IMU step)."""
        return max(self.answer_period_us, round(self.vehicle.dt_imu_s * 1e6))

    def _run_lockstep(self, duration_s: float | None) -> None:
        cfg = self.config
        silent = False
        self._last_answer_time_us = NO_ANSWER_US
        while not self._done(duration_s):
            sample = self.vehicle.last_sample
            if self._dropping():
                self._advance()  # nothing goes out or comes in; time runs on
                continue
            data = self.encode_step(sample)
            self.send(data)
            # The step's telemetry goes out while the flight stack works on its answer,
            # not on the lockstep's critical path (same messages, same order).
            self._publish_step()
            if silent:
                # Free-running in real time: wait one IMU period for any answer.
                answers = self.answers
                deadline = time.monotonic() + self.vehicle.dt_imu_s
                while (left := deadline - time.monotonic()) > 0 and self._running:
                    self.poll(left)
                if self.answers > answers:
                    self._log(f"sim: t={self.vehicle.time_s:.2f}s flight stack answering again")
                    silent = False
                self._advance()
                continue
            if not self._answer_due(sample.time_us):
                self._advance(publish=False)  # batched: flown on the last command
                continue
            waited = 0.0
            while self._answer_due(sample.time_us) and self._running:
                if self.poll(cfg.resend_s):
                    continue
                if self._on_idle is not None:
                    self._on_idle()
                waited += cfg.resend_s
                if waited >= cfg.silence_s:
                    break
                self.send(data)
            if not self._running:
                return
            if self._answer_due(sample.time_us):
                self._log(
                    f"sim: t={self.vehicle.time_s:.2f}s no actuator answer for "
                    f"{cfg.silence_s:.1f}s: holding the last command, running in real time"
                )
                silent = True
            self._advance(publish=False)
        self._publish_step()

    def _run_realtime(self, duration_s: float | None) -> None:
        cfg = self.config
        veh = self.vehicle
        start_wall = time.monotonic()
        start_sim = veh.time_s
        last_rx_wall = time.monotonic()
        silent = False
        noted_wall = -math.inf
        while not self._done(duration_s):
            target = start_sim + cfg.speed * (time.monotonic() - start_wall)
            behind_s = (target - veh.time_s) / cfg.speed
            self.behind_max_s = max(self.behind_max_s, behind_s)
            if behind_s > cfg.behind_note_s:
                if time.monotonic() - noted_wall > 5.0:
                    noted_wall = time.monotonic()
                    self._log(f"sim: t={veh.time_s:.2f}s {behind_s:.2f} s (wall) behind real time "
                              f"x{cfg.speed:g}: the flight stack answers late or the machine "
                              "is too slow for this speed")  # fmt: skip
            if veh.time_s > target:
                wait = (veh.time_s - target) / cfg.speed
                if self.poll(min(wait, 0.05)):
                    last_rx_wall = time.monotonic()
                continue
            if self.poll(0.0):
                last_rx_wall = time.monotonic()
            quiet = time.monotonic() - last_rx_wall
            if quiet > cfg.silence_s and not silent:
                self._log(
                    f"sim: t={veh.time_s:.2f}s flight stack quiet for {quiet:.1f}s: "
                    "holding the last command"
                )
                silent = True
            elif quiet <= cfg.silence_s and silent:
                self._log(f"sim: t={veh.time_s:.2f}s flight stack answering again")
                silent = False
            sample = veh.last_sample
            self.send(self.encode_step(sample))
            while self._last_answer_time_us < sample.time_us - self._max_lag_us() and self._running:
                left = (self._last_answer_wall or -math.inf) + cfg.silence_s - time.monotonic()
                if left <= 0:
                    break  # not answering: the silence above, holding the last command
                if self.poll(min(left, 0.05)):
                    last_rx_wall = time.monotonic()
            self._advance()
        self._log(f"sim: real time x{cfg.speed:g}: simulated time fell at most "
                  f"{self.behind_max_s:.2f} s (wall) behind it")  # fmt: skip

    def close(self) -> None:
        self.sock.close()
