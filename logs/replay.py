"""``quad-logs replay``: run an attitude estimator again on a log's recorded IMU stream
and compare it with the estimate recorded in flight and with truth (as PX4's EKF
replay does for its filter).

The companion's way is followed (companion/pipeline.py): the gyro bias is the mean of
the gyro over the first ``calibration_s`` (2 s, 19.2) of IMU samples, the vehicle at rest,
up to and including the first sample that far from the first; the estimator then starts
afresh on the following samples with ``gyro - bias``, ``dt_s`` from the sample times, the
magnetometer where it is finite. Out-of-order and non-finite samples are skipped, as the
pipeline rejects them. The estimator's parameters are those the log's meta record says
the estimator flew with (the companion records ``parameters.estimator_params``); for a
log without them (older logs, another estimator), those the companion flies with today
(``companion.pipeline.FLIGHT_ESTIMATOR_PARAMS``); ``report_defaults`` asks for the
report's defaults (the Params dataclass's) instead; ``params`` override any of them.
The static Kalman filter's motor input (the controller's torque command) is not logged,
so that filter is replayed without it.

Comparisons are made at the recorded estimate's times (the replayed attitude and the
truth interpolated there, angles through the wrap), after ``settle_s`` of estimates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from logs import metrics
from logs.flight_log import FlightLog, UnknownTopicError, angle_error_deg, interp_angle_deg

CALIBRATION_S = 2.0  # companion/pipeline.py GYRO_CAL_S (19.2)
SETTLE_S = 3.0  # companion/pipeline.py CONVERGE_S


def check_estimator(name: str, params: dict | None = None) -> None:
    """ValueError for an unknown estimator name or parameter, before a log is read."""
    from companion.attitude import make_estimator

    make_estimator(name, **(params or {}))


def flight_params(name: str) -> dict:
    """The parameters the companion flies estimator ``name`` with (its flight settings)."""
    from companion.pipeline import FLIGHT_ESTIMATOR_PARAMS

    return dict(FLIGHT_ESTIMATOR_PARAMS.get(name, {}))


def recorded_params(log: FlightLog, name: str) -> dict | None:
    """The settings estimator ``name`` flew with, from the log's meta record; None if the
    log does not say (no meta record for that estimator, or one without them)."""
    if not log.has("meta"):
        return None
    meta = log.topic("meta")
    if "parameters" not in meta or "estimator" not in meta:
        return None
    found = None
    for estimator, parameters in zip(meta["estimator"], meta["parameters"], strict=True):
        settings = parameters.get("estimator_params") if isinstance(parameters, dict) else None
        if estimator == name and isinstance(settings, dict):
            # JSON turned the tuples (per-axis variances) into lists; the filters take tuples
            found = {k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()}
    return found


def estimator_params(
    name: str, params: dict | None, *, report_defaults: bool, log: FlightLog | None = None
) -> tuple[dict, str]:
    """(parameters, where they came from): the log's, else the flight settings, or the
    report's defaults; then ``params`` on top."""
    recorded = None if report_defaults or log is None else recorded_params(log, name)
    if report_defaults:
        base, source = {}, "report defaults"
    elif recorded is not None:
        base, source = recorded, "log"
    else:
        base, source = flight_params(name), "companion flight settings"
    return {**base, **(params or {})}, source


def quat_wxyz_from_euler_rad(euler_rad) -> np.ndarray:
    """(N, 4) q = q_z(yaw) q_y(pitch) q_x(roll) (3.12, 3.13) of (N, 3) Euler angles."""
    h = 0.5 * np.asarray(euler_rad, dtype=float)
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


@dataclass(frozen=True)
class CalibratedImu:
    """The IMU samples the estimator sees, after the rest calibration."""

    time_us: np.ndarray
    t_s: np.ndarray  # on the log's time line
    dt_s: np.ndarray  # since the previous accepted sample
    gyro_rad_s: np.ndarray  # bias removed
    accel_mps2: np.ndarray
    mag: np.ndarray | None  # None when the log has no magnetometer
    mag_ok: np.ndarray  # rows with a finite magnetometer vector
    gyro_bias_rad_s: tuple[float, float, float]
    calibration_samples: int


def calibrated_imu(log: FlightLog, *, calibration_s: float = CALIBRATION_S) -> CalibratedImu:
    """The log's sensors/imu made ready for an estimator (see the module docstring).
    UnknownTopicError without sensors/imu; ValueError if it is shorter than the
    calibration."""
    imu = log.topic("sensors/imu")  # UnknownTopicError naming what the file has
    if len(imu) == 0:
        raise UnknownTopicError("sensors/imu", log.channels, log.path)
    t_us = imu.time_us
    gyro = np.asarray(imu["gyro_rad_s"], dtype=float)
    accel = np.asarray(imu["accel_mps2"], dtype=float)
    mag = imu.get("mag_gauss")
    mag = None if mag is None or np.ndim(mag) != 2 else np.asarray(mag, dtype=float)
    ok = np.isfinite(gyro).all(axis=1) & np.isfinite(accel).all(axis=1)
    ok[1:] &= np.diff(t_us) > 0  # sorted by the reader; equal times are repeats
    t_us, gyro, accel = t_us[ok], gyro[ok], accel[ok]
    t_s = imu.t_s[ok]
    if mag is not None:
        mag = mag[ok]
    elapsed_s = (t_us - t_us[0]) * 1e-6 if len(t_us) else np.zeros(0)
    reached = np.flatnonzero(elapsed_s >= calibration_s)
    if len(reached) == 0:
        raise ValueError(
            f"{log.path}: sensors/imu spans {elapsed_s[-1] if len(elapsed_s) else 0:.2f} s, "
            f"less than the {calibration_s} s gyro calibration"
        )
    last_cal = int(reached[0])
    bias = gyro[: last_cal + 1].mean(axis=0)  # (19.2): the mean at rest
    dt_s = np.diff(t_us) * 1e-6
    keep = slice(last_cal + 1, None)
    mag_ok = np.zeros(len(t_us), dtype=bool) if mag is None else np.isfinite(mag).all(axis=1)
    if mag is not None:
        mag_ok &= np.einsum("ij,ij->i", np.nan_to_num(mag), np.nan_to_num(mag)) > 1e-24
    return CalibratedImu(
        time_us=t_us[keep],
        t_s=t_s[keep],
        dt_s=dt_s[last_cal:],
        gyro_rad_s=gyro[keep] - bias,
        accel_mps2=accel[keep],
        mag=None if mag is None else mag[keep],
        mag_ok=mag_ok[keep],
        gyro_bias_rad_s=tuple(float(b) for b in bias),
        calibration_samples=last_cal + 1,
    )


def run_estimator(
    name: str, params: dict | None, imu: CalibratedImu, *, progress=None
) -> np.ndarray:
    """(N, 3) roll, pitch, yaw in degrees of estimator ``name`` over every sample."""
    from companion.attitude import make_estimator

    est = make_estimator(name, **(params or {}))
    n = len(imu.time_us)
    out = np.empty((n, 3))
    gyro, accel, dt = imu.gyro_rad_s.tolist(), imu.accel_mps2.tolist(), imu.dt_s.tolist()
    mag = imu.mag.tolist() if imu.mag is not None else None
    mag_ok = imu.mag_ok.tolist()
    step = max(1, n // 200)
    for k in range(n):
        m = mag[k] if mag is not None and mag_ok[k] else None
        o = est.update(gyro[k], accel[k], m, dt_s=dt[k])
        out[k] = (o.roll_rad, o.pitch_rad, o.yaw_rad)
        if progress is not None and k % step == 0:
            progress(k, n)
    if progress is not None:
        progress(n, n)
    return np.degrees(out)


@dataclass(frozen=True)
class ReplayResult:
    estimator: str
    params: dict
    params_from: str  # "log", "companion flight settings" or "report defaults"
    recorded_estimator: str | None
    imu_samples: int
    gyro_bias_rad_s: tuple[float, float, float]
    compared_samples: int
    settle_s: float
    recorded_vs_truth: metrics.AxisRmseDeg | None
    replayed_vs_truth: metrics.AxisRmseDeg | None
    replayed_vs_recorded: metrics.AxisRmseDeg | None
    elapsed_s: float

    def as_dict(self) -> dict:
        def axes(v):
            return None if v is None else v.as_dict()

        return {
            "estimator": self.estimator,
            "params": self.params,
            "params_from": self.params_from,
            "recorded_estimator": self.recorded_estimator,
            "imu_samples": self.imu_samples,
            "gyro_bias_rad_s": list(self.gyro_bias_rad_s),
            "compared_samples": self.compared_samples,
            "settle_s": self.settle_s,
            "rmse_deg": {
                "recorded_vs_truth": axes(self.recorded_vs_truth),
                "replayed_vs_truth": axes(self.replayed_vs_truth),
                "replayed_vs_recorded": axes(self.replayed_vs_recorded),
            },
            "elapsed_s": self.elapsed_s,
        }


def _axis_rmse(errors_deg: np.ndarray) -> metrics.AxisRmseDeg | None:
    if len(errors_deg) == 0:
        return None
    return metrics.AxisRmseDeg(*(metrics.rmse(errors_deg[:, k]) for k in range(3)))


def replay(
    log: FlightLog,
    estimator: str,
    *,
    params: dict | None = None,
    report_defaults: bool = False,
    calibration_s: float = CALIBRATION_S,
    settle_s: float = SETTLE_S,
    progress=None,
) -> ReplayResult:
    """Replay ``estimator`` (a companion.attitude name) on ``log`` and compare; see the
    module docstring for its parameters."""
    start = time.perf_counter()
    params, params_from = estimator_params(
        estimator, params, report_defaults=report_defaults, log=log
    )
    imu = calibrated_imu(log, calibration_s=calibration_s)
    replayed = run_estimator(estimator, params, imu, progress=progress)
    recorded_name = None
    if log.has("estimate/attitude") and "euler_deg" in log.topic("estimate/attitude"):
        att = log.topic("estimate/attitude")
        t_cmp, recorded = att.t_s, np.asarray(att["euler_deg"], dtype=float)
        names = [n for n in att.get("estimator", []) if n]
        recorded_name = str(names[-1]) if names else None
    else:
        t_cmp, recorded = imu.t_s, None
    inside = (t_cmp >= imu.t_s[0]) & (t_cmp <= imu.t_s[-1]) if len(imu.t_s) else t_cmp < 0
    if inside.any():
        inside &= t_cmp >= t_cmp[inside][0] + settle_s
    t_cmp = t_cmp[inside]
    rep = interp_angle_deg(t_cmp, imu.t_s, replayed)
    rec = None if recorded is None else recorded[inside]
    truth = None
    if log.has("truth") and "euler_deg" in log.topic("truth"):
        tr = log.topic("truth")
        truth = interp_angle_deg(t_cmp, tr.t_s, tr["euler_deg"])
    recorded_vs_truth = replayed_vs_truth = replayed_vs_recorded = None
    if rec is not None and truth is not None:
        recorded_vs_truth = _axis_rmse(_finite(angle_error_deg(rec, truth)))
    if truth is not None:
        replayed_vs_truth = _axis_rmse(_finite(angle_error_deg(rep, truth)))
    if rec is not None:
        replayed_vs_recorded = _axis_rmse(_finite(angle_error_deg(rep, rec)))
    return ReplayResult(
        estimator=estimator,
        params=dict(params or {}),
        params_from=params_from,
        recorded_estimator=recorded_name,
        imu_samples=len(imu.time_us),
        gyro_bias_rad_s=imu.gyro_bias_rad_s,
        compared_samples=len(t_cmp),
        settle_s=settle_s,
        recorded_vs_truth=recorded_vs_truth,
        replayed_vs_truth=replayed_vs_truth,
        replayed_vs_recorded=replayed_vs_recorded,
        elapsed_s=time.perf_counter() - start,
    )


def _finite(errors: np.ndarray) -> np.ndarray:
    return errors[np.isfinite(errors).all(axis=1)]


def format_replay(result: ReplayResult) -> str:
    """The per-axis RMSE table."""
    rows = [
        (f"recorded ({result.recorded_estimator or '?'}) vs truth", result.recorded_vs_truth),
        (f"replayed ({result.estimator}) vs truth", result.replayed_vs_truth),
        ("replayed vs recorded", result.replayed_vs_recorded),
    ]
    bias = ", ".join(f"{math.degrees(b):.3f}" for b in result.gyro_bias_rad_s)
    lines = [
        f"replayed {result.estimator} on {result.imu_samples} IMU samples "
        f"(gyro bias {bias} deg/s), compared at {result.compared_samples} estimate times "
        f"after {result.settle_s:g} s",
        f"parameters ({result.params_from}): "
        + (", ".join(f"{k}={v}" for k, v in result.params.items()) or "the report's defaults"),
        f"{'RMSE [deg]':<34}{'roll':>10}{'pitch':>10}{'yaw':>10}",
    ]
    for label, value in rows:
        if value is None:
            lines.append(f"{label:<34}{'-':>10}{'-':>10}{'-':>10}")
        else:
            lines.append(
                f"{label:<34}{value.roll_deg:>10.4f}{value.pitch_deg:>10.4f}{value.yaw_deg:>10.4f}"
            )
    return "\n".join(lines)
