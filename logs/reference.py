"""The report's "ours against the reference" on an imported log (``quad-logs convert``).

"Ours" is the companion's estimation run over the log by ``logs.replay_real`` (the
default estimator and GPS profile, as ``quad-logs replay``): its numbers are
``replay_real.replay_real``'s, the ones ``quad-logs replay --json`` prints, and its time
series is ``replay_real.run_estimation``'s trace of the same run (replay_real keeps its
trace to itself, so the estimation runs twice: once for each).

- Attitude: our roll, pitch, yaw (ZYX Euler angles of the estimator's quaternion, FRD ->
  NED) and the reference's ``euler_deg``; the errors at the reference's times while
  ours runs, ours interpolated to each (as replay_real compares): tilt, the angle
  between the verticals in the two body frames (heading-free), and yaw wrapped to
  (-180, 180].
- Map (metres, north up) about one anchor: the review's home (for an imported log the
  first 3-D GPS fix), else the reference's first geodetic point. Our GPS/INS filter
  (NED about its own origin) and the reference's geodetic positions are moved onto it
  through ``core.geodesy``; a reference with only a local NED position (no geodetic
  one) is drawn in its own frame when nothing geodetic is, else left out (said so).
- Position error over time: our filter against the reference at the reference's times
  while the filter runs, raw 3-D fixes against the reference interpolated at the fix
  times (both horizontal, as ``h_rmse_m`` and ``gps_h_rmse_m``); only where both are in
  one geodetic frame.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from core.geodesy import geodetic2ned, ned2geodetic
from logs import replay_real
from logs.flight_log import FlightLog, wrap_deg
from logs.review import FlightReview, Track

TOPICS = ("reference/attitude", "reference/position", *replay_real.TOPICS)


@dataclass(frozen=True)
class Series:
    t_s: np.ndarray
    values: np.ndarray  # (N,) or (N, 3)


@dataclass(frozen=True)
class ReferenceReview:
    replay: dict | None  # replay_real's numbers (quad-logs replay --json); None: no IMU
    reference: str  # the reference's source and kind, e.g. "PX4 vehicle_attitude (...)"
    ours_euler_deg: Series | None  # roll, pitch, yaw of the companion's estimate
    reference_euler_deg: Series
    tilt_error_deg: Series | None  # at the reference's times
    yaw_error_deg: Series | None
    frame: str  # what the map's metres are about
    ours_track: Track | None  # the GPS/INS filter
    reference_track: Track | None
    gps_track: Track | None  # 3-D fixes
    h_error_m: Series | None  # the filter against the reference
    gps_h_error_m: Series | None  # raw GPS against the reference
    notes: tuple[str, ...]  # what could not be drawn, and why


def _t_s(log: FlightLog, t_us) -> np.ndarray:
    return (np.asarray(t_us, dtype=np.int64) - log.t0_us) / 1e6


def _rotations(quat_wxyz) -> Rotation:
    q = np.asarray(quat_wxyz, dtype=float).reshape(-1, 4)
    return Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]]))


def euler_deg(quat_wxyz) -> np.ndarray:
    """(N, 3) roll, pitch, yaw in degrees of (N, 4) quaternions w, x, y, z (ZYX, 3.12);
    NaN rows where a quaternion is not finite."""
    q = np.asarray(quat_wxyz, dtype=float).reshape(-1, 4)
    out = np.full((len(q), 3), np.nan)
    ok = np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0)
    if ok.any():
        with warnings.catch_warnings():  # at +-90 deg pitch roll and yaw are one angle
            warnings.simplefilter("ignore", UserWarning)
            out[ok] = _rotations(q[ok]).as_euler("ZYX", degrees=True)[:, ::-1]
    return out


def _attitude_errors(log, trace, ref):
    """(tilt, yaw error) at the reference's times from our first estimate to our last
    (after it ours would stand still while the reference moves on)."""
    ref_q = np.asarray(ref["quat_wxyz"], dtype=float)
    keep = np.isfinite(ref_q).all(axis=1)
    keep &= (ref.time_us >= trace.t_us[0]) & (ref.time_us <= trace.t_us[-1])
    ours = replay_real.quat_at(trace.t_us, trace.quat_wxyz, ref.time_us[keep])
    theirs = ref_q[keep]
    finite = np.isfinite(ours).all(axis=1)
    t_s = _t_s(log, ref.time_us[keep])[finite]
    z = [0.0, 0.0, 1.0]  # the vertical in each body frame (replay_real's tilt: heading-free)
    ours_z = _rotations(ours[finite]).inv().apply(z)
    theirs_z = _rotations(theirs[finite]).inv().apply(z)
    cos = np.einsum("ij,ij->i", ours_z, theirs_z)
    tilt = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    yaw = wrap_deg(euler_deg(ours[finite])[:, 2] - euler_deg(theirs[finite])[:, 2])
    return Series(t_s, tilt), Series(t_s, yaw)


def _geodetic(topic) -> np.ndarray | None:
    if topic.get("lat_deg") is None or topic.get("lon_deg") is None:
        return None
    lla = np.column_stack([topic["lat_deg"], topic["lon_deg"], topic["alt_msl_m"]])
    lla = np.asarray(lla, dtype=float)
    return lla if np.isfinite(lla).all(axis=1).any() else None


def _about(lla: np.ndarray, anchor) -> np.ndarray:
    n, e, d = geodetic2ned(lla[:, 0], lla[:, 1], lla[:, 2], *anchor)
    return np.column_stack([n, e, d]).astype(float)


def compare_reference(
    log: FlightLog,
    review: FlightReview,
    *,
    estimator: str | None = None,
    gps_profile: str | None = None,
    progress=None,
) -> ReferenceReview | None:
    """Ours against the log's reference; None for a log without ``reference/attitude``.
    progress: as for write_report (``stage(name)``, ``update(done, total)``), or None."""
    if not log.has("reference/attitude"):
        return None
    ref = log.topic("reference/attitude")
    reference = f"{ref['source'][0]} ({ref['kind'][0]})"
    ref_euler = Series(ref.t_s, np.asarray(ref["euler_deg"], dtype=float))
    notes: list[str] = []
    replay = trace = None
    if log.has("sensors/imu"):
        update = None if progress is None else progress.update
        if progress is not None:
            progress.stage("replaying the companion's estimation: its numbers")
        result = replay_real.replay_real(log, estimator, gps_profile, progress=update)
        replay = result.as_dict()
        if progress is not None:
            progress.stage("replaying the companion's estimation: its time series")
        trace = replay_real.run_estimation(log, result.estimator, result.gps_profile,
                                           progress=update)  # fmt: skip
    else:
        notes.append("the log has no sensors/imu: the companion's estimation cannot run on it")
    ours_euler = tilt = yaw = None
    if trace is not None and len(trace.t_us):
        ours_euler = Series(_t_s(log, trace.t_us), euler_deg(trace.quat_wxyz))
        tilt, yaw = _attitude_errors(log, trace, ref)
    frame, ours_track, ref_track, gps_track, h_err, gps_err = _positions(log, review, trace, notes)
    return ReferenceReview(replay, reference, ours_euler, ref_euler, tilt, yaw, frame,
                           ours_track, ref_track, gps_track, h_err, gps_err,
                           tuple(notes))  # fmt: skip


def _positions(log: FlightLog, review: FlightReview, trace, notes: list[str]):
    pos = log.topic("reference/position") if log.has("reference/position") else None
    ref_lla = None if pos is None else _geodetic(pos)
    where = {"sensors/gps": "the first 3-D GPS fix"}.get(review.home_source, review.home_source)
    anchor, frame = review.home, f"metres about home ({where})"
    if anchor is None and ref_lla is not None:
        first = ref_lla[np.isfinite(ref_lla).all(axis=1)][0]
        anchor, frame = tuple(float(v) for v in first), "metres about the reference's first point"
    ours = None
    if trace is not None and len(trace.pos_t_us) and trace.origin is not None and anchor:
        lat, lon, alt = ned2geodetic(*trace.pos_ned_m.T, *trace.origin)
        ours = Track(_t_s(log, trace.pos_t_us), _about(np.column_stack([lat, lon, alt]), anchor))
    elif trace is not None:
        notes.append("the companion's GPS/INS filter never started (no 3-D GPS fix in the "
                     "log): no track of ours")  # fmt: skip
    gps = review.gps if review.gps is not None and len(review.gps) else None
    reference = None
    if pos is None:
        notes.append("the log has no reference/position: no reference track")
    elif ref_lla is not None and anchor is not None:
        reference = Track(pos.t_s, _about(ref_lla, anchor))
    elif ours is None and gps is None:
        reference = Track(pos.t_s, np.asarray(pos["pos_ned_m"], dtype=float))
        frame = "metres in the reference's own NED frame (it has no geodetic position)"
    else:
        notes.append("the reference position is local NED only (no geodetic position): "
                     "it cannot be put on the GPS tracks, so it is not drawn")  # fmt: skip
    h_err = gps_err = None
    if reference is not None and "own NED" not in frame:
        if ours is not None:
            keep = (reference.t_s >= ours.t_s[0]) & (reference.t_s <= ours.t_s[-1])
            t = reference.t_s[keep]
            i = np.searchsorted(ours.t_s, t, side="right") - 1
            h_err = Series(t, np.hypot(*(ours.ned_m[i, :2] - reference.ned_m[keep, :2]).T))
        if gps is not None:
            at = reference.at(gps.t_s)
            ok = np.isfinite(at).all(axis=1)
            gps_err = Series(gps.t_s[ok], np.hypot(*(gps.ned_m[ok, :2] - at[ok, :2]).T))
    return frame, ours, reference, gps, h_err, gps_err
