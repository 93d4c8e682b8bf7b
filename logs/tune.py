"""``quad-logs tune``: the report's tuning procedures (companion/attitude/tuning.py) on a
log that has a reference (truth), and the RMSE gained.

- cf1: grid search on tau (Algorithm 1 with one parameter, 4.20, 4.21) on roll and on
  pitch, with theta_a the accelerometer's tilt (3.17) and the rate the gyro's Euler rate
  (3.19); the filter has one tau for both axes, so the tau with the least summed squared
  RMSE is kept.
- cf2: grid search on (Kp, Ki) (Algorithms 1 and 2) the same way, and the least-squares
  fit (4.18)-(4.19), corrected, for comparison.
- static_kf, kinematic_kf, ekf: golden-section search in log space on one process-noise
  parameter with R fixed at its measured value (6.4, 19.3: "it is the ratio Q/R that
  matters"), minimising the tilt RMSE of the filter run over the log.

The starting point is what the estimator flew with (the log's meta record, else the
companion's flight settings: logs.replay.estimator_params), or the report's defaults with
``report_defaults``; the grids
reach beyond the starting value. The gain is measured by running the online estimator
itself (logs.replay) with the starting and the tuned parameters, against truth, per axis.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np

from logs import metrics
from logs.flight_log import FlightLog, UnknownTopicError, angle_error_deg, interp_angle_deg
from logs.replay import (
    CalibratedImu,
    calibrated_imu,
    estimator_params,
    quat_wxyz_from_euler_rad,
    run_estimator,
)

KALMAN_Q = {
    "static_kf": "accel_psd",
    "kinematic_kf": "tilt_noise_var_per_s",
    "ekf": "attitude_psd",
}
TUNABLE = ("cf1", "cf2", *KALMAN_Q)
SETTLE_S = 3.0


@dataclass(frozen=True)
class TuneResult:
    estimator: str
    method: str
    default_params: dict
    tuned_params: dict
    rmse_default: metrics.AxisRmseDeg
    rmse_tuned: metrics.AxisRmseDeg
    details: dict  # method-specific numbers (per-axis optimum, lag, least-squares fit)
    elapsed_s: float

    @property
    def tilt_gain_deg(self) -> float:
        """Reduction of the roll-pitch RMSE (root of the mean of the two squares)."""

        def tilt(v: metrics.AxisRmseDeg) -> float:
            return float(np.sqrt((v.roll_deg**2 + v.pitch_deg**2) / 2))

        return tilt(self.rmse_default) - tilt(self.rmse_tuned)

    def as_dict(self) -> dict:
        return {
            "estimator": self.estimator,
            "method": self.method,
            "default_params": self.default_params,
            "tuned_params": self.tuned_params,
            "rmse_default_deg": self.rmse_default.as_dict(),
            "rmse_tuned_deg": self.rmse_tuned.as_dict(),
            "tilt_gain_deg": self.tilt_gain_deg,
            "details": self.details,
            "elapsed_s": self.elapsed_s,
        }


def _reference(log: FlightLog, imu: CalibratedImu) -> np.ndarray:
    tr = log.topic("truth")  # UnknownTopicError naming what the file has
    if "euler_deg" not in tr:
        raise UnknownTopicError("truth", log.channels, log.path)
    ref = interp_angle_deg(imu.t_s, tr.t_s, tr["euler_deg"])
    if not np.isfinite(ref).all():
        inside = np.isfinite(ref).all(axis=1)
        raise ValueError(
            f"{log.path}: truth covers {inside.sum()} of {len(ref)} IMU samples; "
            "tuning needs a reference for every sample"
        )
    return ref


def _rmse_vs(reference_deg: np.ndarray, estimate_deg: np.ndarray, skip: int):
    err = angle_error_deg(estimate_deg[skip:], reference_deg[skip:])
    return metrics.AxisRmseDeg(*(metrics.rmse(err[:, k]) for k in range(3)))


def _angle_inputs(imu: CalibratedImu, ref_rad: np.ndarray):
    """theta_a (accelerometer tilt, 3.17) and the Euler rates of the gyro (3.19), per
    axis (roll, pitch), taken at the reference's roll and pitch."""
    ax, ay, az = imu.accel_mps2.T
    theta_a = np.column_stack([np.arctan2(-ay, -az), np.arctan2(ax, np.hypot(ay, az))])
    wx, wy, wz = imu.gyro_rad_s.T
    roll, pitch = ref_rad[:, 0], ref_rad[:, 1]
    tp = np.tan(pitch)
    rates = np.column_stack(
        [
            wx + np.sin(roll) * tp * wy + np.cos(roll) * tp * wz,  # (3.19) row 1
            np.cos(roll) * wy - np.sin(roll) * wz,  # row 2
        ]
    )
    return theta_a, rates


def _defaults(name: str) -> dict:
    from companion.attitude import ESTIMATORS

    params = ESTIMATORS[name].Params()
    return {f.name: getattr(params, f.name) for f in fields(params)}


def tune(
    log: FlightLog,
    estimator: str,
    *,
    settle_s: float = SETTLE_S,
    iterations: int = 12,
    report_defaults: bool = False,
    progress=None,
) -> TuneResult:
    """Tune ``estimator`` on ``log`` against its truth; see the module docstring."""
    from companion.attitude import tuning

    if estimator not in TUNABLE:
        raise ValueError(f"no tuning procedure for estimator {estimator!r}; have {TUNABLE}")
    start = time.perf_counter()
    imu = calibrated_imu(log)
    ref_deg = _reference(log, imu)
    ref_rad = np.radians(ref_deg)
    ref_rad[:, 2] = np.unwrap(ref_rad[:, 2])
    dt_s = float(np.median(imu.dt_s))
    skip = min(len(ref_deg) // 2, int(round(settle_s / dt_s)))
    baseline, _ = estimator_params(estimator, None, report_defaults=report_defaults, log=log)
    defaults = {**_defaults(estimator), **baseline}
    details: dict = {}

    def stage(name: str) -> None:
        if progress is not None:
            progress.stage(name)

    def update(done: float, total: float) -> None:
        if progress is not None:
            progress.update(done, total)

    if estimator in ("cf1", "cf2"):
        theta_a, rates = _angle_inputs(imu, ref_rad)
        results = []
        for k, axis in enumerate(("roll", "pitch")):
            stage(f"{estimator} grid, {axis}")
            update(k, 2)
            if estimator == "cf1":
                taus = np.geomspace(0.02, max(5.0, 4 * defaults["tau_s"]), 120)
                r = tuning.tune_cf1(theta_a[:, k], rates[:, k], ref_rad[:, k], dt_s,
                                    taus_s=taus, settle_s=settle_s)  # fmt: skip
            else:
                kps = np.geomspace(min(0.05, defaults["kp"] / 4), 50, 40)
                kis = np.geomspace(min(0.05, defaults["ki"] / 4), 50, 40)
                r = tuning.tune_cf2(theta_a[:, k], rates[:, k], ref_rad[:, k], dt_s,
                                    kp_values=kps, ki_values=kis, settle_s=settle_s)  # fmt: skip
            results.append(r)
            details[axis] = {"best": r.best, "rmse_deg": float(np.degrees(r.rmse)),
                             "lag_s": r.lag_s}  # fmt: skip
        total = np.nansum([r.rmse_grid**2 for r in results], axis=0)
        i = np.unravel_index(int(np.nanargmin(total)), total.shape)
        grid = results[0].grid
        tuned = {name: float(values[j]) for (name, values), j in zip(grid.items(), i, strict=True)}
        method = "grid search with lag removal (Algorithms 1, 2; 4.20, 4.21)"
        details["at_grid_edge"] = [
            name for (name, values), j in zip(grid.items(), i, strict=True)
            if j in (0, len(values) - 1)
        ]  # fmt: skip
        if estimator == "cf2":
            for k, axis in enumerate(("roll", "pitch")):
                fit = tuning.fit_cf2_least_squares(theta_a[:, k], rates[:, k], ref_rad[:, k], dt_s)
                details[axis]["least_squares"] = {"kp": fit.kp, "ki": fit.ki}
    else:
        param = KALMAN_Q[estimator]
        if param not in defaults:
            raise ValueError(f"{estimator} has no parameter {param!r} to tune; it has "
                             f"{sorted(defaults)}")  # fmt: skip
        q0 = float(defaults[param])
        mag = imu.mag if imu.mag is not None and imu.mag_ok.all() else None
        calls = [0]

        def make(q: float):
            from companion.attitude import make_estimator

            calls[0] += 1
            stage(f"{estimator} {param}={q:.3g}")
            update(calls[0], iterations + 2)
            return make_estimator(estimator, **{**baseline, param: q})

        ref_quat = quat_wxyz_from_euler_rad(ref_rad)
        objective = tuning.kalman_objective(make, imu.gyro_rad_s, imu.accel_mps2, ref_quat,
                                            dt_s, mag=mag, settle_s=settle_s)  # fmt: skip
        result = tuning.tune_kalman(objective, q0 * 1e-3, q0 * 1e3, iterations=iterations)
        tuned = {param: result.value}
        details = {"tilt_rmse_deg": result.rmse, "evaluated": result.evaluated}
        method = "golden-section search on Q in log space, R fixed (6.4, 19.3)"
    stage("default vs tuned")
    default_deg = run_estimator(estimator, baseline, imu)
    tuned_deg = run_estimator(estimator, {**baseline, **tuned}, imu)
    return TuneResult(
        estimator=estimator,
        method=method,
        default_params={k: defaults[k] for k in tuned},
        tuned_params=tuned,
        rmse_default=_rmse_vs(ref_deg, default_deg, skip),
        rmse_tuned=_rmse_vs(ref_deg, tuned_deg, skip),
        details=details,
        elapsed_s=time.perf_counter() - start,
    )


def format_tune(result: TuneResult) -> str:
    lines = [f"{result.estimator}: {result.method}"]
    edge = result.details.get("at_grid_edge", [])
    for name, value in result.tuned_params.items():
        note = " (at the edge of the searched range)" if name in edge else ""
        lines.append(f"  {name}: {result.default_params[name]:.6g} -> {value:.6g}{note}")
    lines.append(f"{'RMSE against truth [deg]':<28}{'roll':>10}{'pitch':>10}{'yaw':>10}")
    for label, v in (("default", result.rmse_default), ("tuned", result.rmse_tuned)):
        lines.append(f"{label:<28}{v.roll_deg:>10.4f}{v.pitch_deg:>10.4f}{v.yaw_deg:>10.4f}")
    lines.append(f"tilt RMSE gain: {result.tilt_gain_deg:.4f} deg")
    if result.tilt_gain_deg < 0:
        lines.append(
            "the procedure's optimum does not carry over to the online filter here (it "
            "scores the linear filter from rest; the online one starts from its first "
            "accelerometer reading): keep the starting parameters"
        )
    return "\n".join(lines)
