"""`quad-gcs mission show`: a mission summary as a table or as JSON."""

from __future__ import annotations

import dataclasses
import json
import math

from core.mission.model import Mission
from core.mission.summary import MissionSummary


def _json_safe(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _json_safe(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def summary_json(mission: Mission, summary: MissionSummary, *, fmt: str) -> str:
    document = {
        "file": mission.path,
        "format": fmt,
        "items": len(mission.items),
        **dataclasses.asdict(summary),
    }
    return json.dumps(_json_safe(document), indent=2)


def _r(value: float) -> float:
    """Rounded to 0.1 without a minus sign on zero."""
    return round(value, 1) + 0.0


def duration_text(seconds: float) -> str:
    seconds = round(seconds)
    minutes, seconds = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    if hours:
        return f"{hours} h {minutes:02d} min {seconds:02d} s"
    if minutes:
        return f"{minutes} min {seconds:02d} s"
    return f"{seconds} s"


def _utm_text(row) -> str:
    if row.utm_zone is None:
        return f"{'-':>8} {'-':>10} {'-':>11}"
    zone = f"{row.utm_zone} {'north' if row.utm_northern else 'south'}"
    return f"{zone:>8} {row.utm_easting_m:>10.1f} {row.utm_northing_m:>11.1f}"


def summary_text(mission: Mission, summary: MissionSummary, *, fmt: str) -> str:
    ref = summary.reference
    lines = [
        f"{mission.path}: {fmt}, {len(mission.items)} items; offsets from the {ref.source} at "
        f"{ref.lat_deg:.7f}, {ref.lon_deg:.7f}, {ref.alt_msl_m:.1f} m above sea level",
        "",
        f"{'seq':>4}  {'command':<20} {'lat_deg':>12} {'lon_deg':>12} {'alt_m':>8} "
        f"{'above_home_m':>12} {'north_m':>9} {'east_m':>9} {'down_m':>8}  "
        f"{'utm_zone':>8} {'easting_m':>10} {'northing_m':>11}",
    ]
    for row in summary.waypoints:
        lines.append(
            f"{row.seq:>4}  {row.command:<20} {row.lat_deg:>12.7f} {row.lon_deg:>12.7f} "
            f"{_r(row.alt_m):>8.1f} {_r(row.alt_above_home_m):>12.1f} {_r(row.north_m):>9.1f} "
            f"{_r(row.east_m):>9.1f} {_r(row.down_m):>8.1f}  {_utm_text(row)}"
        )
    lines += [
        "",
        f"{'leg':>9}  {'distance_m':>10} {'bearing_deg':>11} {'climb_m':>8} {'speed_m_s':>9} "
        f"{'time_s':>7}",
    ]
    for leg in summary.legs:
        name = f"{leg.from_seq}->{leg.to_seq}"
        lines.append(
            f"{name:>9}  {_r(leg.distance_m):>10.1f} {_r(leg.bearing_deg):>11.1f} "
            f"{_r(leg.climb_m):>8.1f} {leg.speed_m_s:>9.1f} {_r(leg.duration_s):>7.1f}"
        )
    lines += [
        "",
        f"total {summary.total_distance_m:.1f} m, {duration_text(summary.total_duration_s)} "
        f"at {summary.speed_m_s:g} m/s (and the mission's DO_CHANGE_SPEED items)",
    ]
    return "\n".join(lines)
