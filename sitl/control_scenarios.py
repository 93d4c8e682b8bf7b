"""Closed-loop scenarios of companion.control flying the simulated vehicle, in process.

bench/control.py prints their figures; tests/flight/test_control_flight.py holds them
to bounds. Each flies a `sitl.closed_loop.ControlLoop` and returns a dict of figures:

- `attitude_step`: roll and pitch 10 deg, yaw 45 deg with truth feedback (figure 7.3):
  2 % settling time and overshoot;
- `hover_with_estimator`: hover with seed sensor noise and an attitude estimator of
  companion.attitude in the loop (gyro bias from 2 s at rest), altitude from the sonar,
  horizontal position truth: largest altitude error and tilt after take-off;
- `straight_leg`: a 100 m leg at 5 m/s, 30 deg east of north: cross-track RMSE with
  truth feedback, or with the modern sensors, the modern GPS and companion.gps_kf
  (attitude truth, position, velocity and altitude from the filter);
- `wind_step`: a 5 m/s wind step while holding position: largest excursion, error at
  the end of the gust, overshoot after it stops.
"""

from __future__ import annotations

import math

import numpy as np

from companion.control import AttitudeSetpoint, Mission, PositionSetpoint, Waypoint
from companion.pipeline import FLIGHT_ESTIMATOR_PARAMS
from sim.vehicle import Faults, VehicleConfig, Window
from sitl.closed_loop import CONTROL_HZ, closed_loop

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
