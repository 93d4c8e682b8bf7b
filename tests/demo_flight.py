"""A synthetic flight with known errors, as the simulator and companion would publish it.

For tests and benchmarks of the review (``quad-logs report``, ``replay``, ``tune``), and
to try them without a simulator::

    python tests/demo_flight.py --out /tmp/demo     # writes demo_*.mcap and demo.waypoints

The flight (``DemoFlight`` times in seconds): at rest on the ground until ``arm_s``, armed
into the mission mode, take-off to ``alt_m`` (item 1), a leg north of ``leg_m`` with a
cross-track error ``cross_track_amp_m * sin(2 pi (t - t_leg) / leg time)`` (item 2; one
full period, so its RMSE is amp / sqrt(2) and its maximum amp), a straight leg east
(item 3, no cross-track error), then the mode goes to land and the vehicle descends and
disarms. Attitude: roll and pitch sinusoids after arming, the yaw turning steadily
through +-180 deg.

Known errors: the filter's position is truth + ``estimate_offset_ned_m`` (while
``position_valid``; before ``valid_after_s`` it is 50 m off and invalid); raw GPS fixes
are truth + ``gps_offset_ne_m``; the attitude estimate is truth + (``roll_error_amp_deg``
sin(2 pi ``roll_error_hz`` t), ``pitch_error_deg``, ``yaw_error_deg``), or, with
``estimator`` set, the output of that estimator run on the IMU stream after the
companion's gyro calibration (mean over the first 2 s at rest) with the companion's
flight settings for it (companion.pipeline.FLIGHT_ESTIMATOR_PARAMS), as the companion does,
or with ``estimator_params``; the meta record names the settings, as the companion's does.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core import bus, schemas
from core.geodesy import ned2geodetic

G_MPS2 = 9.81
MAG_NED_GAUSS = (0.21, 0.0, 0.43)
LOG_TIME_BASE_NS = 1_750_000_000 * 10**9  # an arbitrary fixed arrival-time origin


@dataclass(frozen=True, kw_only=True)
class DemoFlight:
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
    imu_hz: float = 250.0
    every: int = 5  # truth, baro and companion topics every 5th IMU step (50 Hz)
    gps_hz: float = 5.0
    arm_s: float = 5.0
    alt_m: float = 10.0
    climb_mps: float = 2.0
    leg_m: float = 100.0
    speed_mps: float = 5.0
    cross_track_amp_m: float = 2.0
    tail_s: float = 3.0  # on the ground after landing
    estimate_offset_ned_m: tuple[float, float, float] = (1.0, -0.5, 0.0)
    valid_after_s: float = 1.0
    gps_offset_ne_m: tuple[float, float] = (0.0, 3.0)
    roll_amp_deg: float = 5.0
    pitch_amp_deg: float = 3.0
    yaw_start_deg: float = 150.0
    yaw_rate_dps: float = 1.5
    roll_error_amp_deg: float = 1.0
    roll_error_hz: float = 0.5
    pitch_error_deg: float = 0.5
    yaw_error_deg: float = 2.0
    estimator: str | None = None  # None: the known attitude errors above
    estimator_params: tuple[tuple[str, float], ...] | None = None  # None: flight settings
    gyro_bias_rad_s: tuple[float, float, float] = (0.02, -0.01, 0.015)
    gyro_noise_rad_s: float = 0.003
    accel_noise_mps2: float = 0.05
    include_imu: bool = True
    failsafe_at_s: float | None = None  # a "FAILSAFE gcs" event at this time
    seed: int = 7

    def __post_init__(self) -> None:
        for name in ("imu_hz", "gps_hz", "arm_s", "alt_m", "climb_mps", "leg_m", "speed_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if self.every < 1:
            raise ValueError(f"every must be >= 1, got {self.every}")

    # the timeline
    @property
    def takeoff_end_s(self) -> float:
        return self.arm_s + self.alt_m / self.climb_mps

    @property
    def leg_s(self) -> float:
        return self.leg_m / self.speed_mps

    @property
    def leg2_end_s(self) -> float:
        return self.takeoff_end_s + self.leg_s

    @property
    def leg3_end_s(self) -> float:
        return self.leg2_end_s + self.leg_s

    @property
    def landed_s(self) -> float:
        return self.leg3_end_s + self.alt_m / self.climb_mps

    @property
    def duration_s(self) -> float:
        return self.landed_s + self.tail_s

    def waypoints_ned_m(self) -> dict[int, tuple[float, float, float]]:
        """Items 1..3 in NED about home: take-off above home, north, then east."""
        a, leg = -self.alt_m, self.leg_m
        return {1: (0.0, 0.0, a), 2: (leg, 0.0, a), 3: (leg, leg, a)}


def truth_ned_m(f: DemoFlight, t_s: np.ndarray) -> np.ndarray:
    """The true position (N, 3) at ``t_s``."""
    t = np.asarray(t_s, dtype=float)
    n = np.zeros_like(t)
    e = np.zeros_like(t)
    up = np.zeros_like(t)
    climb = (t >= f.arm_s) & (t < f.takeoff_end_s)
    up[climb] = f.climb_mps * (t[climb] - f.arm_s)
    leg2 = (t >= f.takeoff_end_s) & (t < f.leg2_end_s)
    s2 = t[leg2] - f.takeoff_end_s
    n[leg2] = f.speed_mps * s2
    e[leg2] = f.cross_track_amp_m * np.sin(2 * np.pi * s2 / f.leg_s)
    leg3 = (t >= f.leg2_end_s) & (t < f.leg3_end_s)
    n[leg3] = f.leg_m
    e[leg3] = f.speed_mps * (t[leg3] - f.leg2_end_s)
    up[leg2 | leg3] = f.alt_m
    land = t >= f.leg3_end_s
    n[land], e[land] = f.leg_m, f.leg_m
    up[land] = np.maximum(0.0, f.alt_m - f.climb_mps * (t[land] - f.leg3_end_s))
    return np.column_stack([n, e, -up])


def truth_euler_deg(f: DemoFlight, t_s: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (deg, yaw wrapped to (-180, 180]) at ``t_s``."""
    t = np.asarray(t_s, dtype=float)
    moving = np.clip(t - f.arm_s, 0.0, None)
    roll = f.roll_amp_deg * np.sin(2 * np.pi * 0.2 * moving)
    pitch = f.pitch_amp_deg * np.sin(2 * np.pi * 0.13 * moving)
    yaw = f.yaw_start_deg + f.yaw_rate_dps * moving
    return np.column_stack([roll, pitch, _wrap_deg(yaw)])


def _wrap_deg(a):
    w = np.mod(np.asarray(a, dtype=float) + 180.0, 360.0) - 180.0
    return np.where(w == -180.0, 180.0, w)


def _rotation_body_to_ned(euler_rad: np.ndarray) -> np.ndarray:
    """(N, 3, 3) R = Rz(yaw) Ry(pitch) Rx(roll) (3.12)."""
    r, p, y = euler_rad[:, 0], euler_rad[:, 1], euler_rad[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )


def _quat_wxyz(euler_rad: np.ndarray) -> np.ndarray:
    h = 0.5 * euler_rad
    cr, sr = np.cos(h[:, 0]), np.sin(h[:, 0])
    cp, sp = np.cos(h[:, 1]), np.sin(h[:, 1])
    cy, sy = np.cos(h[:, 2]), np.sin(h[:, 2])
    return np.column_stack(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )


def imu_samples(f: DemoFlight, t_s: np.ndarray, rng: np.random.Generator):
    """(gyro_rad_s, accel_mps2, mag_gauss), each (N, 3), consistent with the truth."""
    t = np.asarray(t_s, dtype=float)
    dt = 1.0 / f.imu_hz
    euler = np.radians(truth_euler_deg(f, t))
    euler[:, 2] = np.unwrap(euler[:, 2])
    d_euler = np.gradient(euler, dt, axis=0)
    r, p = euler[:, 0], euler[:, 1]
    dr, dp, dy = d_euler[:, 0], d_euler[:, 1], d_euler[:, 2]
    body_rates = np.column_stack(  # (3.18)
        [
            dr - np.sin(p) * dy,
            np.cos(r) * dp + np.sin(r) * np.cos(p) * dy,
            -np.sin(r) * dp + np.cos(r) * np.cos(p) * dy,
        ]
    )
    acc_ned = np.gradient(np.gradient(truth_ned_m(f, t), dt, axis=0), dt, axis=0)
    # the path turns corners instantly; a vehicle takes about half a second: spread each
    # velocity change over that (the velocity change is kept, the spike is not)
    width = max(1, int(round(0.5 * f.imu_hz)))
    box = np.ones(width) / width
    acc_ned = np.column_stack([np.convolve(acc_ned[:, k], box, mode="same") for k in range(3)])
    rot = _rotation_body_to_ned(euler)
    specific_ned = acc_ned - np.array([0.0, 0.0, G_MPS2])
    accel = np.einsum("nji,nj->ni", rot, specific_ned)  # R^T f
    mag = np.einsum("nji,j->ni", rot, np.array(MAG_NED_GAUSS))
    gyro = body_rates + np.array(f.gyro_bias_rad_s)
    gyro = gyro + f.gyro_noise_rad_s * rng.standard_normal(gyro.shape)
    accel = accel + f.accel_noise_mps2 * rng.standard_normal(accel.shape)
    return gyro, accel, mag


def _settings(f: DemoFlight) -> dict:
    """The estimator's parameters: ``estimator_params``, else the companion's flight settings."""
    from companion.pipeline import FLIGHT_ESTIMATOR_PARAMS

    if f.estimator_params is not None:
        return dict(f.estimator_params)
    return dict(FLIGHT_ESTIMATOR_PARAMS.get(f.estimator, {}))


def _run_estimator(f: DemoFlight, t_us: np.ndarray, gyro, accel, mag) -> dict[int, tuple]:
    """The companion's way (companion/pipeline.py): the gyro bias is the mean over the
    samples up to the first one 2 s after the first, then the estimator starts afresh
    and gets gyro - bias; returns {time_us: (euler_deg, quat, rates, bias, cov)}."""
    from companion.attitude import make_estimator

    est = make_estimator(f.estimator, **_settings(f))
    total = np.zeros(3)
    count = 0
    bias = None
    out = {}
    previous = None
    for k, time_us in enumerate(t_us):
        dt_s = 0.004 if previous is None else (time_us - previous) * 1e-6
        previous = time_us
        if bias is None:
            total += gyro[k]
            count += 1
            if (time_us - t_us[0]) * 1e-6 >= 2.0:
                bias = total / count
                est.reset()
            continue
        o = est.update(gyro[k] - bias, accel[k], mag[k], dt_s=dt_s)
        euler = [math.degrees(a) for a in (o.roll_rad, o.pitch_rad, o.yaw_rad)]
        cov = None if o.covariance is None else [float(v) for v in np.diag(o.covariance)]
        out[int(time_us)] = (euler, list(o.quat_wxyz), list(o.rates_rad_s), o.gyro_bias_rad_s, cov)
    return out


def demo_messages(f: DemoFlight) -> list[tuple[str, int, dict]]:
    """Every message of the flight as (topic, time_us, payload), in time order."""
    rng = np.random.default_rng(f.seed)
    n = int(round(f.duration_s * f.imu_hz)) + 1
    t_us = np.round(np.arange(n) * 1e6 / f.imu_hz).astype(np.int64)
    t_s = t_us * 1e-6
    out: list[tuple[str, int, dict]] = []
    home = f.home

    def lla(ned):
        lat, lon, alt = ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], *home)
        return np.column_stack([lat, lon, alt])

    gyro, accel, mag = imu_samples(f, t_s, rng)
    if f.include_imu or f.estimator:
        for k in range(n) if f.include_imu else ():
            payload = {
                "gyro_rad_s": gyro[k].tolist(),
                "accel_mps2": accel[k].tolist(),
                "mag_gauss": mag[k].tolist(),
                "temperature_degc": 20.0,
            }
            out.append(("sensors/imu", int(t_us[k]), payload))
    recorded = _run_estimator(f, t_us, gyro, accel, mag) if f.estimator else {}

    # truth and baro on steps 0, every, 2 every...; the companion two steps later
    k_truth = np.arange(0, n, f.every)
    tt = t_s[k_truth]
    ned = truth_ned_m(f, tt)
    vel = np.gradient(ned, tt, axis=0) if len(tt) > 1 else np.zeros_like(ned)
    euler = truth_euler_deg(f, tt)
    quat = _quat_wxyz(np.radians(euler))
    tlla = lla(ned)
    for i, k in enumerate(k_truth):
        out.append(
            (
                "truth",
                int(t_us[k]),
                {
                    "pos_ned_m": ned[i].tolist(),
                    "vel_ned_mps": vel[i].tolist(),
                    "quat_wxyz": quat[i].tolist(),
                    "rates_rad_s": [0.0, 0.0, math.radians(f.yaw_rate_dps)],
                    "euler_deg": euler[i].tolist(),
                    "lat_deg": float(tlla[i, 0]),
                    "lon_deg": float(tlla[i, 1]),
                    "alt_m": float(tlla[i, 2]),  # as sim/telemetry.py writes it
                },
            )
        )
        out.append(
            (
                "sensors/baro",
                int(t_us[k]),
                {
                    "pressure_hpa": 955.0 - 0.12 * float(-ned[i, 2]),
                    "pressure_alt_m": float(tlla[i, 2]),
                    "temperature_degc": 15.0,
                },
            )
        )
    k_comp = np.arange(2 + 11 * f.every, n, f.every)  # from about 0.2 s
    tc = t_s[k_comp]
    cned = truth_ned_m(f, tc)
    cvel = np.gradient(cned, tc, axis=0) if len(tc) > 1 else np.zeros_like(cned)
    ceuler = truth_euler_deg(f, tc)
    valid = tc >= f.valid_after_s
    est_ned = cned + np.array(f.estimate_offset_ned_m)
    est_ned[~valid] += np.array([50.0, 0.0, 0.0])
    est_lla = lla(est_ned)
    err = np.column_stack(
        [
            f.roll_error_amp_deg * np.sin(2 * np.pi * f.roll_error_hz * tc),
            np.full(len(tc), f.pitch_error_deg),
            np.full(len(tc), f.yaw_error_deg),
        ]
    )
    est_euler = ceuler + err
    est_euler[:, 2] = _wrap_deg(est_euler[:, 2])
    est_quat = _quat_wxyz(np.radians(est_euler))
    wps = f.waypoints_ned_m()
    pulses = 1.7 + 0.02 * np.sin(np.outer(tc, [1.0, 1.3, 1.7, 2.1]))
    for i, k in enumerate(k_comp):
        time_us = int(t_us[k])
        flying = f.arm_s <= tc[i] < f.landed_s
        if f.estimator:
            if time_us not in recorded:
                continue
            e_deg, q, rates, bias, cov = recorded[time_us]
        else:
            e_deg, q = est_euler[i].tolist(), est_quat[i].tolist()
            rates, bias, cov = [0.0, 0.0, 0.0], None, [1e-4, 1e-4, 1e-3]
        out.append(
            (
                "estimate/attitude",
                time_us,
                {
                    "estimator": f.estimator or "demo",
                    "quat_wxyz": q,
                    "euler_deg": e_deg,
                    "rates_rad_s": rates,
                    "gyro_bias_rad_s": None if bias is None else list(bias),
                    "covariance_diag": cov,
                },
            )
        )
        out.append(
            (
                "estimate/position",
                time_us,
                {
                    "pos_ned_m": est_ned[i].tolist(),
                    "vel_ned_mps": cvel[i].tolist(),
                    "lat_deg": float(est_lla[i, 0]),
                    "lon_deg": float(est_lla[i, 1]),
                    "alt_m": float(est_lla[i, 2]),  # as companion/telemetry.py writes it
                    "covariance_diag": [0.25, 0.25, 1.0, 0.01, 0.01, 0.02],
                    "position_valid": bool(valid[i]),
                    "innovation": [0.1],
                },
            )
        )
        if tc[i] < f.takeoff_end_s:
            target = wps[1]
        elif tc[i] < f.leg2_end_s:
            target = wps[2]
        elif tc[i] < f.leg3_end_s:
            target = wps[3]
        else:
            target = (f.leg_m, f.leg_m, 0.0)
        out.append(
            (
                "setpoint",
                time_us,
                {
                    "pos_ned_m": list(target) if flying else None,
                    "vel_ned_mps": None,
                    "euler_deg": ceuler[i].tolist() if flying else None,
                    "thrust_n": 22.2 if flying else None,
                },
            )
        )
        pulse = pulses[i].tolist() if flying else [0.0] * 4
        out.append(("actuators", time_us, {"pulse_ms": pulse}))
    # GPS: a fix every 1/gps_hz s, one without a fix at 2 s
    k_gps = np.arange(0, n, int(round(f.imu_hz / f.gps_hz)))
    tg = t_s[k_gps]
    gned = truth_ned_m(f, tg)
    gned[:, :2] += np.array(f.gps_offset_ne_m)
    glla = lla(gned)
    for i, k in enumerate(k_gps):
        no_fix = abs(tg[i] - 2.0) < 1e-9
        out.append(
            (
                "sensors/gps",
                int(t_us[k]),
                {
                    "fix_type": 1 if no_fix else 3,
                    "lat_deg": 0.0 if no_fix else float(glla[i, 0]),
                    "lon_deg": 0.0 if no_fix else float(glla[i, 1]),
                    "alt_m": 0.0 if no_fix else float(glla[i, 2]),
                    "vel_ned_mps": [0.0, 0.0, 0.0],
                    "eph_m": 1.5,
                    "epv_m": 3.0,
                    "satellites_visible": 0 if no_fix else 10,
                },
            )
        )
    # sonar below 4 m, at 10 Hz
    for k in np.arange(0, n, int(round(f.imu_hz / 10))):
        height = float(-truth_ned_m(f, t_s[k : k + 1])[0, 2]) + 0.1
        out.append(("sensors/sonar", int(t_us[k]), {"distance_m": height if height < 4 else None}))
    out += _modes_and_events(f, t_s)
    out.append(
        (
            "meta",
            0,
            {
                "source": "demo",
                "software_version": "0",
                "estimator": f.estimator or "demo",
                "seed": f.seed,
                "parameters": {"imu_hz": f.imu_hz}
                | ({"estimator_params": _settings(f)} if f.estimator else {}),
            },
        )
    )
    out.sort(key=lambda m: m[1])
    return out


def _modes_and_events(f: DemoFlight, t_s: np.ndarray) -> list[tuple[str, int, dict]]:
    out = []

    def us(t: float) -> int:
        return int(round(t * 1e6))

    def event(t: float, text: str, severity: str = "info") -> None:
        out.append(("event", us(t), {"severity": severity, "text": text, "source": "companion"}))

    def mode_at(t: float) -> tuple[str, bool, bool]:
        if t < f.arm_s:
            return "standby", False, True
        if t < f.leg3_end_s:
            return "mission", True, False
        if t < f.landed_s:
            return "land", True, False
        return "land", False, True

    last = None
    next_s = 0.0
    for t in t_s[:: f.every]:
        state = mode_at(float(t))
        if state != last or t >= next_s:
            out.append(
                ("mode", us(float(t)), dict(zip(("mode", "armed", "landed"), state, strict=True)))
            )
            last, next_s = state, float(t) + 1.0
    event(2.0, "gyro calibrated: bias 1.15, -0.57, 0.86 deg/s")
    event(f.arm_s, "armed")
    event(f.arm_s, "mode standby -> mission", "notice")
    event(f.takeoff_end_s, "reached item 1")
    event(f.leg2_end_s, "reached item 2")
    event(f.leg3_end_s, "reached item 3")
    event(f.leg3_end_s, "mode mission -> land (mission item)", "notice")
    event(f.landed_s, "landed")
    if f.failsafe_at_s is not None:
        event(f.failsafe_at_s, "FAILSAFE gcs: no ground-station heartbeat for 5.2 s", "critical")
    return out


def mission_text(f: DemoFlight) -> str:
    """The flight's mission as a QGC WPL 110 file: home, take-off, two waypoints, land."""
    lines = ["QGC WPL 110"]
    h = f.home
    lines.append(f"0\t1\t0\t16\t0\t0\t0\t0\t{h[0]:.8f}\t{h[1]:.8f}\t{h[2]:.3f}\t1")
    lines.append(f"1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t{f.alt_m:.3f}\t1")
    for seq in (2, 3):
        n, e, _ = f.waypoints_ned_m()[seq]
        lat, lon, _ = ned2geodetic(n, e, 0.0, *h)
        lines.append(f"{seq}\t0\t3\t16\t0\t1\t0\t0\t{lat:.9f}\t{lon:.9f}\t{f.alt_m:.3f}\t1")
    lines.append("4\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1")
    return "\n".join(lines) + "\n"


def encoded_messages(f: DemoFlight, vehicle_id: str = "demo"):
    """(key, payload bytes, time_us) of every message, in time order."""
    bus.check_vehicle_id(vehicle_id)
    for topic, time_us, payload in demo_messages(f):
        schema_id = schemas.schema_for(topic).schema_id
        key = f"{bus.KEY_PREFIX}/{vehicle_id}/{topic}"
        yield key, bus.encode_message(schema_id, time_us, payload), time_us


def write_demo_log(out_dir: Path, f: DemoFlight, *, vehicle_id: str = "demo") -> Path:
    """Write the flight through the recorder (``Recorder.record``, no bus) into
    ``out_dir``; returns the MCAP file's path."""
    from logs.recorder import Recorder, RecorderConfig

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    now = [LOG_TIME_BASE_NS]
    recorder = Recorder(
        session=None, config=RecorderConfig(out_dir=out_dir), clock_ns=lambda: now[0]
    )
    for key, data, time_us in encoded_messages(f, vehicle_id):
        now[0] = LOG_TIME_BASE_NS + time_us * 1000
        recorder.record(key, data, now[0])
    summary = recorder.close()
    return summary.files[0].path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python tests/demo_flight.py", description=__doc__)
    parser.add_argument("--out", type=Path, required=True, metavar="DIR")
    parser.add_argument("--estimator", help="record this estimator's output (e.g. cf1, ekf)")
    parser.add_argument("--no-imu", action="store_true", help="leave sensors/imu out")
    parser.add_argument("--repeat-legs", type=int, default=1, metavar="K",
                        help="make the legs K times longer (a longer flight)")  # fmt: skip
    args = parser.parse_args(argv)
    k = max(1, args.repeat_legs)
    flight = DemoFlight(estimator=args.estimator, include_imu=not args.no_imu, leg_m=100.0 * k)
    path = write_demo_log(args.out, flight)
    (args.out / "demo.waypoints").write_text(mission_text(flight))
    print(f"wrote {path} ({flight.duration_s:.0f} s) and {args.out / 'demo.waypoints'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
