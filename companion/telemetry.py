"""The companion's internal telemetry on Zenoh (topics and schemas: core/schemas.py).

At every control step: estimate/attitude, estimate/position, setpoint, actuators; the
mode when it changes (and once a second); every autopilot event; a meta record at start.
Sensor data and truth are published by the simulator itself.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from core.bus import TelemetryPublisher, mavlink_frame_payload, open_session
from core.mavlink import mavlink_fields

HOLD_S = 0.02  # telemetry is held at most this long (wall clock) before it goes out

# MAV_SEVERITY_* -> the bus's event severity: "emergency", "alert", ..., "debug"
SEVERITY = {
    value: entry.name.removeprefix("MAV_SEVERITY_").lower()
    for value, entry in mavlink.enums["MAV_SEVERITY"].items()
    if entry.name != "MAV_SEVERITY_ENUM_END"
}


class ZenohTelemetry:
    def __init__(
        self, vehicle_id: str, *, connect: list[str], listen: list[str], mode: str = "peer"
    ) -> None:
        # mode "client": through a Zenoh router only (fleets across machines, docs/FLEETS.md)
        self.session = open_session(connect=connect or None, listen=listen or None, mode=mode)
        # held up to 20 ms and put together: about half the CPU per message for the
        # publisher and the recorder (core.bus.TelemetryPublisher, bench/recorder.py --hold)
        self.pub = TelemetryPublisher(self.session, vehicle_id, hold_s=HOLD_S)
        self._last_control = -1
        self._last_mode: tuple | None = None
        self._mode_time_us = 0
        self._meta_sent = False

    def __call__(self, service, imu) -> None:
        pl, ap = service.pipeline, service.autopilot
        t = imu.time_us
        pub = self.pub
        if not self._meta_sent:
            self._meta_sent = True
            pub.publish(
                "meta",
                {
                    "source": "companion",
                    "software_version": _version(),
                    "estimator": service.config.estimator,
                    "parameters": {
                        **ap.p,
                        "declination_deg": service.config.declination_deg,
                        "estimator_params": {
                            k: list(v) if isinstance(v, tuple) else v
                            for k, v in service.pipeline.estimator_params.items()
                        },
                    },
                },
                time_us=t,
            )
        for ev in ap.peek_events():
            if ev.kind == "text":
                pub.publish(
                    "event",
                    {
                        "severity": SEVERITY.get(ev.severity, "info"),
                        "text": ev.text,
                        "source": "companion",
                    },
                    time_us=t,
                )
        mode = (ap.mode, ap.armed, ap.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
        if mode != self._last_mode or t - self._mode_time_us >= 1_000_000:
            self._last_mode, self._mode_time_us = mode, t
            pub.publish("mode", {"mode": mode[0], "armed": mode[1], "landed": mode[2]}, time_us=t)
        if pl.control_count == self._last_control or pl.att is None:
            return
        self._last_control = pl.control_count
        att = pl.att
        cov = att.covariance
        pub.publish(
            "estimate/attitude",
            {
                "estimator": service.config.estimator,
                "quat_wxyz": att.quat_wxyz,
                "euler_deg": [math.degrees(a) for a in (att.roll_rad, att.pitch_rad, att.yaw_rad)],
                "rates_rad_s": att.rates_rad_s,
                "gyro_bias_rad_s": att.gyro_bias_rad_s,
                "covariance_diag": _diagonal(cov),
            },
            time_us=t,
        )
        nav = pl.nav
        if nav is not None and pl.kf.initialised and ap.home is not None:
            from core.geodesy import ned2geodetic

            lat, lon, alt = ned2geodetic(*nav.pos_ned_m, *ap.home)
            kf = pl.kf.state
            pub.publish(
                "estimate/position",
                {
                    "pos_ned_m": nav.pos_ned_m,
                    "vel_ned_mps": nav.vel_ned_mps,
                    "lat_deg": float(lat),
                    "lon_deg": float(lon),
                    "alt_msl_m": float(alt),
                    "covariance_diag": [float(v) for v in kf.covariance.diagonal()[:6]],
                    "position_valid": bool(nav.position_valid),
                    "innovation": [float(v) for v in kf.last_innovation],
                },
                time_us=t,
            )
        st = pl.controller.status
        target = pl.target
        if target is not None:
            flying = target.motors == "fly"
            pub.publish(
                "setpoint",
                {
                    "pos_ned_m": target.pos_ned_m if flying else None,
                    "vel_ned_mps": None,
                    "euler_deg": [math.degrees(a) for a in st.euler_ref_rad]
                    if st and flying
                    else None,
                    "thrust_n": st.thrust_cmd_n if st and flying else None,
                },
                time_us=t,
            )
        pulses = pl.pulse_ms
        pub.publish("actuators", {"pulse_ms": list(pulses) if pulses else [0.0] * 4}, time_us=t)

    def tap_links(self, service) -> None:
        """Publish every ground-station frame on the `mavlink` topic (the flight's tlog)."""
        for link in service.gcs.links:
            name = str(link.endpoint)

            def tap(direction, frame, msg, _name=name):
                t = service.pipeline.time_us or 0
                self.pub.publish(
                    "mavlink",
                    mavlink_frame_payload(frame=frame, direction=direction, link=_name,
                                          msg_name=msg.get_type(), fields=mavlink_fields(msg)),
                    time_us=t,
                )  # fmt: skip

            link.tap = tap

    def flush_due(self) -> None:
        """Put held telemetry that has waited long enough (the loop calls this when idle)."""
        self.pub.flush_due()

    def close(self) -> None:
        self.pub.close()
        self.session.close()


def _diagonal(cov) -> list[float] | None:
    """The diagonal of a covariance, or of each per-axis block (the static KF's)."""
    if cov is None:
        return None
    c = np.asarray(cov, dtype=float)
    if c.ndim == 3:
        return [float(v) for block in c for v in np.diagonal(block)]
    return [float(v) for v in np.diagonal(c)]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadstack")
    except PackageNotFoundError:
        return "unknown"


def make_telemetry(
    vehicle_id: str, *, connect: list[str], listen: list[str], mode: str = "peer"
) -> ZenohTelemetry:
    return ZenohTelemetry(vehicle_id, connect=connect, listen=listen, mode=mode)
