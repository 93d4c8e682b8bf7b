"""Closed-loop figures of companion.control flying the simulated vehicle, in process.

    python bench/control.py [--json FILE]

Scenarios (the tests in tests/flight/test_control_flight.py fly the same functions):
- attitude steps with truth feedback: roll and pitch 10 deg, yaw 45 deg (figure 7.3):
  2 % settling time and overshoot;
- hover with seed sensor noise and an attitude estimator of companion.attitude in the
  loop (gyro bias from 2 s at rest), altitude from the sonar, horizontal position truth:
  largest altitude error and tilt after take-off;
- a 100 m straight leg at 5 m/s, 30 deg east of north: cross-track RMSE with truth
  feedback, and with the modern sensors, the modern GPS and companion.gps_kf (attitude
  truth, position, velocity and altitude from the filter);
- a 5 m/s wind step while holding position: largest excursion, error at the end of the
  gust, overshoot after it stops;
- the cost of one FlightController.update.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from companion import pipeline  # noqa: E402
from companion.control import (  # noqa: E402
    AttitudeSetpoint,
    FlightController,
    Mission,
    PositionSetpoint,
    Waypoint,
)
from sim.vehicle import Faults, Vehicle, VehicleConfig, Window  # noqa: E402

CONTROL_HZ = 50.0
GYRO_CAL_S = 2.0  # gyro bias from rest before take-off (19.2), when an estimator flies

# Estimator parameters for flight. The defaults of companion.attitude come from the
# report's bench data (a hand-held IMU, whose accelerometer sees gravity). On a flying
# quad-rotor the accelerometer sees thrust and drag, nearly along body z whatever the
# tilt, so a tilt correction that trusts it within a second levels the estimate while
# the vehicle is tilted, and position control through such an estimate oscillates and
# crashes (measured: every estimator at its defaults except the EKF, which hovers with
# 7 deg of tilt). The flight settings trust the gyroscope over seconds instead; they are
# the companion's, kept in one place.
FLIGHT_ESTIMATOR_PARAMS = pipeline.FLIGHT_ESTIMATOR_PARAMS


@dataclass(frozen=True, slots=True)
class _Att:
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]


@dataclass
class Trace:
    """One closed-loop flight: truth at each control period, and the controller status."""

    t_s: list[float] = field(default_factory=list)
    pos_ned_m: list[tuple] = field(default_factory=list)
    vel_ned_mps: list[tuple] = field(default_factory=list)
    euler_rad: list[tuple] = field(default_factory=list)
    waypoint_index: list[int] = field(default_factory=list)
    done: list[bool] = field(default_factory=list)
    landed: list[bool] = field(default_factory=list)
    thrust_cmd_n: list[float] = field(default_factory=list)
    hard_landings: int = 0

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.array(self.t_s),
            "pos": np.array(self.pos_ned_m),
            "vel": np.array(self.vel_ned_mps),
            "euler": np.array(self.euler_rad),
            "index": np.array(self.waypoint_index),
            "done": np.array(self.done),
            "landed": np.array(self.landed),
            "thrust_cmd": np.array(self.thrust_cmd_n),
        }


def closed_loop(
    *,
    config: VehicleConfig,
    script: Callable[[float], object],
    duration_s: float,
    estimator: str | None = None,
    altitude: str = "truth",
    position: str = "truth",
    gps_kf_profile: str | None = None,
    estimator_params: dict | None = None,
) -> Trace:
    """Fly `script(t_s) -> set-point` (t_s from take-off) for duration_s.

    estimator: None feeds truth attitude, else a companion.attitude name (the gyro bias
    is first averaged over GYRO_CAL_S at rest, motors off). altitude: "truth" or "sonar"
    (tilt-corrected range, NaN between readings) or "gps_kf". position: "truth" or
    "gps_kf" (companion.gps_kf, receiver profile gps_kf_profile)."""
    veh = Vehicle(config)
    decimation = max(1, round(config.imu_hz / CONTROL_HZ))
    fc = FlightController(ts_s=decimation / config.imu_hz)
    est = kf = None
    bias = (0.0, 0.0, 0.0)
    sonar_offset = 0.0  # the sonar's reading on the ground (its height on the frame)
    t_fly = 0.0
    if estimator is not None or altitude == "sonar":
        # At rest, motors off: gyro bias (19.2) and the sonar's reading on the ground.
        n_cal = round(GYRO_CAL_S * config.imu_hz)
        acc = np.zeros(3)
        ranges = []
        for _ in range(n_cal):
            s = veh.step(None)
            acc += s.gyro_rad_s
            if s.sonar_m is not None:
                ranges.append(s.sonar_m)
        bias = tuple(acc / n_cal)
        sonar_offset = float(np.mean(ranges)) if ranges else 0.0
        t_fly = veh.time_s
    if estimator is not None:
        from companion.attitude import make_estimator

        est = make_estimator(
            estimator,
            declination_rad=math.radians(config.mag_field.declination_deg),
            **(estimator_params or {}),
        )
    if position == "gps_kf" or altitude == "gps_kf":
        from companion.gps_kf import RECEIVERS, GpsKalmanFilter, GpsKfParams

        kf = GpsKalmanFilter(params=GpsKfParams(receiver=RECEIVERS[gps_kf_profile or "seed"]))
        kf.set_origin(*config.home)
    dt = 1.0 / config.imu_hz
    trace = Trace()
    sample = veh.last_sample
    pulse = None
    sonar_alt = math.nan
    last_sonar = 0.0  # the vehicle starts on the ground
    for k in range(round(duration_s * config.imu_hz)):
        tr = veh.truth
        if est is not None:
            gyro = tuple(g - b for g, b in zip(sample.gyro_rad_s, bias, strict=True))
            torque = fc.status.torque_cmd_nm if fc.status else None
            e = est.update(gyro, sample.accel_mps2, sample.mag_gauss, dt_s=dt, motor_input=torque)
            att = _Att(e.roll_rad, e.pitch_rad, e.yaw_rad, e.rates_rad_s)
            quat = e.quat_wxyz
        else:
            att = _Att(*tr.euler_rad, tr.rates_rad_s)
            quat = tr.quat_wxyz
        if kf is not None:
            t_us = sample.time_us
            kf.predict(time_us=t_us, quat_wxyz=quat, accel_body_mps2=sample.accel_mps2)
            if (g := sample.gps) is not None:
                kf.update_gps(
                    time_us=g.time_us, fix_type=g.fix_type, lat_deg=g.lat_deg,
                    lon_deg=g.lon_deg, alt_msl_m=g.alt_msl_m, speed_mps=g.speed_mps,
                    course_deg=g.course_deg, vel_down_mps=g.vel_ned_mps[2], eph_m=g.eph_m,
                    epv_m=g.epv_m, satellites=g.satellites,
                )  # fmt: skip
            if sample.sonar_new:
                kf.update_sonar(time_us=t_us, range_m=sample.sonar_m, quat_wxyz=quat)
            kf.update_baro(time_us=t_us, baro_alt_m=sample.baro_alt_m)
        if sample.sonar_m is not None:
            tilt = math.cos(att.roll_rad) * math.cos(att.pitch_rad)
            sonar_alt = sample.sonar_m * tilt - sonar_offset
            last_sonar = sonar_alt
        elif sample.sonar_new and last_sonar < 1.0:
            sonar_alt = 0.0  # no echo while the last one was low: closer than its 2 cm
        if k % decimation == 0:
            pos, vel = list(tr.pos_ned_m), list(tr.vel_ned_mps)
            if position == "gps_kf":
                pos[:2], vel = list(kf.pos_ned_m[:2]), list(kf.vel_ned_mps)
            if altitude == "sonar":
                pos[2] = -sonar_alt  # NaN until the next reading: the observer predicts
                sonar_alt = math.nan
            elif altitude == "gps_kf":
                pos[2] = float(kf.pos_ned_m[2])
            pulse = fc.update(att, pos, vel, script(veh.time_s - t_fly))
            trace.t_s.append(veh.time_s - t_fly)
            trace.pos_ned_m.append(tr.pos_ned_m)
            trace.vel_ned_mps.append(tr.vel_ned_mps)
            trace.euler_rad.append(tr.euler_rad)
            trace.waypoint_index.append(fc.status.waypoint_index)
            trace.done.append(fc.status.done)
            trace.landed.append(fc.status.landed)
            trace.thrust_cmd_n.append(fc.status.thrust_cmd_n)
        sample = veh.step(tuple(pulse))
    trace.hard_landings = len(veh.hard_landings)
    return trace


# ----------------------------------------------------------------------------- scenarios
STEP_AT_S = 6.0  # after take-off to 5 m and a settled hover


def attitude_step(axis: int, step_deg: float, *, imu_hz: float = 250.0) -> dict:
    """A step of `step_deg` in roll (0), pitch (1) or yaw (2) with truth feedback at 5 m;
    settling time to within 2 % of the step, overshoot in % of the step."""
    step = math.radians(step_deg)

    def script(t: float) -> AttitudeSetpoint:
        ref = [0.0, 0.0, 0.0]
        if t >= STEP_AT_S:
            ref[axis] = step
        return AttitudeSetpoint(roll_rad=ref[0], pitch_rad=ref[1], yaw_rad=ref[2], alt_m=5.0)

    tr = closed_loop(
        config=VehicleConfig(imu_hz=imu_hz, noise=False), script=script, duration_s=STEP_AT_S + 4
    ).arrays()
    t, y = tr["t"], tr["euler"][:, axis]
    after = t >= STEP_AT_S
    outside = np.nonzero(after & (np.abs(y - step) > 0.02 * abs(step)))[0]
    settle = float(t[outside[-1]] - STEP_AT_S + (t[1] - t[0])) if len(outside) else 0.0
    overshoot = float(max(0.0, (np.max(np.sign(step) * y[after]) - abs(step)) / abs(step)))
    alt = -tr["pos"][:, 2]
    return {
        "settle_s": settle,
        "overshoot_pct": 100.0 * overshoot,
        "alt_dev_m": float(np.max(np.abs(alt[after] - 5.0))),
    }


def hover_with_estimator(
    estimator: str,
    *,
    seed: int = 0,
    duration_s: float = 20.0,
    alt_m: float = 2.0,
    estimator_params: dict | None = None,
) -> dict:
    """Hover at alt_m with seed sensor noise, the estimator in the loop (with
    FLIGHT_ESTIMATOR_PARAMS unless estimator_params is given), sonar altitude and truth
    horizontal position; errors after the first 8 s (take-off and settling)."""
    sp = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=alt_m, yaw_rad=0.0)
    tr = closed_loop(
        config=VehicleConfig(seed=seed, sensor_profile="seed", gps_profile="seed"),
        script=lambda t: sp,
        duration_s=duration_s,
        estimator=estimator,
        altitude="sonar",
        estimator_params=(
            FLIGHT_ESTIMATOR_PARAMS.get(estimator, {})
            if estimator_params is None
            else estimator_params
        ),
    ).arrays()
    m = tr["t"] >= 8.0
    e = tr["euler"][m]
    tilt = np.degrees(np.arccos(np.cos(e[:, 0]) * np.cos(e[:, 1])))
    alt_err = np.abs(-tr["pos"][m, 2] - alt_m)
    return {
        "alt_err_max_m": float(alt_err.max()),
        "alt_err_rms_m": float(np.sqrt(np.mean(alt_err**2))),
        "tilt_max_deg": float(tilt.max()),
        "horizontal_max_m": float(np.max(np.hypot(tr["pos"][m, 0], tr["pos"][m, 1]))),
    }


LEG_COURSE_DEG = 30.0
LEG_LENGTH_M = 100.0


def straight_leg(
    *, feedback: str = "truth", seed: int = 0, speed_mps: float = 5.0, imu_hz: float = 250.0
) -> dict:
    """Take off to 10 m, then the leg from (0, 0) 100 m towards 30 deg east of north at
    speed_mps. feedback "truth", or "gps_kf": modern IMU and GPS with companion.gps_kf
    (attitude truth). Cross-track error of the true position from the line while flying
    the leg (waypoint 1), RMSE and largest."""
    c, s = math.cos(math.radians(LEG_COURSE_DEG)), math.sin(math.radians(LEG_COURSE_DEG))
    mission = Mission(
        waypoints=(
            Waypoint(north_m=0.0, east_m=0.0, alt_m=10.0, speed_mps=speed_mps),
            Waypoint(north_m=LEG_LENGTH_M * c, east_m=LEG_LENGTH_M * s, alt_m=10.0,
                     speed_mps=speed_mps),
        ),
        yaw_mode="travel",
    )  # fmt: skip
    takeoff = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=10.0, yaw_rad=0.0)
    t_leg = 8.0

    def script(t: float):
        return takeoff if t < t_leg else mission

    kw = {}
    profile = "seed"
    if feedback == "gps_kf":
        kw = {"position": "gps_kf", "altitude": "gps_kf", "gps_kf_profile": "modern"}
        profile = "modern"
    elif feedback != "truth":
        raise ValueError(f"feedback must be 'truth' or 'gps_kf', got {feedback!r}")
    duration = t_leg + LEG_LENGTH_M / speed_mps + 10.0
    cfg = VehicleConfig(seed=seed, sensor_profile=profile, gps_profile=profile,
                        noise=feedback != "truth", imu_hz=imu_hz)  # fmt: skip
    tr = closed_loop(config=cfg, script=script, duration_s=duration, **kw).arrays()
    on_leg = (tr["t"] >= t_leg) & (tr["index"] == 1) & ~tr["done"]
    p = tr["pos"][on_leg]
    cross = c * p[:, 1] - s * p[:, 0]  # right of the line through the origin
    along = c * p[:, 0] + s * p[:, 1]
    speed = np.hypot(tr["vel"][on_leg, 0], tr["vel"][on_leg, 1])
    done = tr["done"]
    return {
        "xtrack_rmse_m": float(np.sqrt(np.mean(cross**2))),
        "xtrack_max_m": float(np.max(np.abs(cross))),
        "max_speed_mps": float(speed.max()),
        "along_reached_m": float(along.max()),
        "reached": bool(done.any()),
        "leg_time_s": float(on_leg.sum() / CONTROL_HZ),
    }


def wind_step(*, wind_mps: float = 5.0, gust_s: float = 20.0, seed: int = 0) -> dict:
    """Hold position at 10 m; a wind of wind_mps from the west (blowing east) starts at
    t = 10 s and stops gust_s later. Largest excursion during the gust, error at its end,
    largest excursion (overshoot, upwind) after it stops, error at the end."""
    start = 10.0
    faults = Faults(gust=(Window(start, start + gust_s),), gust_ned_mps=(0.0, wind_mps, 0.0))
    sp = PositionSetpoint(north_m=0.0, east_m=0.0, alt_m=10.0, yaw_rad=0.0)
    tr = closed_loop(
        config=VehicleConfig(seed=seed, noise=False, faults=faults),
        script=lambda t: sp,
        duration_s=start + 2 * gust_s,
    ).arrays()
    t, p = tr["t"], tr["pos"]
    dist = np.hypot(p[:, 0], p[:, 1])
    during = (t >= start) & (t < start + gust_s)
    after = t >= start + gust_s
    end_gust = np.nonzero(during)[0][-1]
    return {
        "gust_max_m": float(dist[during].max()),
        "gust_end_err_m": float(dist[end_gust]),
        "after_max_m": float(dist[after].max()),
        "after_upwind_max_m": float(max(0.0, -p[after, 1].min())),
        "final_err_m": float(dist[-1]),
    }


def update_cost_us(n: int = 2000) -> dict:
    """Wall time of FlightController.update on a mission, median and 99th percentile."""
    fc = FlightController()
    mission = Mission(waypoints=(Waypoint(north_m=100.0, east_m=50.0, alt_m=10.0),))
    att = _Att(0.01, -0.02, 0.3, (0.01, 0.0, -0.01))
    times = []
    for k in range(n):
        pos = (0.05 * k, 0.02 * k, -10.0)
        t0 = time.perf_counter()
        fc.update(att, pos, (2.5, 1.0, 0.0), mission)
        times.append(time.perf_counter() - t0)
    us = np.array(times) * 1e6
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, help="write the results as JSON")
    ap.add_argument("--estimators", nargs="*", default=["ekf", "cf2", "static_kf"])
    args = ap.parse_args(argv)
    out: dict[str, float | bool] = {}
    for name, axis, deg in (("roll", 0, 10.0), ("pitch", 1, 10.0), ("yaw", 2, 45.0)):
        r = attitude_step(axis, deg)
        out[f"{name}_settle_s"] = r["settle_s"]
        out[f"{name}_overshoot_pct"] = r["overshoot_pct"]
    for name in args.estimators:
        try:
            r = hover_with_estimator(name)
        except ImportError as exc:
            print(f"hover with {name}: skipped ({exc})", file=sys.stderr)
            continue
        out[f"hover_{name}_alt_err_m"] = r["alt_err_max_m"]
        out[f"hover_{name}_tilt_max_deg"] = r["tilt_max_deg"]
    if args.estimators and f"hover_{args.estimators[0]}_alt_err_m" in out:
        out["hover_alt_err_m"] = out[f"hover_{args.estimators[0]}_alt_err_m"]
    r = straight_leg(feedback="truth")
    out["leg_xtrack_rmse_truth_m"] = r["xtrack_rmse_m"]
    out["leg_xtrack_max_truth_m"] = r["xtrack_max_m"]
    try:
        r = straight_leg(feedback="gps_kf")
        out["leg_xtrack_rmse_est_m"] = r["xtrack_rmse_m"]
        out["leg_xtrack_max_est_m"] = r["xtrack_max_m"]
    except ImportError as exc:
        print(f"leg with the GPS filter: skipped ({exc})", file=sys.stderr)
    r = wind_step()
    out |= {f"wind_{k}": v for k, v in r.items()}
    out |= {f"update_{k}": v for k, v in update_cost_us().items()}
    width = max(len(k) for k in out)
    for k, v in out.items():
        print(f"{k:<{width}}  {v:.3f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
