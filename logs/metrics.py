"""Flight metrics as pure functions over numpy arrays (no files, no plotting).

Used by ``quad-logs report`` and by the SITL harness's summary. Conventions: positions
NED in metres, ``*_ne_m`` arrays are (N, 2) north/east, ``*_ned_m`` (N, 3); angles in
degrees, roll/pitch/yaw columns; times in seconds. Arrays passed together are aligned
sample for sample (``logs.flight_log.interp`` does that); rows with a NaN anywhere are left
out of every statistic, and a statistic over no rows is NaN.

RMSE is the report's (4.20): sqrt(mean(e^2)).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "MISSION_MODES",
    "AxisRmseDeg",
    "FailsafeFired",
    "Leg",
    "attitude_errors_deg",
    "attitude_rmse_deg",
    "cross_track_m",
    "cross_track_max_m",
    "cross_track_rmse_m",
    "error_autocorrelation",
    "failsafes",
    "gps_h_rmse_m",
    "horizontal_rmse_m",
    "kf_h_rmse_m",
    "legs",
    "mission_intervals",
    "mission_time_s",
    "reached_items",
    "rmse",
    "vertical_rmse_m",
    "waypoint_errors_m",
]

MISSION_MODES = ("mission", "auto")  # mode names (any case) that fly the mission
_REACHED = re.compile(r"^reached item (\d+)\b", re.IGNORECASE)
_FAILSAFE = re.compile(r"^FAILSAFE ([\w-]+): ?(.*)$")


def _rows(*arrays: np.ndarray, width: int | None = None) -> list[np.ndarray]:
    out = [np.asarray(a, dtype=float) for a in arrays]
    n = len(out[0])
    for a in out:
        if len(a) != n:
            raise ValueError(f"arrays must be aligned, got lengths {[len(x) for x in out]}")
        if width is not None and (a.ndim != 2 or a.shape[1] < width):
            raise ValueError(f"need (N, {width}) arrays, got shape {a.shape}")
    return out


def _finite_rows(*arrays: np.ndarray) -> np.ndarray:
    keep = np.ones(len(arrays[0]), dtype=bool)
    for a in arrays:
        keep &= np.isfinite(a).all(axis=1) if a.ndim == 2 else np.isfinite(a)
    return keep


def rmse(errors) -> float:
    """sqrt(mean(e^2)) over the finite values of ``errors`` (4.20); NaN if there are none."""
    e = np.asarray(errors, dtype=float).ravel()
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if len(e) else math.nan


# ------------------------------------------------------------------------- attitude
@dataclass(frozen=True)
class AxisRmseDeg:
    roll_deg: float
    pitch_deg: float
    yaw_deg: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def attitude_errors_deg(estimate_euler_deg, truth_euler_deg) -> np.ndarray:
    """(N, 3) estimate minus truth per axis, each wrapped to (-180, 180] (yaw passes
    +-180: 179 - (-179) is -2)."""
    est, ref = _rows(estimate_euler_deg, truth_euler_deg, width=3)
    d = est[:, :3] - ref[:, :3]
    return np.mod(d + 180.0, 360.0) - 180.0


def attitude_rmse_deg(estimate_euler_deg, truth_euler_deg) -> AxisRmseDeg:
    """RMSE per axis (roll, pitch, yaw) of aligned (N, 3) Euler angles in degrees, with
    the yaw error wrapped; rows with a NaN are left out."""
    err = attitude_errors_deg(estimate_euler_deg, truth_euler_deg)
    err = err[_finite_rows(err)]
    per_axis = [rmse(err[:, k]) for k in range(3)]
    return AxisRmseDeg(*per_axis)


def error_autocorrelation(error, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """(lags, rho): the error's cross-correlation with itself, normalised to 1 at lag 0,
    for lags -max_lag..max_lag (report fig. 8.3: white, uncorrelated noise would be 0
    everywhere but the centre). The mean is removed first; NaN samples are dropped."""
    from scipy.signal import correlate

    e = np.asarray(error, dtype=float)
    e = e[np.isfinite(e)]
    e = e - e.mean() if len(e) else e
    lags = np.arange(-max_lag, max_lag + 1)
    energy = float(np.dot(e, e))
    if len(e) < 2 or energy == 0.0:
        return lags, np.full(len(lags), np.nan)
    full = correlate(e, e, mode="full", method="fft") / energy
    centre = len(e) - 1
    rho = np.full(len(lags), np.nan)
    valid = np.abs(lags) <= centre
    rho[valid] = full[centre + lags[valid]]
    return lags, rho


# ------------------------------------------------------------------------- position
def horizontal_rmse_m(pos_ne_m, truth_ne_m) -> float:
    """sqrt(mean(dn^2 + de^2)) of aligned (N, 2+) north/east positions (the first two
    columns are used, so (N, 3) NED arrays work too)."""
    p, t = _rows(pos_ne_m, truth_ne_m, width=2)
    d = p[:, :2] - t[:, :2]
    d = d[_finite_rows(d)]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1)))) if len(d) else math.nan


def vertical_rmse_m(pos_ned_m, truth_ned_m) -> float:
    """RMSE of the down (third) column of aligned (N, 3) NED positions."""
    p, t = _rows(pos_ned_m, truth_ned_m, width=3)
    return rmse(p[:, 2] - t[:, 2])


def kf_h_rmse_m(estimate_ne_m, truth_ne_m) -> float:
    """Horizontal RMSE of the GPS filter's position against truth (aligned arrays)."""
    return horizontal_rmse_m(estimate_ne_m, truth_ne_m)


def gps_h_rmse_m(gps_ne_m, truth_ne_m) -> float:
    """Horizontal RMSE of the raw GPS fixes against truth at the fix times."""
    return horizontal_rmse_m(gps_ne_m, truth_ne_m)


def cross_track_m(pos_ne_m, start_ne_m, end_ne_m) -> np.ndarray:
    """Signed distance of each position from the line through the leg's start and end
    (north/east; positive to the right of the direction of travel, as a cross-track
    error is). A leg of zero length (a take-off, a hold) gives the distance from its
    point, unsigned."""
    (p,) = _rows(pos_ne_m, width=2)
    a = np.asarray(start_ne_m, dtype=float)[:2]
    b = np.asarray(end_ne_m, dtype=float)[:2]
    d = b - a
    length = float(np.hypot(*d))
    rel = p[:, :2] - a
    if length < 1e-9:
        return np.hypot(rel[:, 0], rel[:, 1])
    # z of (d x rel) with x north, y east: positive when rel is east of d (its right)
    return (d[0] * rel[:, 1] - d[1] * rel[:, 0]) / length


def cross_track_rmse_m(pos_ne_m, start_ne_m, end_ne_m) -> float:
    """RMSE of ``cross_track_m``."""
    return rmse(cross_track_m(pos_ne_m, start_ne_m, end_ne_m))


def cross_track_max_m(pos_ne_m, start_ne_m, end_ne_m) -> float:
    """Largest |cross_track_m|; NaN with no finite sample."""
    xt = np.abs(cross_track_m(pos_ne_m, start_ne_m, end_ne_m))
    xt = xt[np.isfinite(xt)]
    return float(xt.max()) if len(xt) else math.nan


def waypoint_errors_m(t_s, pos_ned_m, waypoints_ned_m, reached_t_s) -> np.ndarray:
    """Distance (3-D) of the vehicle from each waypoint when it was declared reached:
    ``pos_ned_m`` (N, 3) sampled at ``t_s`` is interpolated at ``reached_t_s`` (one per
    waypoint, NaN for a waypoint never reached, which gives NaN)."""
    t, p = _rows(t_s, pos_ned_m)
    w = np.asarray(waypoints_ned_m, dtype=float).reshape(-1, 3)
    r = np.asarray(reached_t_s, dtype=float).ravel()
    if len(r) != len(w):
        raise ValueError(f"{len(w)} waypoints but {len(r)} reached times")
    out = np.full(len(w), np.nan)
    keep = _finite_rows(p) & np.isfinite(t)
    t, p = t[keep], p[keep]
    if len(t) == 0:
        return out
    for i, (wp, tr) in enumerate(zip(w, r, strict=True)):
        if np.isfinite(tr) and t[0] <= tr <= t[-1]:
            at = np.array([np.interp(tr, t, p[:, k]) for k in range(3)])
            out[i] = float(np.linalg.norm(at - wp))
    return out


# ----------------------------------------------------------------------- the mission
@dataclass(frozen=True)
class Leg:
    """A stretch of the mission flown toward one item."""

    seq: int | None  # the item reached at its end; None if the leg was interrupted
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def reached(self) -> bool:
        return self.seq is not None


@dataclass(frozen=True)
class FailsafeFired:
    t_s: float
    name: str  # e.g. "gps", "battery-low", "geofence"
    text: str


def reached_items(event_t_s, event_texts: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(times, seqs) of the "reached item N" events, in time order; a repeat of the same
    item straight after itself (the same event from two sources) is dropped."""
    times, seqs = [], []
    order = np.argsort(np.asarray(event_t_s, dtype=float), kind="stable")
    for i in order:
        m = _REACHED.match(str(event_texts[i]))
        if m is None:
            continue
        seq = int(m.group(1))
        if seqs and seqs[-1] == seq:
            continue
        times.append(float(event_t_s[i]))
        seqs.append(seq)
    return np.array(times, dtype=float), np.array(seqs, dtype=int)


def mission_intervals(
    mode_t_s, modes: Sequence[str], *, end_s: float | None = None, mission_modes=MISSION_MODES
) -> list[tuple[float, float]]:
    """[(start, end)] of the spans spent in a mission mode, from the mode samples (times
    increasing); a span still open at the last sample ends at ``end_s`` (default: the
    last sample's time)."""
    t = np.asarray(mode_t_s, dtype=float)
    if len(t) != len(modes):
        raise ValueError(f"{len(t)} mode times but {len(modes)} modes")
    names = {m.lower() for m in mission_modes}
    spans: list[tuple[float, float]] = []
    start = None
    for ti, mode in zip(t, modes, strict=True):
        inside = str(mode).lower() in names
        if inside and start is None:
            start = float(ti)
        elif not inside and start is not None:
            spans.append((start, float(ti)))
            start = None
    if start is not None:
        spans.append((start, float(t[-1] if end_s is None else end_s)))
    return spans


def legs(
    reached_t_s, reached_seq, intervals: Sequence[tuple[float, float]], *, final_seq=None
) -> list[Leg]:
    """The legs of a mission, in time order.

    Each "reached item" event ends a leg, which began at the previous event or at the
    entry into the mission mode (``intervals``, from ``mission_intervals``), whichever is
    later; an event outside every mission span ends a leg begun at the previous event.
    A mission span left before its next item was reached (a failsafe, a pause) ends an
    interrupted leg (seq None) when the mission went on to reach items afterwards, or,
    with ``final_seq`` (the mission's last item) given, when that item was never reached.
    """
    times = np.asarray(reached_t_s, dtype=float)
    seqs = np.asarray(reached_seq, dtype=int)
    if len(times) != len(seqs):
        raise ValueError(f"{len(times)} reached times but {len(seqs)} items")
    order = np.argsort(times, kind="stable")
    times, seqs = times[order], seqs[order]
    spans = sorted((float(a), float(b)) for a, b in intervals)
    out: list[Leg] = []
    for i, (t, seq) in enumerate(zip(times, seqs, strict=True)):
        previous = float(times[i - 1]) if i else None
        span = next((s for s in spans if s[0] <= t <= s[1]), None)
        if span is not None:
            begin = span[0] if previous is None else max(span[0], previous)
        else:
            begin = float(t) if previous is None else previous
        out.append(Leg(seq=int(seq), start_s=begin, end_s=float(t)))
    finished = final_seq is not None and int(final_seq) in set(seqs.tolist())
    for k, (start, end) in enumerate(spans):
        inside = times[(times >= start) & (times <= end)]
        begin = float(inside[-1]) if len(inside) else start
        goes_on = bool((times > end).any())
        abandoned = final_seq is not None and not finished and k == len(spans) - 1
        if end > begin and (goes_on or abandoned):
            out.append(Leg(seq=None, start_s=begin, end_s=end))
    return sorted(out, key=lambda leg: (leg.end_s, leg.start_s))


def mission_time_s(
    mode_t_s, modes: Sequence[str], reached_t_s, *, mission_modes=MISSION_MODES
) -> float:
    """From the first entry into a mission mode to the last "reached item" event: the
    time to fly the mission's items (a landing after the last one is not counted). NaN
    without a mission mode or without a reached item after it."""
    spans = mission_intervals(mode_t_s, modes, mission_modes=mission_modes)
    r = np.asarray(reached_t_s, dtype=float)
    if not spans or len(r) == 0:
        return math.nan
    start = spans[0][0]
    after = r[r >= start]
    return float(after.max() - start) if len(after) else math.nan


def failsafes(event_t_s, event_texts: Sequence[str]) -> list[FailsafeFired]:
    """The failsafes fired, from the autopilot's "FAILSAFE <name>: <text>" events, in
    time order."""
    out = []
    for t, text in sorted(zip(np.asarray(event_t_s, dtype=float), event_texts, strict=True)):
        m = _FAILSAFE.match(str(text))
        if m is not None:
            out.append(FailsafeFired(t_s=float(t), name=m.group(1), text=m.group(2)))
    return out
