"""The run summary: how the flight went (``sitl.run``) and what the log says, as
JSON for scripts and as text and a Markdown report for people.

The figures come from the flight review of ``quad-logs`` (``logs.reader``,
``logs.review``, ``logs.metrics``): the same numbers as ``quad-logs report``. Added
here: the cross-track over all legs together, the arrival error per mission waypoint,
and how the log ends (mode, armed, landed).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.errors import LogError
from core.mission.model import NAV_LOITER_TIME, NAV_WAYPOINT, Mission
from logs import metrics
from logs.reader import read_log
from logs.review import FlightReview, flight_metrics, review_flight, waypoint_arrivals
from sitl.run import RunConfig, VehicleOutcome

REPORT_TIMEOUT_S = 300.0
DEFAULT_RADIUS_M = 1.0  # the companion's WPNAV_RADIUS default, for items that set none
SUMMARY_TOPICS = ("truth", "estimate/attitude", "estimate/position", "sensors/gps", "mode",
                  "event")  # fmt: skip


@dataclass(frozen=True)
class MissionWaypoint:
    seq: int
    lat_deg: float
    lon_deg: float
    alt_above_home_m: float
    radius_m: float  # acceptance radius


def mission_waypoints(mission: Mission) -> list[MissionWaypoint]:
    """The mission's waypoints (NAV_WAYPOINT and NAV_LOITER_TIME at a given position)."""
    home_alt_m = mission.home.alt_m if mission.home is not None else 0.0
    return [
        MissionWaypoint(
            seq=item.seq,
            lat_deg=item.lat_deg,
            lon_deg=item.lon_deg,
            alt_above_home_m=item.alt_m if item.relative_alt else item.alt_m - home_alt_m,
            radius_m=item.param2
            if item.command == NAV_WAYPOINT and item.param2 > 0
            else DEFAULT_RADIUS_M,
        )
        for item in mission.items
        if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME) and not item.at_current_position
    ]


def arrival_figures(review: FlightReview, waypoints: list[MissionWaypoint]) -> dict:
    """Per mission waypoint, in the order of ``waypoints``: the arrival error and whether
    the autopilot's test passed, from ``logs.review.waypoint_arrivals`` (the one
    definition, the same as ``quad-logs report``'s; None where it was not reached)."""
    arrivals = {a.seq: a for a in waypoint_arrivals(review)}
    errors, estimate, within = [], [], []
    for w in waypoints:
        a = arrivals.get(w.seq)
        errors.append(_finite(a.error_m) if a is not None else None)
        estimate.append(_finite(a.estimate_distance_m) if a is not None else None)
        within.append(a.within if a is not None else None)
    return {
        "waypoint_errors_m": errors,
        "waypoint_estimate_distances_m": estimate,
        "waypoint_within": within,
    }


def log_report(log_path: Path, mission_path: Path, out_dir: Path) -> tuple[Path | None, str | None]:
    """``quad-logs report`` of one log, as a process: (report.html, None) or (None, why)."""
    try:
        result = subprocess.run(
            [sys.executable, "-m", "logs.cli", "report", str(log_path), "--mission",
             str(mission_path), "--out", str(out_dir), "--partial"],
            capture_output=True, text=True, timeout=REPORT_TIMEOUT_S,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return None, f"quad-logs report took more than {REPORT_TIMEOUT_S:g} s"
    html_path = out_dir / "report.html"
    if result.returncode != 0 or not html_path.exists():
        lines = (result.stderr or result.stdout).strip().splitlines()
        return None, f"quad-logs report exited {result.returncode}: {lines[-1] if lines else ''}"
    return html_path, None


def _finite(value) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def cross_track_all_legs_m(review: FlightReview) -> np.ndarray:
    """|cross-track| of the true path (the estimate without truth) over every leg that
    has both ends, as ``logs.review`` defines the legs."""
    track = review.truth if review.truth is not None else review.estimate
    if track is None:
        return np.zeros(0)
    parts = []
    for leg in review.legs:
        if leg.start_ned_m is None or leg.end_ned_m is None:
            continue
        inside = (track.t_s >= leg.leg.start_s) & (track.t_s <= leg.leg.end_s)
        if inside.any():
            ne = track.ned_m[inside, :2]
            parts.append(np.abs(metrics.cross_track_m(ne, leg.start_ned_m[:2], leg.end_ned_m[:2])))
    return np.concatenate(parts) if parts else np.zeros(0)


def _log_figures(review: FlightReview, waypoints: list[MissionWaypoint]) -> dict:
    figures = flight_metrics(review)
    attitude = figures["attitude_rmse_deg"] or {}
    position = figures["position_rmse_m"] or {}
    cross_track = cross_track_all_legs_m(review)
    cross_track = cross_track[np.isfinite(cross_track)]
    log = review.log
    last_mode = None
    if log.has("mode"):
        mode = log.topic("mode")
        last_mode = {
            "mode": str(mode["mode"][-1]),
            "armed": bool(mode["armed"][-1]),
            "landed": bool(mode["landed"][-1]) if "landed" in mode else None,
        }
    final_home_distance = None  # from the true take-off point, in the simulator's frame
    if log.has("truth"):
        last_ned = np.asarray(log.topic("truth")["pos_ned_m"], dtype=float)[-1]
        final_home_distance = _finite(float(np.hypot(last_ned[0], last_ned[1])))
    reached_t, reached_seq = metrics.reached_items(
        [e.t_s for e in review.events], [e.text for e in review.events]
    )
    sim_events = [e for e in review.events if e.source == "sim"]
    t0_s = log.t0_us / 1e6  # review times are from the log's first time_us: back to sim time
    return {
        "hard_landings_s": [
            round(e.t_s + t0_s, 3) for e in sim_events if e.text.startswith("HARD LANDING")
        ],
        "mission_time_s": figures["mission_time_s"],
        "attitude_rmse_deg": {
            axis: attitude.get(f"{axis}_deg") for axis in ("roll", "pitch", "yaw")
        },
        "kf_h_rmse_m": position.get("kf_h_rmse_m"),
        "gps_h_rmse_m": position.get("gps_h_rmse_m"),
        "cross_track_max_m": float(cross_track.max()) if cross_track.size else None,
        "cross_track_rmse_m": _finite(metrics.rmse(cross_track)),
        **arrival_figures(review, waypoints),
        "waypoints_reached": sorted({int(s) for s in reached_seq}),
        "failsafes": [f["name"] for f in figures["failsafes"]],
        "failsafe_times_s": [round(f["t_s"] + t0_s, 3) for f in figures["failsafes"]],
        "final_mode": last_mode,
        "landed_disarmed": last_mode is not None
        and last_mode["landed"] is True
        and not last_mode["armed"],
        "final_home_distance_m": final_home_distance,
        "log_complete": log.complete,
        "log_error": log.stopped_at or None,
        "log_t0_us": log.t0_us,
        "log_duration_s": log.duration_s,
    }


def vehicle_summary(
    *,
    config: RunConfig,
    mission: Mission,
    outcome: VehicleOutcome,
    log_path: Path | None,
    report_path: Path,
    total_wall_s: float,
) -> dict:
    """The summary of one vehicle's run (the keys of docs/SITL.md); ``mission`` is the one
    it flew (``outcome.mission_path``)."""
    stack = config.stack
    mission_path = outcome.mission_path or config.mission_path
    waypoints = mission_waypoints(mission)
    summary: dict = {
        "vehicle_id": outcome.vehicle_id,
        "completed": outcome.completed,
        "reason": outcome.reason or None,
        "mission_time_s": None,
        "wall_time_s": round(outcome.flight_wall_s, 3),
        "sim_time_s": round(outcome.flight_sim_s, 3),
        "speedup": (
            outcome.flight_sim_s / outcome.flight_wall_s if outcome.flight_wall_s > 0 else None
        ),
        "total_wall_time_s": round(total_wall_s, 3),
        "attitude_rmse_deg": {"roll": None, "pitch": None, "yaw": None},
        "kf_h_rmse_m": None,
        "gps_h_rmse_m": None,
        "cross_track_max_m": None,
        "cross_track_rmse_m": None,
        "waypoint_seqs": [w.seq for w in waypoints],
        "waypoint_radii_m": [w.radius_m for w in waypoints],
        "waypoint_errors_m": [None] * len(waypoints),
        "waypoint_estimate_distances_m": [None] * len(waypoints),
        "waypoint_within": [None] * len(waypoints),
        "waypoints_reached": [],
        "failsafes": [],
        "failsafe_times_s": [],
        "hard_landings_s": [],
        "final_mode": None,
        "landed_disarmed": None,
        "final_home_distance_m": None,
        "gcs_exit_code": outcome.gcs_exit_code,
        "gcs_error": outcome.gcs_error or None,
        "companion_killed_at_s": outcome.companion_killed_at_s,
        "sim_reported_silence": outcome.sim_reported_silence,
        "compass_offset_gauss": outcome.compass_offset_gauss,
        "sim_behind_real_time_s": outcome.sim_behind_real_time_s,
        "harness": outcome.harness,
        "process_usage": outcome.usage,
        "estimator": stack.estimator,
        "sensor_profile": stack.sensor_profile,
        "gps_profile": stack.gps_profile,
        "imu_hz": stack.imu_hz,
        "clock": (
            f"x{stack.speed:g}"
            if stack.speed is not None
            else "lockstep per sample"
            if stack.lockstep_per_sample
            else "lockstep"
        ),
        "seed": outcome.seed,  # its simulator's: --seed + (vehicle id - 1)
        "wind": stack.wind,
        "faults": list(stack.faults.specs),
        "signing_key": _fingerprint(stack.key_path),
        "mission": str(mission_path),
        "home_east_offset_m": outcome.east_offset_m,
        "log_path": str(log_path) if log_path is not None else None,
        "log_complete": None,
        "log_error": None,
        "log_t0_us": None,
        "log_duration_s": None,
        "report_path": str(report_path),
    }
    if log_path is None:
        summary["log_error"] = "the recorder wrote no file for this vehicle"
        return summary
    try:
        log = read_log(log_path, topics=SUMMARY_TOPICS, partial=True)
        review = review_flight(log, mission=mission, mission_name=mission_path.name)
        summary.update(_log_figures(review, waypoints))
    except (LogError, ValueError) as error:
        summary["log_error"] = str(error)
    if not summary["completed"] and summary["failsafes"]:
        summary["reason"] += f" (failsafes fired: {', '.join(summary['failsafes'])})"
    return summary


def _fingerprint(key_path: Path | None) -> str | None:
    """The signing key's fingerprint (never the key), None for an unsigned run."""
    if key_path is None:
        return None
    from core.signing import read_key_file

    return read_key_file(key_path).fingerprint


def _number(value, digits: int = 2, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}{unit}"


SPEED_HELD_FRACTION = 0.9  # a --speed X run whose flight ran below this x X did not hold X


def _speed_lines(summary: dict) -> list[str]:
    """A --speed X run: how far the simulator fell behind real time, and a warning when the
    flight's speed-up shows that this machine did not hold X."""
    behind_s = summary.get("sim_behind_real_time_s")
    if not summary["clock"].startswith("x") or behind_s is None:
        return []
    lines = [f"  real time {summary['clock']}: the simulator fell at most {behind_s:.2f} s "
             "(wall) behind it, waiting for the companion"]  # fmt: skip
    asked = float(summary["clock"][1:])
    speedup = summary["speedup"]
    if speedup is not None and speedup < SPEED_HELD_FRACTION * asked:
        lines.append(f"  WARNING: real time {summary['clock']} not held on this machine (flight "
                     f"speed-up {speedup:.1f}x): lower --speed, or use lockstep")  # fmt: skip
    return lines


def summary_lines(summary: dict) -> list[str]:
    att = summary["attitude_rmse_deg"]
    errors = ", ".join(
        f"{seq}: {_number(e)}" for seq, e in zip(summary["waypoint_seqs"],
                                                 summary["waypoint_errors_m"], strict=True)
    )  # fmt: skip
    status = "completed" if summary["completed"] else f"NOT completed: {summary['reason']}"
    return [
        f"vehicle {summary['vehicle_id']}: mission {status}",
        f"  estimator {summary['estimator']}, sensors {summary['sensor_profile']}, "
        f"GPS {summary['gps_profile']}, IMU {summary['imu_hz']:g} Hz, {summary['clock']}, "
        f"seed {summary['seed']}, faults: {' '.join(summary['faults']) or 'none'}"
        + (f", signed (key {summary['signing_key']})" if summary.get("signing_key") else ""),
        "  compass hard-iron offset "
        + (
            ", ".join(f"{v:.4f}" for v in summary["compass_offset_gauss"]) + " gauss (calibrated)"
            if summary.get("compass_offset_gauss")
            else "not calibrated"
        ),
        f"  mission time {_number(summary['mission_time_s'], 1, ' s')} (sim), "
        f"flight wall time {_number(summary['wall_time_s'], 1, ' s')}, "
        f"speed-up {_number(summary['speedup'], 1, 'x')}",
        *_speed_lines(summary),
        f"  attitude RMSE roll {_number(att['roll'])}, pitch {_number(att['pitch'])}, "
        f"yaw {_number(att['yaw'])} deg",
        f"  horizontal RMSE: GPS filter {_number(summary['kf_h_rmse_m'])} m, "
        f"raw GPS {_number(summary['gps_h_rmse_m'])} m",
        f"  cross-track max {_number(summary['cross_track_max_m'])} m, "
        f"RMSE {_number(summary['cross_track_rmse_m'])} m",
        f"  waypoint arrival errors (m): {errors or 'none'}",
        f"  failsafes: {', '.join(summary['failsafes']) or 'none'}; "
        f"landed and disarmed: {'yes' if summary['landed_disarmed'] else 'no'}"
        + (
            f"; hard landings: {len(summary['hard_landings_s'])}"
            if summary["hard_landings_s"]
            else ""
        ),
        *_recorder_gap_lines(summary),
        f"  log {summary['log_path']}"
        + ("" if summary["log_complete"] in (True, None) else " (cut short)"),
        f"  report {summary['report_path']}",
    ]


def _recorder_gap_lines(summary: dict) -> list[str]:
    """The time the flight went unrecorded, and the files it is in (issue 17)."""
    harness = summary.get("harness") or {}
    lines = []
    for gap in harness.get("recorder_gaps", []):
        end = "the end" if gap["to_sim_s"] is None else f"t={gap['to_sim_s']:.2f} s"
        lines.append(f"  recorder gap: {gap['recorder']} exited ({gap['exit_code']}) at "
                     f"t={gap['from_sim_s']:.2f} s, {gap['restarted_as']} recording from "
                     f"{end}")  # fmt: skip
    if lines and harness.get("log_parts"):
        lines.append(f"  log parts: {', '.join(harness['log_parts'])}")
    return lines


def report_markdown(summaries: list[dict], *, processes: list[str]) -> str:
    """A Markdown report: the summary of each vehicle and its waypoint table."""
    lines = ["# SITL run", ""]
    for summary in summaries:
        lines += ["```", *summary_lines(summary), "```", ""]
        lines += [
            "| waypoint | radius (m) | true arrival error (m) | estimate's distance (m) "
            "| within (the autopilot's test) |",
            "|---|---|---|---|---|",
        ]
        for seq, radius, error, distance, within in zip(
            summary["waypoint_seqs"],
            summary["waypoint_radii_m"],
            summary["waypoint_errors_m"],
            summary["waypoint_estimate_distances_m"],
            summary["waypoint_within"],
            strict=True,
        ):
            ok = "-" if within is None else ("yes" if within else "no")
            lines.append(f"| {seq} | {radius:g} | {_number(error)} | {_number(distance)} | {ok} |")
        lines += [
            "",
            "The true arrival error is the true position against the waypoint in the world "
            "when the autopilot said it was reached; the autopilot tests its own estimate "
            "against the radius (logs.review.WaypointArrival).",
        ]
        lines.append("")
    lines += ["Process output: " + ", ".join(f"`{name}`" for name in processes), ""]
    lines += ["```json", json.dumps(summaries, indent=2, default=str), "```", ""]
    return "\n".join(lines)
