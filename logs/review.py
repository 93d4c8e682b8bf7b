"""A flight log put in one frame for review: tracks in NED about home, waypoints, legs,
modes, events, and the metrics of ``quad-logs report`` (``flight_metrics``).

Home: the companion's (from ``estimate/position``, whose NED position is about it),
else the simulator's (``truth``), else the mission file's, else the first 3-D GPS fix.
Every track is put in NED about that one home through ``core.geodesy``, so truth,
filter, raw GPS and waypoints compare directly; truth without a geodetic position
keeps its own ``pos_ned_m``.

Waypoints: from the mission transferred on the ``mavlink`` channel (MISSION_ITEM_INT
frames, e.g. a converted tlog), or from a mission file (``mission=``), made into NED
steps by the companion's own ``core.mission.plan.build_plan``.
Legs: from the "reached item N" events and the spans in the mission mode (logs.metrics).
"""

from __future__ import annotations

import base64
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from core.geodesy import geodetic2ned, ned2geodetic
from logs import metrics
from logs.flight_log import FlightLog, angle_error_deg, interp, interp_angle_deg

REVIEW_TOPICS = (
    "truth",
    "sensors/imu",
    "estimate/attitude",
    "estimate/position",
    "sensors/gps",
    "sensors/baro",
    "sensors/sonar",
    "setpoint",
    "actuators",
    "mode",
    "event",
    "meta",
    "mavlink",
)
_MODE_EVENT = re.compile(r"^mode (\S+) -> (\S+)")
ATTITUDE_SETTLE_S = 3.0  # estimates of the first seconds (convergence) are left out
NAV_KINDS = ("takeoff", "waypoint", "loiter", "land")


@dataclass(frozen=True)
class Track:
    t_s: np.ndarray
    ned_m: np.ndarray  # (N, 3)

    def __len__(self) -> int:
        return len(self.t_s)

    def at(self, t_s) -> np.ndarray:
        return interp(t_s, self.t_s, self.ned_m)


@dataclass(frozen=True)
class Waypoint:
    seq: int
    kind: str
    ned_m: tuple[float, float, float] | None  # None: wherever the vehicle is (a landing)
    radius_m: float = math.nan  # the acceptance radius the autopilot flies to


@dataclass(frozen=True)
class WaypointArrival:
    """How one waypoint was reached: the one definition of the waypoint error, used by
    ``quad-logs report`` and the SITL summary alike.

    ``error_m`` (3-D, with ``horizontal_m`` and ``vertical_m``): the true position when
    the autopilot said "reached item N" against the waypoint as the mission places it in
    the world: its latitude and longitude, its altitude above the true take-off point,
    both in the simulator's own frame (truth ``pos_ned_m``). So it includes every error
    of the vehicle: the estimate's, the control's and that of the home altitude the
    companion took from GPS. ``estimate_distance_m``: the companion's estimate against
    the waypoint in its own frame (about its home) at that moment, which is what its
    acceptance test compares with ``radius_m``: ``within`` is that test. Without truth
    (an imported log) ``error_m`` is the estimate's distance."""

    seq: int
    reached_s: float | None  # None: never reached
    radius_m: float
    error_m: float
    horizontal_m: float
    vertical_m: float
    estimate_distance_m: float
    within: bool | None  # None: not reached


@dataclass(frozen=True)
class ModeChange:
    t_s: float
    mode: str
    armed: bool
    label: str = ""  # the name a ground station shows (ArduCopter's, from the HEARTBEATs)


@dataclass(frozen=True)
class Event:
    t_s: float
    severity: str
    source: str
    text: str


@dataclass(frozen=True)
class LegReview:
    leg: metrics.Leg
    start_ned_m: tuple[float, float, float] | None
    end_ned_m: tuple[float, float, float] | None
    cross_track_rmse_m: float
    cross_track_max_m: float
    waypoint_error_m: float


@dataclass(frozen=True)
class FlightReview:
    log: FlightLog
    home: tuple[float, float, float] | None  # lat_deg, lon_deg, alt_msl_m
    home_source: str
    truth: Track | None
    estimate: Track | None
    estimate_valid: np.ndarray | None  # position_valid per estimate sample
    gps: Track | None  # 3-D fixes only
    waypoints: tuple[Waypoint, ...]
    mission_source: str  # "mavlink", a file name, or "" without a mission
    mode_changes: tuple[ModeChange, ...]
    mission_spans: tuple[tuple[float, float], ...]
    events: tuple[Event, ...]
    legs: tuple[LegReview, ...]


# ------------------------------------------------------------------------------ home
def _lla(topic) -> np.ndarray | None:
    if topic is None or "lat_deg" not in topic or "lon_deg" not in topic:
        return None
    alt = topic.get("alt_msl_m")
    if alt is None:
        return None
    lla = np.column_stack([topic["lat_deg"], topic["lon_deg"], alt]).astype(float)
    return lla


def _home_from(topic) -> tuple[float, float, float] | None:
    """Home from a topic with both NED about home and geodetic position: the geodetic
    point at minus the NED offset from the sample nearest home (where the two frames
    are the same to millimetres)."""
    lla = _lla(topic)
    if lla is None or "pos_ned_m" not in topic:
        return None
    ned = np.asarray(topic["pos_ned_m"], dtype=float)
    good = np.isfinite(ned).all(axis=1) & np.isfinite(lla).all(axis=1)
    if not good.any():
        return None
    i = int(np.flatnonzero(good)[np.argmin(np.linalg.norm(ned[good], axis=1))])
    lat, lon, alt = ned2geodetic(-ned[i, 0], -ned[i, 1], -ned[i, 2], *lla[i])
    return float(lat), float(lon), float(alt)


def _find_home(log: FlightLog, mission) -> tuple[tuple[float, float, float] | None, str]:
    for name in ("estimate/position", "truth"):
        if log.has(name):
            home = _home_from(log.topic(name))
            if home is not None:
                return home, name
    if mission is not None and mission.home is not None:
        h = mission.home
        return (h.lat_deg, h.lon_deg, h.alt_m), "mission"
    if log.has("sensors/gps"):
        gps = log.topic("sensors/gps")
        lla = _lla(gps)
        if lla is not None:
            fix = np.asarray(gps.get("fix_type", np.full(len(gps), 3)), dtype=float)
            good = np.flatnonzero((fix >= 3) & np.isfinite(lla).all(axis=1))
            if len(good):
                return tuple(float(v) for v in lla[good[0]]), "sensors/gps"
    return None, ""


def _ned(lla: np.ndarray, home) -> np.ndarray:
    n, e, d = geodetic2ned(lla[:, 0], lla[:, 1], lla[:, 2], *home)
    return np.column_stack([n, e, d]).astype(float)


# --------------------------------------------------------------------------- mission
def mission_items_from_mavlink(topic) -> list:
    """The last complete mission (MISSION_COUNT then items 0..n-1, mission type 0) in
    the raw frames of a ``mavlink`` topic, as MissionItems; [] if there is none."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from core.mavlink import item_fields
    from core.mission.plan import MissionItem

    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    count: int | None = None
    items: dict[int, object] = {}
    complete: list = []
    for data in topic["data_b64"]:
        try:
            frame = base64.b64decode(str(data))
            messages = parser.parse_buffer(frame) or []
        except (ValueError, TypeError, mavlink.MAVError):
            continue
        for msg in messages:
            kind = msg.get_type()
            if getattr(msg, "mission_type", 0) != 0:
                continue
            if kind == "MISSION_COUNT":
                count, items = int(msg.count), {}
            elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and count is not None:
                try:
                    items[int(msg.seq)] = MissionItem(**item_fields(msg))
                except (ValueError, TypeError):
                    continue
                if len(items) == count and sorted(items) == list(range(count)):
                    complete = [items[k] for k in range(count)]
    return complete


def _waypoints(items: list, home, here_ned_m) -> tuple[Waypoint, ...]:
    from core.mission.plan import build_plan

    steps = build_plan(items, home, tuple(here_ned_m))
    return tuple(
        Waypoint(seq=s.seq, kind=s.kind, ned_m=s.target_ned_m, radius_m=s.radius_m)
        for s in steps
        if s.kind in NAV_KINDS
    )


def _file_items(mission, home) -> list:
    """A mission file's items behind a home item 0, as the companion loads them."""
    from core.mission.plan import MissionItem

    home_item = MissionItem(
        seq=0, frame=0, command=16, lat_deg=home[0], lon_deg=home[1], alt_m=home[2]
    )
    return [home_item, *mission.items]


# ---------------------------------------------------------------------------- review
def review_flight(log: FlightLog, *, mission=None, mission_name: str = "") -> FlightReview:
    """Put ``log`` in one frame. ``mission``: a ``core.mission.files.Mission`` (from
    ``read_mission``), used when the log carries no mission of its own."""
    home, home_source = _find_home(log, mission)
    truth = estimate = gps = None
    valid = None
    if log.has("truth"):
        tr = log.topic("truth")
        lla = _lla(tr)
        if home is not None and lla is not None and np.isfinite(lla).any():
            truth = Track(tr.t_s, _ned(lla, home))
        elif "pos_ned_m" in tr:
            truth = Track(tr.t_s, np.asarray(tr["pos_ned_m"], dtype=float))
    if log.has("estimate/position"):
        ep = log.topic("estimate/position")
        if "pos_ned_m" in ep:
            estimate = Track(ep.t_s, np.asarray(ep["pos_ned_m"], dtype=float))
        elif home is not None and _lla(ep) is not None:
            estimate = Track(ep.t_s, _ned(_lla(ep), home))
        if estimate is not None:
            v = ep.get("position_valid")
            valid = np.ones(len(ep), dtype=bool) if v is None else np.asarray(v, dtype=bool)
    if log.has("sensors/gps") and home is not None:
        g = log.topic("sensors/gps")
        lla = _lla(g)
        if lla is not None:
            fix = np.asarray(g.get("fix_type", np.full(len(g), 3)), dtype=float)
            good = (fix >= 3) & np.isfinite(lla).all(axis=1)
            gps = Track(g.t_s[good], _ned(lla[good], home))

    events: list[Event] = []
    if log.has("event"):
        ev = log.topic("event")
        n = len(ev)
        sev = ev.get("severity", np.full(n, "info", dtype=object))
        src = ev.get("source", np.full(n, "", dtype=object))
        for t, s, so, text in zip(ev.t_s, sev, src, ev["text"], strict=True):
            events.append(Event(float(t), str(s), "" if so is None else str(so), str(text)))
    modes: list[ModeChange] = []
    spans: list[tuple[float, float]] = []
    if log.has("mode"):
        m = log.topic("mode")
        names = [str(x) for x in m["mode"]]
        armed = m.get("armed", np.zeros(len(m), dtype=bool))
        previous_t = -math.inf
        for t, name, arm in zip(m.t_s, names, armed, strict=True):
            if not modes or modes[-1].mode != name or modes[-1].armed != bool(arm):
                before = modes[-1].mode if modes else None
                at = _mode_event_time(events, before, name, previous_t, float(t))
                modes.append(ModeChange(at, name, bool(arm)))
            previous_t = float(t)
        spans = metrics.mission_intervals(
            [c.t_s for c in modes], [c.mode for c in modes], end_s=log.duration_s
        )
    modes = _ground_station_names(log, modes)
    items: list = []
    mission_source = ""
    if log.has("mavlink"):
        items = mission_items_from_mavlink(log.topic("mavlink"))
        mission_source = "mavlink" if items else ""
    if not items and mission is not None and home is not None:
        items = _file_items(mission, home)
        mission_source = mission_name or "mission file"
    here = (0.0, 0.0, 0.0)
    track = truth if truth is not None else estimate
    if spans and track is not None:
        at = track.at(np.array([spans[0][0]]))[0]
        if np.isfinite(at).all():
            here = tuple(float(v) for v in at)
    waypoints = _waypoints(items, home, here) if items and home is not None else ()

    reached_t, reached_seq = metrics.reached_items(
        [e.t_s for e in events], [e.text for e in events]
    )
    nav_seqs = [w.seq for w in waypoints]
    final_seq = nav_seqs[-1] if nav_seqs else None
    legs = metrics.legs(reached_t, reached_seq, spans, final_seq=final_seq)
    leg_reviews = tuple(_leg_review(leg, legs, waypoints, track) for leg in legs)
    review = FlightReview(
        log=log,
        home=home,
        home_source=home_source,
        truth=truth,
        estimate=estimate,
        estimate_valid=valid,
        gps=gps,
        waypoints=waypoints,
        mission_source=mission_source,
        mode_changes=tuple(modes),
        mission_spans=tuple(spans),
        events=tuple(events),
        legs=leg_reviews,
    )
    # the waypoint error of each leg is the one of waypoint_arrivals
    errors = {a.seq: (a.reached_s, a.error_m) for a in waypoint_arrivals(review)}
    legs_with_errors = []
    for lr in leg_reviews:
        reached_s, error_m = errors.get(lr.leg.seq, (None, math.nan))
        same = reached_s is not None and abs(reached_s - lr.leg.end_s) < 1e-6
        legs_with_errors.append(replace(lr, waypoint_error_m=error_m if same else math.nan))
    return replace(review, legs=tuple(legs_with_errors))


def mavlink_messages(log: FlightLog, names: set[str]) -> list[tuple[float, str, object]]:
    """(t_s, direction, pymavlink message) of the frames named ``names`` on the
    ``mavlink`` channel, decoded from the raw frames (older logs carry no fields)."""
    if not log.has("mavlink"):
        return []
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    topic = log.topic("mavlink")
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    n = len(topic)
    kinds = topic.get("msg_name", np.full(n, "", dtype=object))
    directions = topic.get("direction", np.full(n, "", dtype=object))
    out = []
    for t, kind, direction, data in zip(topic.t_s, kinds, directions, topic["data_b64"],
                                        strict=True):  # fmt: skip
        if kind not in names:
            continue
        try:
            messages = parser.parse_buffer(base64.b64decode(str(data))) or []
        except (ValueError, TypeError, mavlink.MAVError):
            continue
        out += [(float(t), str(direction), m) for m in messages if m.get_type() in names]
    return out


def _ground_station_names(log: FlightLog, modes: list[ModeChange]) -> list[ModeChange]:
    """Each mode labelled as a ground station shows it: the ArduCopter name (pymavlink's
    COPTER_MODE enum) of the HEARTBEAT custom_mode the vehicle sent next in that mode (the
    most common such name for each of the companion's names), else the name upper-cased."""
    from collections import Counter

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    names_by_number = {number: entry.name.removeprefix("COPTER_MODE_")
                       for number, entry in mavlink.enums["COPTER_MODE"].items()}  # fmt: skip
    beats = [(t, m) for t, d, m in mavlink_messages(log, {"HEARTBEAT"}) if d != "rx"]
    beats = [(t, m) for t, m in beats if m.type != 6]  # not a ground station's own
    times = np.array([t for t, _ in beats])
    seen: dict[str, Counter] = {}
    for k, change in enumerate(modes):
        end = modes[k + 1].t_s if k + 1 < len(modes) else math.inf
        i = int(np.searchsorted(times, change.t_s, side="right")) if len(times) else 0
        if i < len(times) and times[i] < end:
            number = int(beats[i][1].custom_mode)
            name = names_by_number.get(number, f"MODE_{number}")
            seen.setdefault(change.mode, Counter())[name] += 1
    names = {mode: counts.most_common(1)[0][0] for mode, counts in seen.items()}
    return [replace(c, label=names.get(c.mode, c.mode.upper())) for c in modes]


def _mode_event_time(events, before: str | None, after: str, after_s: float, at_s: float):
    """When the mode really changed: the autopilot's "mode <before> -> <after>" event
    between the last sample in the old mode and the first in the new one (mode samples
    may be a second apart: a tlog's heartbeats), else the first new sample's time."""
    times = []
    for e in events:
        m = _MODE_EVENT.match(e.text)
        if m is None or not after_s < e.t_s <= at_s:
            continue
        old, new = m.group(1).lower(), m.group(2).lower()
        if new == after.lower() and (before is None or old == before.lower()):
            times.append(e.t_s)
    return min(times, default=at_s)


def _leg_review(leg: metrics.Leg, legs: list, waypoints, track: Track | None) -> LegReview:
    by_seq = {w.seq: w for w in waypoints}
    end = by_seq.get(leg.seq) if leg.seq is not None else None
    end_ned = end.ned_m if end is not None else None
    # the leg's line starts at the previous item when the previous leg reached it right
    # before this one began, else where the vehicle was when the leg began
    start_ned = None
    before = [g for g in legs if g.end_s <= leg.start_s and g is not leg]
    if before and before[-1].seq in by_seq and abs(before[-1].end_s - leg.start_s) < 1e-6:
        start_ned = by_seq[before[-1].seq].ned_m
    nan = math.nan
    if track is None or len(track) == 0:
        return LegReview(leg, start_ned, end_ned, nan, nan, nan)
    if start_ned is None:
        at = track.at(np.array([leg.start_s]))[0]
        start_ned = tuple(float(v) for v in at) if np.isfinite(at).all() else None
    inside = (track.t_s >= leg.start_s) & (track.t_s <= leg.end_s)
    xt_rmse = xt_max = nan
    if end_ned is not None and start_ned is not None and inside.any():
        ne = track.ned_m[inside, :2]
        xt_rmse = metrics.cross_track_rmse_m(ne, start_ned[:2], end_ned[:2])
        xt_max = metrics.cross_track_max_m(ne, start_ned[:2], end_ned[:2])
    return LegReview(leg, start_ned, end_ned, xt_rmse, xt_max, nan)  # error: waypoint_arrivals


# ------------------------------------------------------------------------- waypoints
RADIUS_SLACK_M = 0.05  # the estimate interpolated between control steps: about a step's travel


def waypoint_arrivals(review: FlightReview) -> tuple[WaypointArrival, ...]:
    """Each positioned waypoint (``waypoint`` and ``loiter``) of the mission, in order,
    with how it was reached (``WaypointArrival``); the first "reached item N" counts."""
    log = review.log
    reached_t, reached_seq = metrics.reached_items(
        [e.t_s for e in review.events], [e.text for e in review.events]
    )
    first: dict[int, float] = {}
    for t_s, seq in zip(reached_t, reached_seq, strict=True):
        first.setdefault(int(seq), float(t_s))
    points = [w for w in review.waypoints if w.kind in ("waypoint", "loiter") and w.ned_m]
    truth = log.topic("truth") if log.has("truth") else None
    true_home = _home_from(truth) if truth is not None else None
    nan = math.nan
    out = []
    for w in points:
        t = first.get(w.seq)
        if t is None or review.home is None:
            out.append(WaypointArrival(w.seq, t, w.radius_m, nan, nan, nan, nan, None))
            continue
        estimate_m = nan
        if review.estimate is not None:
            at = review.estimate.at(np.array([t]))[0]
            estimate_m = float(np.linalg.norm(at - np.asarray(w.ned_m)))
        error = np.full(3, nan)
        if true_home is not None and "pos_ned_m" in truth:
            # the waypoint in the world: its lat/lon, its height above the true take-off point
            lat, lon, _ = ned2geodetic(*w.ned_m, *review.home)
            north, east, _ = geodetic2ned(lat, lon, true_home[2], *true_home)
            target = np.array([float(north), float(east), w.ned_m[2]])
            error = interp(np.array([t]), truth.t_s, np.asarray(truth["pos_ned_m"], float))[0]
            error = error - target
        elif review.estimate is not None:
            error = review.estimate.at(np.array([t]))[0] - np.asarray(w.ned_m)
        within = None
        if math.isfinite(estimate_m):
            within = bool(estimate_m <= w.radius_m + RADIUS_SLACK_M)
        out.append(WaypointArrival(
            seq=w.seq, reached_s=t, radius_m=w.radius_m,
            error_m=float(np.linalg.norm(error)), horizontal_m=float(np.hypot(*error[:2])),
            vertical_m=float(error[2]), estimate_distance_m=estimate_m, within=within,
        ))  # fmt: skip
    return tuple(out)


# --------------------------------------------------------------------------- metrics
def attitude_comparison(log: FlightLog) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t_s, estimate_deg, truth_deg at the estimate times) or None without both topics."""
    if not (log.has("estimate/attitude") and log.has("truth")):
        return None
    att, tr = log.topic("estimate/attitude"), log.topic("truth")
    if "euler_deg" not in att or "euler_deg" not in tr:
        return None
    truth_deg = interp_angle_deg(att.t_s, tr.t_s, tr["euler_deg"])
    return att.t_s, np.asarray(att["euler_deg"], dtype=float), truth_deg


def attitude_errors(log: FlightLog, settle_s: float = ATTITUDE_SETTLE_S):
    """(t_s, error_deg (N, 3)) after the first ``settle_s`` of estimates, or None."""
    comparison = attitude_comparison(log)
    if comparison is None:
        return None
    t, est, ref = comparison
    keep = t >= t[0] + settle_s if len(t) else np.zeros(0, dtype=bool)
    return t[keep], angle_error_deg(est[keep], ref[keep])


def gps_innovations(review: FlightReview):
    """(t_s, innovation_ned_m (N, 3), sigma_ned_m (N, 3)) or None: each 3-D fix minus the
    filter's estimate just before it (the prior's position, as the filter saw it), and
    the 1-sigma bound sqrt(P + R) of that difference, with P from the estimate's
    covariance diagonal and R = eph^2 (horizontal), epv^2 (vertical) from the fix.
    Logged innovations are not used: the filter's last one is most often the
    barometer's, which overwrites the GPS one every IMU step."""
    log = review.log
    if review.gps is None or review.estimate is None or not log.has("estimate/position"):
        return None
    ep = log.topic("estimate/position")
    g = log.topic("sensors/gps")
    fix = np.asarray(g.get("fix_type", np.full(len(g), 3)), dtype=float)
    lla = _lla(g)
    good = (fix >= 3) & np.isfinite(lla).all(axis=1)
    t_gps = g.t_s[good]
    idx = np.searchsorted(review.estimate.t_s, t_gps, side="left") - 1
    ok = idx >= 0
    t_gps, idx = t_gps[ok], idx[ok]
    prior = review.estimate.ned_m[idx]
    innovation = review.gps.ned_m[ok] - prior
    cov = ep.get("covariance_diag")
    p = np.full((len(idx), 3), np.nan)
    if cov is not None and np.ndim(cov) == 2 and cov.shape[1] >= 3:
        p = np.asarray(cov, dtype=float)[idx, :3]
    eph = np.asarray(g.get("eph_m", np.full(len(g), np.nan)), dtype=float)[good][ok]
    epv = np.asarray(g.get("epv_m", np.full(len(g), np.nan)), dtype=float)[good][ok]
    r = np.column_stack([eph**2, eph**2, epv**2])
    return t_gps, innovation, np.sqrt(p + r)


def flight_metrics(review: FlightReview, *, settle_s: float = ATTITUDE_SETTLE_S) -> dict:
    """The numbers of ``metrics.json`` (see docs in logs/report.py)."""
    log = review.log
    out: dict = {
        "file": str(log.path),
        "vehicle_id": log.vehicle_id,
        "complete": log.complete,
        "duration_s": log.duration_s,
        "messages": {name: len(t) for name, t in log.topics.items()},
        "home": None
        if review.home is None
        else dict(zip(("lat_deg", "lon_deg", "alt_msl_m"), review.home, strict=True))
        | {"source": review.home_source},
    }
    errors = attitude_errors(log, settle_s)
    out["attitude_rmse_deg"] = None
    if errors is not None and len(errors[0]):
        zeros = np.zeros_like(errors[1])
        out["attitude_rmse_deg"] = metrics.attitude_rmse_deg(errors[1], zeros).as_dict()
        out["attitude_rmse_deg"]["settle_s"] = settle_s
    pos: dict = {}
    if review.truth is not None and review.estimate is not None:
        keep = review.estimate_valid
        est = review.estimate.ned_m[keep]
        tru = review.truth.at(review.estimate.t_s[keep])
        pos["kf_h_rmse_m"] = metrics.kf_h_rmse_m(est, tru)
        pos["kf_v_rmse_m"] = metrics.vertical_rmse_m(est, tru)
    if review.truth is not None and review.gps is not None:
        tru = review.truth.at(review.gps.t_s)
        pos["gps_h_rmse_m"] = metrics.gps_h_rmse_m(review.gps.ned_m, tru)
        pos["gps_v_rmse_m"] = metrics.vertical_rmse_m(review.gps.ned_m, tru)
    out["position_rmse_m"] = pos or None
    innovations = gps_innovations(review)
    out["gps_innovations"] = None
    if innovations is not None and len(innovations[0]):
        _, y, sigma = innovations
        inside = np.abs(y) <= sigma
        known = np.isfinite(sigma)
        out["gps_innovations"] = {
            "count": len(y),
            "within_1sigma_fraction": {
                axis: float(inside[known[:, k], k].mean()) if known[:, k].any() else None
                for k, axis in enumerate(("north", "east", "down"))
            },
        }
    out["legs"] = [
        {
            "seq": lr.leg.seq,
            "reached": lr.leg.reached,
            "start_s": lr.leg.start_s,
            "end_s": lr.leg.end_s,
            "duration_s": lr.leg.duration_s,
            "cross_track_rmse_m": lr.cross_track_rmse_m,
            "cross_track_max_m": lr.cross_track_max_m,
            "waypoint_error_m": lr.waypoint_error_m,
        }
        for lr in review.legs
    ]
    reached_t, _ = metrics.reached_items(
        [e.t_s for e in review.events], [e.text for e in review.events]
    )
    m_t = [c.t_s for c in review.mode_changes]
    m_names = [c.mode for c in review.mode_changes]
    out["mission_time_s"] = metrics.mission_time_s(m_t, m_names, reached_t) if m_t else None
    out["failsafes"] = [
        {"t_s": f.t_s, "name": f.name, "text": f.text}
        for f in metrics.failsafes([e.t_s for e in review.events], [e.text for e in review.events])
    ]
    out["waypoint_arrivals"] = [
        {
            "seq": a.seq,
            "reached_s": a.reached_s,
            "radius_m": a.radius_m,
            "error_m": a.error_m,
            "horizontal_m": a.horizontal_m,
            "vertical_m": a.vertical_m,
            "estimate_distance_m": a.estimate_distance_m,
            "within": a.within,
        }
        for a in waypoint_arrivals(review)
    ]
    out["mission_source"] = review.mission_source or None
    out["waypoints"] = [
        {"seq": w.seq, "kind": w.kind, "ned_m": None if w.ned_m is None else list(w.ned_m)}
        for w in review.waypoints
    ]
    return json_safe(out)


def json_safe(value):
    """NaN and infinity as None, numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def load_mission(path: Path):
    """A mission file through the ground station's reader (MissionFileError if bad)."""
    from core.mission.files import read_mission

    return read_mission(path)
