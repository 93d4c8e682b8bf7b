"""``quad-logs replay`` on an imported log: the companion's estimation front end
(companion/estimation.py: gyro calibration -> attitude estimator -> GPS/INS filter, the
companion's own settings) run over the log's sensors at their own rates, and compared
with the log's reference (``reference/attitude``, ``reference/position``).

The samples are fed as the companion gets them: one step per ``sensors/imu`` sample,
carrying the latest ``sensors/baro`` pressure altitude (NaN before the first); each GPS
fix and range reading goes with the first IMU sample at or after its time.

Metrics, at the reference's times after GYRO_CAL_S + CONVERGE_S of IMU, up to the last
IMU sample, and inside the airborne window (where the log's ``mode`` topic says
``landed`` false, i.e. PX4's land detector or MAVLink's EXTENDED_SYS_STATE; a log
without one is compared throughout):
- ``tilt_rmse_deg``: the angle between the vertical as our attitude puts it in the body
  frame and as the reference's does (the direction of gravity an accelerometer sees:
  independent of heading, BROAD's inclination error). Not the angle between the two body
  z axes in NED: that one moves with a heading error, by up to 2 sin(tilt) sin(yaw
  error / 2) (a 3 deg heading error at 30 deg of bank reads as 1.5 deg of tilt, and an
  estimator without a heading, such as VQF 6D, as tens); ``tilt_rmse_aligned_deg`` the
  same after one constant rotation of our body frame (the mean of ours^-1 * reference
  over the compared times, once the constant heading offset is taken off: a sensor
  mounted a degree off the reference's frame, which no filter can see);
- ``yaw_rmse_deg``, and ``yaw_rmse_offset_removed_deg`` after taking off the constant
  heading offset (the circular mean of the error, reported as ``yaw_offset_deg``);
- ``h_rmse_m``: the GPS/INS filter's horizontal position against the reference, and
  ``gps_h_rmse_m``: the raw 3-D fixes against it at the time each arrived,
  ``gps_h_rmse_measured_m`` at the time each was measured (arrival - the declared delay)
  (all where the reference has a geodetic position and the log has GPS; else null);
- ``diverged``: a non-finite estimate, a tilt error above DIVERGED_TILT_DEG, or a filter
  position more than DIVERGED_H_M from the reference, at any compared time.
- ``dead_reckoned_mps`` and ``reference_dead_reckoned_mps``: the horizontal speed the
  logged specific force integrates to over the compared times, rotated by our attitude
  and by the reference's (dead_reckoned_mps): an attitude check that needs no truth.
Our estimate at a reference time is interpolated between the IMU steps either side
(quat_at; the IMU runs at 100-250 Hz, the references at 10-100 Hz).

The GPS delay (the receiver's latency, which the GPS/INS filter takes off each fix's
time) is the ``gps_delay_s`` the log's ``meta`` topic declares (an importer that knows
it: the qdr degraded GPS), else 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from companion.attitude import DEFAULT_ESTIMATOR
from companion.attitude.rotations import down_in_body
from companion.estimation import CONVERGE_S, GYRO_CAL_S, Estimation
from companion.vehicle_link import GpsReading, ImuSample, SonarReading
from core.geodesy import geodetic2ned
from logs.flight_log import FlightLog, UnknownTopicError, wrap_deg

DIVERGED_TILT_DEG = 30.0
DIVERGED_H_M = 100.0
TOPICS = ("sensors/imu", "sensors/gps", "sensors/baro", "sensors/sonar",
          "reference/attitude", "reference/position", "mode", "meta")  # fmt: skip


def default_gps_profile() -> str:
    """The GPS profile the companion flies with unless told otherwise."""
    from companion.pipeline import PipelineConfig

    return PipelineConfig().gps_profile


def sensor_steps(log: FlightLog):
    """(ImuSample, GpsReading | None, SonarReading | None) per IMU sample, in order."""
    imu = log.topic("sensors/imu")
    if len(imu) == 0:
        raise UnknownTopicError("sensors/imu", log.channels, log.path)
    t_us = imu.time_us
    gyro, accel = np.asarray(imu["gyro_rad_s"], float), np.asarray(imu["accel_mps2"], float)
    mag = imu.get("mag_gauss")
    mag = np.full((len(t_us), 3), np.nan) if mag is None or np.ndim(mag) != 2 else mag
    baro_alt = np.full(len(t_us), np.nan)
    baro_hpa = np.full(len(t_us), np.nan)
    if log.has("sensors/baro"):
        b = log.topic("sensors/baro")
        i = np.searchsorted(b.time_us, t_us, side="right") - 1
        ok = i >= 0
        baro_alt[ok] = b["pressure_alt_m"][i[ok]]
        baro_hpa[ok] = b["pressure_hpa"][i[ok]]
    gps_at = _deliveries(log, "sensors/gps", t_us, _gps)
    sonar_at = _deliveries(log, "sensors/sonar", t_us, _sonar)
    for k in range(len(t_us)):
        sample = ImuSample(int(t_us[k]), tuple(gyro[k]), tuple(accel[k]), tuple(mag[k]),
                           float(baro_alt[k]), float(baro_hpa[k]))  # fmt: skip
        yield sample, gps_at.get(k), sonar_at.get(k)


def _deliveries(log: FlightLog, topic: str, imu_t_us, make) -> dict:
    """IMU index -> the last reading of ``topic`` that arrived since the previous one."""
    if not log.has(topic):
        return {}
    data = log.topic(topic)
    at = np.searchsorted(imu_t_us, data.time_us, side="left")
    return {int(i): make(data, j) for j, i in enumerate(at) if i < len(imu_t_us)}


def _gps(g, j) -> GpsReading:
    vn, ve, vd = (float(v) for v in g["vel_ned_mps"][j])
    return GpsReading(
        int(g.time_us[j]), int(g["fix_type"][j]), float(g["lat_deg"][j]),
        float(g["lon_deg"][j]), float(g["alt_msl_m"][j]), (vn, ve, vd), math.hypot(vn, ve),
        math.degrees(math.atan2(ve, vn)) % 360.0, float(g["eph_m"][j]), float(g["epv_m"][j]),
        int(g["satellites_visible"][j]),
    )  # fmt: skip


def _sonar(s, j) -> SonarReading:
    r = float(s["distance_m"][j])
    return SonarReading(int(s.time_us[j]), r if math.isfinite(r) else None, 0.0, math.inf)


@dataclass
class Trace:
    """What the estimation produced: attitude per accepted IMU step, position per
    control period (NED about the filter's origin)."""

    t_us: np.ndarray
    quat_wxyz: np.ndarray
    pos_t_us: np.ndarray
    pos_ned_m: np.ndarray
    origin: tuple | None
    estimation: Estimation


def gps_delay_s(log: FlightLog) -> float:
    """The receiver delay the log's ``meta`` declares (s), else 0."""
    if not log.has("meta"):
        return 0.0
    for params in log.topic("meta")["parameters"]:
        value = params.get("gps_delay_s") if isinstance(params, dict) else None
        if isinstance(value, (int, float)) and math.isfinite(value) and value >= 0:
            return float(value)
    return 0.0


def run_estimation(log: FlightLog, estimator: str, gps_profile: str, *, progress=None) -> Trace:
    """The companion's estimation over the log (see the module docstring)."""
    est = Estimation(estimator, gps_profile, gps_delay_s=gps_delay_s(log))
    t, q, pt, pos = [], [], [], []
    n = len(log.topic("sensors/imu")) if log.has("sensors/imu") else 0
    every = max(1, n // 100)
    for k, (imu, gps, sonar) in enumerate(sensor_steps(log)):
        due = est.step(imu, gps, sonar)
        if est.att is not None and est.time_us == imu.time_us and est.calibrated:
            t.append(imu.time_us)
            q.append(est.att.quat_wxyz)
        if due and est.kf.initialised:
            pt.append(imu.time_us)
            pos.append(est.kf.x[:3].copy())
        if progress is not None and k % every == 0:
            progress(k, n)
    return Trace(np.array(t, dtype=np.int64), np.array(q, float).reshape(-1, 4),
                 np.array(pt, dtype=np.int64), np.array(pos, float).reshape(-1, 3),
                 est.kf.origin, est)  # fmt: skip


def quat_at(t_us: np.ndarray, quat_wxyz: np.ndarray, at_us: np.ndarray) -> np.ndarray:
    """Our attitude at the reference's times (each within our first and last), between
    the two IMU steps either side (normalised linear interpolation: slerp to far under
    0.01 deg over one IMU period). The step before alone would compare an estimate up to
    one IMU period old: on the qdr paths, at 200-300 deg/s, tenths of a degree."""
    if len(t_us) < 2:
        return np.repeat(quat_wxyz[:1], len(at_us), axis=0)
    hi = np.clip(np.searchsorted(t_us, at_us, side="left"), 1, len(t_us) - 1)
    lo = hi - 1
    span = (t_us[hi] - t_us[lo]).astype(float)
    frac = np.divide((at_us - t_us[lo]).astype(float), span, out=np.zeros(len(at_us)),
                     where=span > 0)[:, None]  # fmt: skip
    q0, q1 = quat_wxyz[lo], quat_wxyz[hi]
    q1 = np.where(np.einsum("ij,ij->i", q0, q1)[:, None] < 0, -q1, q1)  # the same hemisphere
    q = (1.0 - frac) * q0 + frac * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _vertical_in_body(q) -> np.ndarray:
    """NED's down axis in the body frame, (N, 3), of (N, 4) quaternions w, x, y, z
    (rotations.down_in_body, on arrays): where gravity points for an attitude, whatever
    its heading."""
    return np.column_stack(down_in_body(np.asarray(q, float).T))


def _yaw_deg(q) -> np.ndarray:
    w, x, y, z = q.T
    return np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _rmse(values) -> float | None:
    values = np.asarray(values, float)
    return None if len(values) == 0 else float(np.sqrt(np.mean(values**2)))


def airborne(log: FlightLog, t_us: np.ndarray, window_us=None) -> tuple[np.ndarray, str]:
    """Mask of ``t_us`` inside the log's airborne window, and how it was chosen;
    ``window_us`` ((start, end) pairs, e.g. BROAD's movement phase) overrides it."""
    if window_us is not None:
        mask = np.zeros(len(t_us), bool)
        for start, end in window_us:
            mask |= (t_us >= start) & (t_us <= end)
        return mask, "the given window"
    if log.has("mode") and "landed" in log.topic("mode"):
        m = log.topic("mode")
        landed = np.asarray(m["landed"], bool)
        if (~landed).any():
            i = np.searchsorted(m.time_us, t_us, side="right") - 1
            return (i >= 0) & ~landed[np.maximum(i, 0)], "airborne (the log's land detector)"
    return np.ones(len(t_us), bool), "whole log (no land detector in it)"


@dataclass
class RealReplay:
    estimator: str
    gps_profile: str
    reference: str
    reference_kind: str
    window: str
    compared_samples: int
    tilt_rmse_deg: float | None
    tilt_rmse_aligned_deg: float | None
    yaw_rmse_deg: float | None
    yaw_rmse_offset_removed_deg: float | None
    yaw_offset_deg: float | None
    h_rmse_m: float | None
    gps_h_rmse_m: float | None
    diverged: bool
    imu_samples: int
    gyro_bias_deg_s: list
    rejected: dict
    elapsed_s: float
    dead_reckoned_mps: float | None = None
    reference_dead_reckoned_mps: float | None = None
    gps_h_rmse_measured_m: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def replay_real(log: FlightLog, estimator: str | None = None, gps_profile: str | None = None,
                *, window_us=None, progress=None) -> RealReplay:  # fmt: skip
    start = time.perf_counter()
    estimator = estimator or DEFAULT_ESTIMATOR
    gps_profile = gps_profile or default_gps_profile()
    trace = run_estimation(log, estimator, gps_profile, progress=progress)
    att = attitude_metrics(log, trace.t_us, trace.quat_wxyz, window_us)
    h_rmse, gps_rmse, gps_measured_rmse, h_err = _positions(log, trace, window_us)
    diverged = bool(att.pop("diverged")
                    or (h_err is not None and (h_err > DIVERGED_H_M).any()))  # fmt: skip
    est = trace.estimation
    return RealReplay(
        estimator=estimator,
        gps_profile=gps_profile,
        **att,
        h_rmse_m=h_rmse,
        gps_h_rmse_m=gps_rmse,
        gps_h_rmse_measured_m=gps_measured_rmse,
        diverged=diverged,
        imu_samples=est.step_count,
        gyro_bias_deg_s=[math.degrees(b) for b in est.gyro_bias],
        rejected=dict(est.rejected),
        elapsed_s=time.perf_counter() - start,
    )


def attitude_metrics(log: FlightLog, t_us: np.ndarray, quat_wxyz: np.ndarray,
                     window_us=None) -> dict:  # fmt: skip
    """The attitude fields of RealReplay (reference .. yaw_offset_deg) and ``diverged``
    (non-finite or tilt over DIVERGED_TILT_DEG) of an attitude series (body FRD -> NED,
    at ``t_us``) against the log's reference, at the times the module docstring says.
    Any estimator's series: the companion's, or an outside one such as VQF."""
    ref = log.topic("reference/attitude")
    t0 = int(log.topic("sensors/imu").time_us[0])
    keep = ref.time_us >= t0 + round((GYRO_CAL_S + CONVERGE_S) * 1e6)
    keep &= ref.time_us >= (t_us[0] if len(t_us) else np.iinfo(np.int64).max)
    # and not after the last IMU sample: our estimate would stand still there while the
    # reference moves on (a reference clock moved by a lag runs past the IMU's end)
    keep &= ref.time_us <= (t_us[-1] if len(t_us) else np.iinfo(np.int64).min)
    inside, window = airborne(log, ref.time_us, window_us)
    keep &= inside & np.isfinite(np.asarray(ref["quat_wxyz"], float)).all(axis=1)
    ref_t, ref_q = ref.time_us[keep], np.asarray(ref["quat_wxyz"], float)[keep]
    ours = quat_at(t_us, quat_wxyz, ref_t)
    finite = np.isfinite(ours).all(axis=1)
    cos = np.clip(
        np.einsum("ij,ij->i", _vertical_in_body(ours), _vertical_in_body(ref_q)), -1.0, 1.0
    )
    tilt = np.degrees(np.arccos(cos))[finite]
    yaw_err = wrap_deg(_yaw_deg(ours) - _yaw_deg(ref_q))[finite]
    offset = None
    if len(yaw_err):
        offset = float(np.degrees(np.angle(np.mean(np.exp(1j * np.radians(yaw_err))))))
    return {
        "reference": str(ref["source"][0]),
        "reference_kind": str(ref["kind"][0]),
        "window": window,
        "compared_samples": int(len(tilt)),
        "tilt_rmse_deg": _rmse(tilt),
        "tilt_rmse_aligned_deg": _rmse(_aligned_tilt_deg(ours[finite], ref_q[finite],
                                                          offset or 0.0)),
        "yaw_rmse_deg": _rmse(yaw_err),
        "yaw_rmse_offset_removed_deg": None if offset is None
        else _rmse(wrap_deg(yaw_err - offset)),
        "yaw_offset_deg": offset,
        "diverged": bool((~finite).any() or (tilt > DIVERGED_TILT_DEG).any()),
        "dead_reckoned_mps": dead_reckoned_mps(log, t_us, quat_wxyz, ref_t),
        "reference_dead_reckoned_mps": dead_reckoned_mps(log, ref_t, ref_q, ref_t),
    }  # fmt: skip


def dead_reckoned_mps(log: FlightLog, t_us, quat_wxyz, span_us) -> float | None:
    """Horizontal speed (m/s) that the log's specific force, rotated into NED by an
    attitude series, integrates to from the first to the last of ``span_us`` (the compared
    times): a check on an attitude that needs no reference. Each degree of tilt error adds
    g sin(1 deg) = 0.17 m/s^2, so an attitude that is 2 deg off for 30 s shows 10 m/s
    where the vehicle's own velocity changed by less: a vehicle that hovers, or one with
    GPS, tells which attitude is the wrong one. None without two compared times."""
    if len(span_us) < 2 or len(t_us) < 2:
        return None
    imu = log.topic("sensors/imu")
    sel = (imu.time_us >= span_us[0]) & (imu.time_us <= span_us[-1])
    at = imu.time_us[sel]
    if len(at) < 2:
        return None
    q = quat_at(t_us, np.asarray(quat_wxyz, float), at)
    if not np.isfinite(q).all():  # an estimate that went non-finite: nothing to integrate
        return None
    force = Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(np.asarray(imu["accel_mps2"], float)[sel])
    dt_s = np.diff(at) * 1e-6
    return float(np.linalg.norm((force[1:, :2] * dt_s[:, None]).sum(axis=0)))


def _aligned_tilt_deg(ours_wxyz: np.ndarray, ref_wxyz: np.ndarray,
                      yaw_offset_deg: float = 0.0) -> np.ndarray:  # fmt: skip
    """Tilt errors after the constant body rotation C = mean(ours^-1 ref) (chordal L2
    mean of the rotations, scipy's Rotation.mean): ours * C against the reference. Our
    constant heading offset (``yaw_offset_deg``, ours - reference) is taken off about
    NED's z first: left in, it is no constant in the body frame and C would not be."""
    if len(ours_wxyz) == 0:
        return np.zeros(0)
    ours = Rotation.from_euler("z", -yaw_offset_deg, degrees=True) * Rotation.from_quat(
        ours_wxyz[:, [1, 2, 3, 0]])  # fmt: skip
    ref = Rotation.from_quat(ref_wxyz[:, [1, 2, 3, 0]])
    aligned = (ours * (ours.inv() * ref).mean()).as_quat()[:, [3, 0, 1, 2]]
    cos = np.einsum("ij,ij->i", _vertical_in_body(aligned), _vertical_in_body(ref_wxyz))
    cos = np.clip(cos, -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def _positions(log: FlightLog, trace: Trace, window_us=None):
    """(filter h RMSE, raw GPS h RMSE, raw GPS h RMSE at the fixes' measured times, filter
    h errors) against the reference's geodetic position, in NED about the filter's origin;
    Nones where either is missing. Raw GPS is scored at the time each fix arrived (what a
    user of the receiver gets, its delay included) and again at the time it was measured
    (arrival - the log's declared gps_delay_s: the receiver's own error, which a filter
    that knows the delay can at best smooth)."""
    if not (log.has("reference/position") and log.has("sensors/gps")) or trace.origin is None:
        return None, None, None, None
    ref = log.topic("reference/position")
    ok = np.isfinite(ref["lat_deg"]) & np.isfinite(ref["lon_deg"])
    inside, _ = airborne(log, ref.time_us, window_us)
    if not len(trace.pos_t_us):
        return None, None, None, None
    ok &= inside & (ref.time_us >= trace.pos_t_us[0]) & (ref.time_us <= trace.pos_t_us[-1])
    if not ok.any():
        return None, None, None, None
    n, e, _ = geodetic2ned(ref["lat_deg"][ok], ref["lon_deg"][ok], ref["alt_msl_m"][ok],
                           *trace.origin)  # fmt: skip
    ref_t, ref_ne = ref.time_us[ok], np.column_stack([n, e])
    ours = trace.pos_ned_m[np.searchsorted(trace.pos_t_us, ref_t, side="right") - 1, :2]
    h_err = np.linalg.norm(ours - ref_ne, axis=1)
    g = log.topic("sensors/gps")
    fix = (g["fix_type"] >= 3) & (g.time_us >= ref_t[0]) & (g.time_us <= ref_t[-1])
    gps_rmse = gps_measured_rmse = None
    if fix.any():
        gn, ge, _ = geodetic2ned(g["lat_deg"][fix], g["lon_deg"][fix], g["alt_msl_m"][fix],
                                 *trace.origin)  # fmt: skip

        def rmse_at(t_us):
            rn, re = (np.interp(t_us, ref_t, ref_ne[:, i]) for i in (0, 1))
            return _rmse(np.hypot(np.asarray(gn) - rn, np.asarray(ge) - re))

        gps_rmse = rmse_at(g.time_us[fix])
        gps_measured_rmse = rmse_at(g.time_us[fix] - round(gps_delay_s(log) * 1e6))
    return _rmse(h_err), gps_rmse, gps_measured_rmse, h_err


def format_real(r: RealReplay) -> str:
    def num(v, unit):
        return "-" if v is None else f"{v:.3f} {unit}"

    bias = ", ".join(f"{b:.3f}" for b in r.gyro_bias_deg_s)
    return "\n".join([
        f"replayed the companion's estimation ({r.estimator}, GPS profile {r.gps_profile}) on "
        f"{r.imu_samples} IMU samples; gyro calibration bias {bias} deg/s",
        f"reference: {r.reference} ({r.reference_kind}); compared at {r.compared_samples} "
        f"reference times, {r.window}",
        f"tilt RMSE {num(r.tilt_rmse_deg, 'deg')} ({num(r.tilt_rmse_aligned_deg, 'deg')} "
        f"after a constant alignment); yaw RMSE {num(r.yaw_rmse_deg, 'deg')}, "
        f"{num(r.yaw_rmse_offset_removed_deg, 'deg')} without the constant offset "
        f"({num(r.yaw_offset_deg, 'deg')})",
        f"horizontal RMSE: filter {num(r.h_rmse_m, 'm')}, raw GPS {num(r.gps_h_rmse_m, 'm')} "
        f"as the fixes arrived, {num(r.gps_h_rmse_measured_m, 'm')} at their measured times",
        f"the accelerometer dead-reckoned over the compared times: with our attitude to "
        f"{num(r.dead_reckoned_mps, 'm/s')}, with the reference's to "
        f"{num(r.reference_dead_reckoned_mps, 'm/s')} of horizontal speed",
        f"diverged: {'yes' if r.diverged else 'no'}",
    ])  # fmt: skip
