"""The companion process: one loop over the vehicle link and the ground-station links.

Each sensor step from the simulator runs the pipeline at once and is answered with
actuators; the ground-station sockets are read whenever select() says they are ready
and telemetry goes out when due. Nothing waits on a ground station.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from companion.attitude.settings import DEFAULT_ESTIMATOR
from companion.autopilot import PARAMS, FlightAutopilot
from companion.health import sensor_health
from companion.interfaces import CUSTOM_MODES, VehicleStatus
from companion.pipeline import Pipeline, PipelineConfig
from companion.vehicle_link import VehicleLink
from core.signing import LinkSigning, RejectionReport, SigningKey

if TYPE_CHECKING:
    from companion.telemetry import ZenohTelemetry

# The ground-station work (its status built, streams, protocol timeouts) runs at the
# fastest stream rate allowed (gcs_server.MAX_RATE_HZ, 50 Hz), not faster: the status
# is built from scratch at every tick (a lat/lon conversion among it).
GCS_TICK_S = 0.02


# Without sensor data for IDLE_AFTER_S (the simulator gone, or not yet there) the loop
# wakes every IDLE_POLL_S instead of every 20 ms (issue 17: 10 % of a core, doing nothing).
IDLE_AFTER_S = 2.0
IDLE_POLL_S = 0.25


@dataclass
class ServiceConfig:
    sim_url: str = "udpout:127.0.0.1:4560"
    gcs_urls: list[str] = field(default_factory=lambda: ["udpout:127.0.0.1:14550"])
    estimator: str = DEFAULT_ESTIMATOR
    gps_profile: str = "seed"
    params_file: Path | None = None
    vehicle_id: str = "1"
    system_id: int = 1
    declination_deg: float = 0.0
    mission_file: Path | None = None  # load at start
    autostart_s: float | None = None  # arm and fly the mission at this sensor time
    telemetry: ZenohTelemetry | None = None  # called (service, imu) after every step
    signing_key: SigningKey | None = None  # sign the ground-station links (docs/SIGNING.md)
    unsigned_urls: tuple[str, ...] = ()  # ... except these of gcs_urls
    lockstep_per_sample: bool = False  # answer every sample, not only the control steps
    param_encoding: str = "cast"  # integer parameters: "cast" (ArduPilot) or "bytewise" (PX4)


class CompanionService:
    def __init__(self, config: ServiceConfig, *, log: Callable[[str], None] = print) -> None:
        from companion.autopilot.param_upgrade import upgrade_v1
        from companion.gcs_server import GcsServer
        from companion.params import ParamStore

        self.config = config
        self.log = log
        self.params = ParamStore(path=config.params_file, upgrade=upgrade_v1)
        values = {}
        for name, spec in PARAMS.items():
            values[name] = self.params.add(spec, on_change=self._param_changed)
        for warning in self.params.warnings:  # an upgraded file, a saved value refused
            log(f"quad-companion: parameters: {warning}")
        self.autopilot = FlightAutopilot(params=values)
        self.autopilot.status_fn = self.status
        self.pipeline = Pipeline(
            PipelineConfig(estimator=config.estimator, gps_profile=config.gps_profile,
                           declination_deg=config.declination_deg),
            autopilot=self.autopilot,
        )  # fmt: skip
        period_us = round(self.pipeline.config.control_period_s * 1e6)
        self.link = VehicleLink(
            config.sim_url, answer_period_us=None if config.lockstep_per_sample else period_us
        )
        self.signing = _link_signing(config)
        self.gcs = GcsServer(
            self.autopilot,
            list(config.gcs_urls),
            params=self.params,
            system_id=config.system_id,
            max_mission_items=lambda: int(self.autopilot.p["Q_MIS_MAX_ITEMS"]),
            signing=self.signing,
            param_encoding=config.param_encoding,
        )
        self.signing_report = RejectionReport(
            {url: s for url, s in zip(config.gcs_urls, self.signing, strict=True) if s}
        )
        if config.telemetry is not None:
            config.telemetry.tap_links(self)
        self._running = True
        self._t0_wall = time.monotonic()
        self.samples = 0
        self.step_us: list[float] = []  # pipeline cost per sample, for the benchmark
        self._autostarted = False
        self.telemetry_errors = 0
        if config.mission_file is not None:
            self._load_mission(config.mission_file)

    def _param_changed(self, name: str, value: float) -> None:
        self.autopilot.set_param(name, value)

    def _load_mission(self, path: Path) -> None:
        from core.mission.files import read_mission
        from core.mission.plan import MissionItem

        mission = read_mission(path)  # raises MissionFileError naming file, line, field
        h = mission.home
        home = MissionItem(
            seq=0,
            frame=mavlink.MAV_FRAME_GLOBAL,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            lat_deg=h.lat_deg if h else 0.0,
            lon_deg=h.lon_deg if h else 0.0,
            alt_m=h.alt_m if h else 0.0,
        )
        self.pending_mission = [home, *mission.items]  # items are numbered 1..n

    def stop(self) -> None:
        self._running = False

    # -- telemetry for the ground station ---------------------------------------------
    def status(self) -> VehicleStatus:
        pl, ap = self.pipeline, self.autopilot
        att = pl.att
        nav = pl.nav
        quat = att.quat_wxyz if att else (1.0, 0.0, 0.0, 0.0)
        roll, pitch, yaw = (att.roll_rad, att.pitch_rad, att.yaw_rad) if att else (0.0,) * 3
        rates = att.rates_rad_s if att else (0.0, 0.0, 0.0)
        pos = nav.pos_ned_m if nav else (0.0, 0.0, 0.0)
        vel = nav.vel_ned_mps if nav else (0.0, 0.0, 0.0)
        home = ap.home
        if home is not None and pl.kf.initialised:
            from core.geodesy import ned2geodetic

            lat, lon, alt = ned2geodetic(pos[0], pos[1], pos[2], *home)
        else:
            lat = lon = alt = 0.0
        g = pl.last_gps
        present, health = sensor_health(
            ap,
            calibrated=pl.calibrated,
            # without a rest at start-up the gyro is healthy once its bias has been learnt
            gyro_ok=pl.calibrated and (pl.estimation.rest_at_start or pl.estimator_ok),
            attitude_ok=pl.estimator_ok,  # converged (companion/estimation.py)
        )
        total = len(ap.items)
        if total == 0:
            mission_state = mavlink.MISSION_STATE_NO_MISSION
        elif ap.mission_complete:
            mission_state = mavlink.MISSION_STATE_COMPLETE
        elif ap.mission_started:
            mission_state = mavlink.MISSION_STATE_ACTIVE
        else:
            mission_state = mavlink.MISSION_STATE_NOT_STARTED
        return VehicleStatus(
            time_boot_ms=round(pl.time_s * 1000),
            armed=ap.armed,
            mode=ap.mode,
            custom_mode=_custom_mode(ap),
            system_status=mavlink.MAV_STATE_ACTIVE if ap.armed else mavlink.MAV_STATE_STANDBY,
            landed_state=ap.landed_state,
            quat_wxyz=tuple(quat),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            rates_rad_s=tuple(rates),
            lat_deg=float(lat),
            lon_deg=float(lon),
            alt_msl_m=float(alt),
            rel_alt_m=-pos[2],
            pos_ned_m=pos,
            vel_ned_mps=vel,
            home=home,
            gps_fix_type=g.fix_type if g else 0,
            gps_satellites=g.satellites if g else 0,
            gps_lat_deg=g.lat_deg if g else 0.0,
            gps_lon_deg=g.lon_deg if g else 0.0,
            gps_alt_msl_m=g.alt_msl_m if g else 0.0,
            gps_eph_m=g.eph_m if g else 99.99,
            gps_epv_m=g.epv_m if g else 99.99,
            gps_speed_mps=g.speed_mps if g else 0.0,
            gps_course_deg=(g.course_deg or 0.0) if g else 0.0,
            battery_voltage_v=ap.battery.voltage_v,
            battery_current_a=ap.battery.current_a,
            battery_remaining_pct=ap.battery.remaining_pct,
            sensors_present=present,
            sensors_health=health,
            mission_seq=ap.mission_seq,
            mission_total=total,
            mission_state=mission_state,
            position_valid=bool(nav.position_valid) if nav else False,
            failsafes=ap.failsafes,
        )

    # -- the loop --------------------------------------------------------------------
    def _autostart(self) -> None:
        ap = self.autopilot
        if self._autostarted or self.config.autostart_s is None:
            return
        if self.pipeline.time_s < self.config.autostart_s:
            return
        if getattr(self, "pending_mission", None) is not None and ap.home is not None:
            result, reason = ap.replace_mission(self.pending_mission)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self.log(f"quad-companion: mission refused: {reason}")
                self._autostarted = True
                return
            self.pending_mission = None
        r = ap.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
        if r.accepted:
            # AUTO: the mission starts now that the vehicle is armed
            ap.set_mode(CUSTOM_MODES["AUTO"])
            self._autostarted = True

    def run(self, duration_s: float | None = None) -> None:
        """Serve until stop() or `duration_s` of sensor time."""
        link, gcs = self.link, self.gcs
        socks = [link.sock, *gcs.sockets]
        last_hello = -1.0
        next_tick = 0.0
        last_data_s = time.monotonic()
        idle = False
        while self._running:
            now = time.monotonic()
            if link.last_time_us < 0 and now - last_hello > 0.5:
                link.hello()
                last_hello = now
            ready, _, _ = select.select(socks, [], [], IDLE_POLL_S if idle else 0.02)
            if link.sock in ready:
                pipeline = self.pipeline
                for imu, gps_reading, sonar in link.receive():
                    last_data_s = now
                    if idle:
                        idle = False
                        self._say_idle(f"sensor data again at t={imu.time_us * 1e-6:.2f} s")
                    t0 = time.perf_counter()
                    controls = pipeline.control_count
                    pulses = pipeline.step(imu, gps_reading, sonar, wall_time_s=now)
                    if link.answer_due(imu.time_us, control=pipeline.control_count != controls):
                        link.send(imu.time_us, pulses)
                    self.step_us.append((time.perf_counter() - t0) * 1e6)
                    self.samples += 1
                    self._autostart()
                    if self.config.telemetry is not None:
                        self._publish(imu)
            now = time.monotonic()
            if not ready and self.config.telemetry is not None:
                self.config.telemetry.flush_due()
            if len(ready) > (link.sock in ready):
                gcs.poll(now)
            if not idle and now - last_data_s > IDLE_AFTER_S:
                idle = True  # nothing to fly: wake a few times a second, not fifty
                self._say_idle(f"no sensor data for {IDLE_AFTER_S:g} s: idling until the "
                               "simulator sends again")  # fmt: skip
            if now >= next_tick:
                self._report_signing(now)
                gcs.tick(now)
                next_tick = now + (IDLE_POLL_S if idle else GCS_TICK_S)
            if duration_s is not None and self.pipeline.time_s >= duration_s:
                break

    def _say_idle(self, text: str) -> None:
        """To the console and the ground stations (STATUSTEXT), once per change."""
        self.log(f"quad-companion: {text}")
        self.autopilot.say(text, 5)  # MAV_SEVERITY_NOTICE

    def _report_signing(self, now_s: float) -> None:
        """Rejected frames, rate-limited: a STATUSTEXT and a Zenoh event (autopilot text)."""
        line = self.signing_report.due(now_s)
        if line is not None:
            self.autopilot.say(line, mavlink.MAV_SEVERITY_WARNING)

    def _publish(self, imu) -> None:
        """Internal telemetry on Zenoh (companion/telemetry.py decides what and how often).
        A telemetry fault is counted and said once; it never stops the flight loop."""
        try:
            self.config.telemetry(self, imu)
        except Exception as exc:  # noqa: BLE001 - logging must not crash the autopilot
            self.telemetry_errors += 1
            if self.telemetry_errors == 1:
                self.log(f"quad-companion: telemetry error (flight continues): {exc!r}")

    def close(self) -> None:
        self.link.close()
        self.gcs.close()


def _link_signing(config: ServiceConfig) -> list[LinkSigning | None]:
    """One signing state per ground-station URL (link id = its index), None if unsigned."""
    unknown = set(config.unsigned_urls) - set(config.gcs_urls)
    if unknown:
        raise ValueError(
            f"unsigned link {sorted(unknown)[0]!r} is not one of the ground-station "
            f"endpoints {list(config.gcs_urls)}"
        )
    if config.signing_key is None:
        if config.unsigned_urls:
            raise ValueError("an unsigned link was named but no signing key was given")
        return [None] * len(config.gcs_urls)
    return [
        None if url in config.unsigned_urls else LinkSigning(config.signing_key, link_id=i)
        for i, url in enumerate(config.gcs_urls)
    ]


def _custom_mode(ap: FlightAutopilot) -> int:
    from companion.autopilot import MODE_NUMBER

    return MODE_NUMBER.get(ap.mode, CUSTOM_MODES["STABILIZE"])
