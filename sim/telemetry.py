"""The simulator's telemetry on Zenoh: raw sensors and truth (topics: core/schemas.py).

Every IMU sample (sensors/imu), every GPS fix and sonar reading, the barometer and the
truth at the truth rate, events (hard landings, lift-off) and a meta record at start.
"""

from __future__ import annotations

import math

from core.bus import TelemetryPublisher, open_session
from sim.vehicle import Vehicle

HOLD_S = 0.02  # telemetry is held at most this long (wall clock) before it goes out


class SimTelemetry:
    def __init__(
        self,
        vehicle_id: str,
        *,
        connect: list[str] | None,
        listen: list[str] | None,
        truth_every: int,
        seed: int,
        mode: str = "peer",
    ) -> None:
        self.session = open_session(connect=connect or None, listen=listen or None, mode=mode)
        # held up to 20 ms and put together: about half the CPU per message for the
        # publisher and the recorder (core.bus.TelemetryPublisher, bench/recorder.py --hold)
        self.pub = TelemetryPublisher(self.session, vehicle_id, hold_s=HOLD_S)
        self.truth_every = truth_every
        self.seed = seed
        self._events_seen = 0

    def __call__(self, veh: Vehicle) -> None:
        s = veh.last_sample
        t = s.time_us
        pub = self.pub
        if veh.step_count == 1:
            pub.publish(
                "meta",
                {
                    "source": "sim",
                    "software_version": "0.1.0",
                    "seed": self.seed,
                    "parameters": {
                        "imu_hz": veh.config.imu_hz,
                        "sensor_profile": veh.config.sensor_profile,
                        "gps_profile": veh.config.gps_profile,
                    },
                },
                time_us=t,
            )
        pub.publish(
            "sensors/imu",
            {
                "gyro_rad_s": s.gyro_rad_s,
                "accel_mps2": s.accel_mps2,
                "mag_gauss": s.mag_gauss,
                "temperature_degc": s.temperature_c,
            },
            time_us=t,
        )
        if s.gps is not None:
            g = s.gps
            pub.publish(
                "sensors/gps",
                {
                    "fix_type": g.fix_type,
                    "lat_deg": g.lat_deg,
                    "lon_deg": g.lon_deg,
                    "alt_msl_m": g.alt_msl_m,
                    "vel_ned_mps": g.vel_ned_mps,
                    "eph_m": g.eph_m,
                    "epv_m": g.epv_m,
                    "satellites_visible": g.satellites,
                },
                time_us=t,
            )
        if s.sonar_new:
            pub.publish("sensors/sonar", {"distance_m": s.sonar_m}, time_us=t)
        if veh.step_count % self.truth_every == 0:
            pub.publish(
                "sensors/baro",
                {
                    "pressure_hpa": s.baro_pressure_hpa,
                    "pressure_alt_m": s.baro_alt_m,
                    "temperature_degc": s.temperature_c,
                },
                time_us=t,
            )
            tr = veh.truth
            pub.publish(
                "truth",
                {
                    "pos_ned_m": tr.pos_ned_m,
                    "vel_ned_mps": tr.vel_ned_mps,
                    "quat_wxyz": tr.quat_wxyz,
                    "rates_rad_s": tr.rates_rad_s,
                    "euler_deg": [math.degrees(a) for a in tr.euler_rad],
                    "lat_deg": tr.lat_deg,
                    "lon_deg": tr.lon_deg,
                    "alt_msl_m": tr.alt_msl_m,
                },
                time_us=t,
            )
        while self._events_seen < len(veh.events):
            t_s, text = veh.events[self._events_seen]
            self._events_seen += 1
            severity = "critical" if "HARD" in text else "info"
            pub.publish(
                "event",
                {"severity": severity, "text": text, "source": "sim"},
                time_us=round(t_s * 1e6),
            )

    def flush(self) -> None:
        """Put the held telemetry now (the link calls this while it waits)."""
        self.pub.flush()

    def close(self) -> None:
        self.pub.close()
        self.session.close()
