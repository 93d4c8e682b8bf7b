"""GPS position Kalman filter on simulated flights: filter against truth, beside raw GPS.

For each hardware profile (``seed``: the report's PMB-648 at 1 Hz with its ADXL345-class
IMU; ``modern``: a u-blox M8/M9-class receiver at 10 Hz with a modern IMU) and each seed,
the vehicle flies sitl/flights.py's "survey" (take off to 10 m, a lawn-mower of 40 m
legs at 5 m/s facing the direction of travel, land; the companion's controller on the
truth) in a light breeze with gusts, three times:

1. nominal: horizontal and vertical position RMSE and 3-D velocity RMSE of the filter
   against truth from 10 s to the end, beside the same for the raw fixes (their ratio
   is what the filter buys);
2. outage: GPS lost from 26 to 36 s, the whole south leg (steady 5 m/s flight between
   its acceleration and its braking): the filter's horizontal error at the end of the
   outage, its own 1-sigma claim, and the error 5 s after the fix returns;
3. glitch: every fix from 50 to 53 s (the last north leg) jumps 50 m north: the largest
   horizontal error of the filter in and after the window, and how many fixes it
   rejected.

The filter runs both mechanisations on the same recorded flights: ``inertial``
(accelerometer rotated into NED by the attitude) and ``thrust`` (thrust from the
commanded pulses through the motor model (3.1), k_T and mass from companion.model). The
attitude it is given is, by default (``--attitude perturbed``), the truth with an error
standing for an attitude estimator's: first-order Gauss-Markov roll and pitch errors
(1 degree rms seed, 0.3 degree modern, 10 s correlation) and a heading error (3 / 1
degree, 30 s), about the body's axes;
``--attitude truth`` gives it the truth.

Errors are measured in geodetic terms: the filter's NED (about its own origin) goes to
lat/lon/alt and then to NED about the simulator's home, so that the origin's own error
counts against the filter, as it would against a vehicle.

    python bench/gps_kf.py [--seeds 1 2 3] [--profiles seed modern] [--json FILE]
        [--predictions inertial thrust] [--attitude perturbed|truth] [--wind N,E:SIGMA]

--json writes one row per (profile, seed, mechanisation); "default" marks the rows of
the filter's default mechanisation. Costs per call (predict, update_gps, update_baro) are
the best of five tight loops of 5000 calls, and go into every row.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from companion.gps_kf import (  # noqa: E402
    RECEIVERS,
    GpsKalmanFilter,
    GpsKfParams,
    hardware_params,
)
from companion.model import VehicleModel  # noqa: E402
from core import geodesy  # noqa: E402
from sim.sensors import IMU_PROFILES  # noqa: E402
from sim.vehicle import Faults, Window  # noqa: E402
from sitl.flights import FlightData, fly  # noqa: E402

MANOEUVRE = "survey"
FLIGHT_S = 80.0
EVAL_FROM_S = 10.0
OUTAGE = Window(26.0, 36.0)
GLITCH = Window(50.0, 53.0)
BARO_EVERY = 10  # barometer read at 25 Hz
DEFAULT_WIND = "2,1:0.7"  # a light breeze, 2.2 m/s from the south-south-west, 0.7 m/s gusts
ATTITUDE_ERROR = {  # tilt rms, heading rms (rad), correlation times (s)
    "seed": (math.radians(1.0), math.radians(3.0), 10.0, 30.0),
    "modern": (math.radians(0.3), math.radians(1.0), 10.0, 30.0),
}


def fly_profile(profile: str, seed: int, faults: Faults, wind: str | None) -> FlightData:
    return fly(
        sensor_profile=profile, gps_profile=profile, seed=seed, manoeuvre=MANOEUVRE,
        duration_s=FLIGHT_S, wind=wind, faults=faults,
    )  # fmt: skip


# ------------------------------------------------------------------------ attitude
def _quat_multiply(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def attitude_stream(flight: FlightData, mode: str, seed: int) -> np.ndarray:
    """The attitude the filter is given: truth, or truth with an estimator-like error."""
    if mode == "truth":
        return flight.quat_wxyz
    tilt_rms, yaw_rms, tilt_tau, yaw_tau = ATTITUDE_ERROR[flight.sensor_profile]
    rng = np.random.default_rng(1000 + seed)
    dt = 1.0 / flight.imu_hz
    sigma = np.array([tilt_rms, tilt_rms, yaw_rms])
    decay = np.exp(-dt / np.array([tilt_tau, tilt_tau, yaw_tau]))
    error = sigma * rng.standard_normal(3)
    out = np.empty_like(flight.quat_wxyz)
    for k, q in enumerate(flight.quat_wxyz):
        error = decay * error + sigma * np.sqrt(1.0 - decay**2) * rng.standard_normal(3)
        angle = float(np.linalg.norm(error))
        axis = error / angle if angle > 0 else error
        # the estimate = the truth turned by a small rotation about the body's axes:
        # roll and pitch errors stay with the body as it yaws, as an estimator's do
        dq = (math.cos(angle / 2), *(math.sin(angle / 2) * axis))
        out[k] = _quat_multiply(q, dq)
    return out


# ---------------------------------------------------------------------------- replay
def thrust_stream(flight: FlightData, model: VehicleModel) -> np.ndarray:
    """Total thrust the companion can compute: the commanded pulses through (3.1)."""
    decay = math.exp(-1.0 / flight.imu_hz / model.motor_time_constant_s)
    k_w, k_t = model.motor_gain_rad_s_per_ms, model.thrust_coeff_n_per_rad2s2
    target = k_w * np.clip(flight.pulse_ms, model.pulse_min_ms, model.pulse_max_ms)
    omega = np.zeros(4)
    thrust = np.zeros(len(flight.t_s))
    for k in range(len(flight.t_s)):
        omega = target[k] + (omega - target[k]) * decay  # (3.1), exact over one step
        thrust[k] = k_t * float(omega @ omega)
    return thrust


def run_filter(flight: FlightData, prediction: str, quats: np.ndarray, thrust: np.ndarray) -> dict:
    """Feed one flight to a filter as the companion would, sample by sample."""
    profile = flight.sensor_profile
    sonar_offset_m = IMU_PROFILES[profile].sonar_height_landed_m
    params = hardware_params(profile, prediction=prediction, sonar_offset_m=sonar_offset_m)
    kf = GpsKalmanFilter(params=params)
    n = len(flight.t_s)
    time_us = np.round(flight.t_s * 1e6).astype(int)
    fix_at = {int(round(t * flight.imu_hz)) - 1: i for i, t in enumerate(flight.gps_t_s)}
    speed, course = geodesy.ned2speed_course(
        flight.gps_vel_ned_mps[:, 0], flight.gps_vel_ned_mps[:, 1]
    )
    est = np.full((n, 6), np.nan)
    sigma = np.full(n, np.nan)
    valid = np.zeros(n, dtype=bool)
    gps_index, gps_status = [], []
    predict_s = 0.0
    for k in range(n):
        q = tuple(quats[k])
        t0 = time.perf_counter()
        kf.predict(
            time_us=int(time_us[k]), quat_wxyz=q, accel_body_mps2=flight.accel_mps2[k],
            thrust_n=float(thrust[k]), landed=bool(flight.on_ground[k]),
        )  # fmt: skip
        predict_s += time.perf_counter() - t0
        i = fix_at.get(k)
        if i is not None:
            result = kf.update_gps(
                time_us=int(time_us[k]), fix_type=int(flight.gps_fix_type[i]),
                lat_deg=float(flight.gps_lat_deg[i]), lon_deg=float(flight.gps_lon_deg[i]),
                alt_msl_m=float(flight.gps_alt_m[i]), speed_mps=float(speed[i]),
                course_deg=float(course[i]), vel_down_mps=float(flight.gps_vel_ned_mps[i, 2]),
                eph_m=float(flight.gps_eph_m[i]), epv_m=float(flight.gps_epv_m[i]),
            )  # fmt: skip
            if flight.gps_fix_type[i] >= 3:
                gps_index.append((i, k))
                gps_status.append(result.position.value)
        if not math.isnan(flight.sonar_m[k]):
            kf.update_sonar(time_us=int(time_us[k]), range_m=float(flight.sonar_m[k]), quat_wxyz=q)
        if k % BARO_EVERY == 0:
            kf.update_baro(time_us=int(time_us[k]), baro_alt_m=float(flight.baro_alt_m[k]))
        if kf.initialised:
            est[k] = kf.x[:6]
            sigma[k] = kf.horizontal_sigma_m
            valid[k] = kf.position_valid
    # filter NED (its origin) -> geodetic -> NED about the simulator's home
    ok = ~np.isnan(est[:, 0])
    pos = np.full((n, 3), np.nan)
    vel = np.full((n, 3), np.nan)
    lat, lon, alt = geodesy.ned2geodetic(est[ok, 0], est[ok, 1], est[ok, 2], *kf.origin)
    pos[ok] = np.column_stack(geodesy.geodetic2ned(lat, lon, alt, *flight.home))
    # velocity: rotate from the filter's origin frame into the home frame (~1e-6 apart)
    vx, vy, vz = geodesy.ned2ecef_velocity(est[ok, 3], est[ok, 4], est[ok, 5], *kf.origin[:2])
    vel[ok] = np.column_stack(geodesy.ecef2ned_velocity(vx, vy, vz, *flight.home[:2]))
    fixes = np.array([i for i, _ in gps_index])
    gps_pos = np.column_stack(
        geodesy.geodetic2ned(
            flight.gps_lat_deg[fixes], flight.gps_lon_deg[fixes], flight.gps_alt_m[fixes],
            *flight.home,
        )
    )  # fmt: skip
    return {
        "pos": pos, "vel": vel, "sigma": sigma, "valid": valid, "gps_pos": gps_pos,
        "gps_vel": flight.gps_vel_ned_mps[fixes], "gps_index": np.array([k for _, k in gps_index]),
        "gps_status": gps_status, "predict_us": predict_s / n * 1e6, "counts": dict(kf.counts),
    }  # fmt: skip


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values))) if len(values) else math.nan


def nominal_metrics(flight: FlightData, out: dict) -> dict:
    t = flight.t_s
    window = (t >= EVAL_FROM_S) & ~np.isnan(out["pos"][:, 0])
    err = out["pos"][window] - flight.pos_ned_m[window]
    verr = out["vel"][window] - flight.vel_ned_mps[window]
    gi = out["gps_index"]
    gwin = t[gi] >= EVAL_FROM_S
    gerr = out["gps_pos"][gwin] - flight.pos_ned_m[gi[gwin]]
    gverr = out["gps_vel"][gwin] - flight.vel_ned_mps[gi[gwin]]
    kf_h = _rms(err[:, 0] ** 2 + err[:, 1] ** 2)
    gps_h = _rms(gerr[:, 0] ** 2 + gerr[:, 1] ** 2)
    return {
        "kf_h_rmse_m": kf_h,
        "gps_h_rmse_m": gps_h,
        "h_ratio": kf_h / gps_h,
        "kf_v_rmse_m": _rms(err[:, 2] ** 2),
        "gps_v_rmse_m": _rms(gerr[:, 2] ** 2),
        "kf_vel_rmse_mps": _rms(np.sum(verr**2, axis=1)),
        "gps_vel_rmse_mps": _rms(np.sum(gverr**2, axis=1)),
        "valid_fraction": float(np.mean(out["valid"][t >= EVAL_FROM_S])),
    }


def outage_metrics(flight: FlightData, out: dict) -> dict:
    t = flight.t_s
    end = int(np.searchsorted(t, OUTAGE.end_s)) - 1
    after = int(np.searchsorted(t, OUTAGE.end_s + 5.0))
    herr = np.hypot(*(out["pos"][:, :2] - flight.pos_ned_m[:, :2]).T)
    inside = (t >= OUTAGE.start_s) & (t < OUTAGE.end_s)
    return {
        "outage_err_m": float(herr[end]),
        "outage_sigma_m": float(out["sigma"][end]),
        "outage_valid_at_end": bool(out["valid"][end]),
        "outage_valid_fraction": float(np.mean(out["valid"][inside])),
        "recovery_err_m": float(herr[after]),
    }


def glitch_metrics(flight: FlightData, out: dict) -> dict:
    t = flight.t_s
    herr = np.hypot(*(out["pos"][:, :2] - flight.pos_ned_m[:, :2]).T)
    span = (t >= GLITCH.start_s) & (t < GLITCH.end_s + 5.0)
    in_window = [
        s
        for s, k in zip(out["gps_status"], out["gps_index"], strict=True)
        if GLITCH.start_s <= t[k] < GLITCH.end_s
    ]
    return {
        "glitch_max_err_m": float(np.max(herr[span])),
        "glitch_fixes": len(in_window),
        "glitch_rejected": sum(s == "gated" for s in in_window),
    }


def call_costs_us(calls: int = 5000, repeats: int = 5) -> dict:
    """Cost of each filter call in a tight loop (inertial, after start): the best of
    ``repeats`` runs of ``calls`` calls, in microseconds (the machine is shared: the
    best run is the one least disturbed)."""
    kf = GpsKalmanFilter(params=hardware_params("modern"))
    kf.set_origin(51.8935, -8.492, 20.0)
    level, accel = (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, -9.81)
    kf.predict(time_us=0, quat_wxyz=level, accel_body_mps2=accel)
    kf.update_gps(
        time_us=0, fix_type=3, lat_deg=51.8935, lon_deg=-8.492, alt_msl_m=20.0, speed_mps=0.0,
        course_deg=0.0,
    )  # fmt: skip
    quat, accel = (0.999, 0.01, 0.02, 0.03), (0.1, -0.2, -9.8)
    clock = {"t_us": 0}

    def predict():
        clock["t_us"] += 4000
        kf.predict(time_us=clock["t_us"], quat_wxyz=quat, accel_body_mps2=accel)

    def gps():
        predict()
        kf.update_gps(
            time_us=clock["t_us"], fix_type=3, lat_deg=51.8935, lon_deg=-8.492, alt_msl_m=20.0,
            speed_mps=0.1, course_deg=10.0, vel_down_mps=0.0, eph_m=1.5, epv_m=2.5,
        )  # fmt: skip

    def baro():
        predict()
        kf.update_baro(time_us=clock["t_us"], baro_alt_m=20.0)

    costs = {}
    for name, call in (("predict_us", predict), ("gps_us", gps), ("baro_us", baro)):
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(calls):
                call()
            best = min(best, (time.perf_counter() - t0) / calls * 1e6)
        costs[name] = best
    costs["gps_us"] -= costs["predict_us"]  # each gps/baro call above also predicts once
    costs["baro_us"] -= costs["predict_us"]
    return costs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--profiles", nargs="+", default=["seed", "modern"], choices=list(RECEIVERS))
    ap.add_argument("--predictions", nargs="+", default=["inertial", "thrust"],
                    choices=["inertial", "thrust"])  # fmt: skip
    ap.add_argument("--attitude", default="perturbed", choices=["perturbed", "truth"])
    ap.add_argument("--wind", default=DEFAULT_WIND,
                    help="N,E[,D][:SIGMA[:TAU]] m/s as quad-sim takes it, or 'none'")  # fmt: skip
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    wind = None if args.wind == "none" else args.wind
    model = VehicleModel()
    rows = []
    header = (
        f"{'profile':>7} {'seed':>4} {'predict':>8} {'kf_h':>6} {'gps_h':>6} {'ratio':>5} "
        f"{'kf_v':>6} {'gps_v':>6} {'kf_vel':>6} {'gps_vel':>7} {'outage':>6} {'1-sig':>5} "
        f"{'recov':>5} {'glitch':>6} {'rej':>5} {'valid':>5}"
    )
    print(header)
    for profile in args.profiles:
        for seed in args.seeds:
            flights = {
                "nominal": fly_profile(profile, seed, Faults(), wind),
                "outage": fly_profile(profile, seed, Faults(gps_loss=(OUTAGE,)), wind),
                "glitch": fly_profile(profile, seed, Faults(gps_glitch=(GLITCH,)), wind),
            }
            for prediction in args.predictions:
                row = {"profile": profile, "seed": seed, "prediction": prediction,
                       "attitude": args.attitude, "wind": args.wind,
                       "default": prediction == GpsKfParams().prediction}  # fmt: skip
                for kind, flight in flights.items():
                    quats = attitude_stream(flight, args.attitude, seed)
                    out = run_filter(flight, prediction, quats, thrust_stream(flight, model))
                    if kind == "nominal":
                        row.update(nominal_metrics(flight, out))
                        row["predict_in_loop_us"] = out["predict_us"]
                    elif kind == "outage":
                        row.update(outage_metrics(flight, out))
                    else:
                        row.update(glitch_metrics(flight, out))
                rows.append(row)
                print(
                    f"{profile:>7} {seed:>4} {prediction:>8} {row['kf_h_rmse_m']:6.2f} "
                    f"{row['gps_h_rmse_m']:6.2f} {row['h_ratio']:5.2f} {row['kf_v_rmse_m']:6.2f} "
                    f"{row['gps_v_rmse_m']:6.2f} {row['kf_vel_rmse_mps']:6.3f} "
                    f"{row['gps_vel_rmse_mps']:7.3f} {row['outage_err_m']:6.2f} "
                    f"{row['outage_sigma_m']:5.2f} {row['recovery_err_m']:5.2f} "
                    f"{row['glitch_max_err_m']:6.2f} "
                    f"{row['glitch_rejected']:>2}/{row['glitch_fixes']:<2} "
                    f"{row['valid_fraction']:5.2f}",
                    flush=True,
                )
    print("\nmean over seeds (ratio = filter / raw GPS horizontal RMSE)")
    summary = []
    for profile in args.profiles:
        for prediction in args.predictions:
            mine = [r for r in rows if r["profile"] == profile and r["prediction"] == prediction]
            keys = ("kf_h_rmse_m", "gps_h_rmse_m", "h_ratio", "kf_v_rmse_m", "kf_vel_rmse_mps",
                    "outage_err_m", "glitch_max_err_m")  # fmt: skip
            mean = {k: statistics.fmean(r[k] for r in mine) for k in keys}
            summary.append({"profile": profile, "prediction": prediction, **mean})
            print(
                f"{profile:>7} {prediction:>8}  ratio {mean['h_ratio']:.2f}  "
                f"kf_h {mean['kf_h_rmse_m']:.2f} m  kf_v {mean['kf_v_rmse_m']:.2f} m  "
                f"vel {mean['kf_vel_rmse_mps']:.3f} m/s  outage {mean['outage_err_m']:.2f} m  "
                f"glitch max {mean['glitch_max_err_m']:.2f} m"
            )
    costs = call_costs_us()
    print(
        f"\ncost per call (best of 5 x 5000): predict {costs['predict_us']:.1f} us, "
        f"update_gps {costs['gps_us']:.1f} us, update_baro {costs['baro_us']:.1f} us"
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        for row in rows:
            row.update(costs)
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
