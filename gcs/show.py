"""`quad-gcs mission show`: a mission summary as a table or as JSON."""

from __future__ import annotations

import dataclasses
import json
import math

from core.mission.model import (
    DO_CHANGE_SPEED,
    DO_JUMP,
    DO_SET_CAM_TRIGG_DIST,
    NAV_LOITER_TIME,
    NAV_WAYPOINT,
    Mission,
    MissionItem,
)
from core.mission.summary import MissionSummary


def _json_safe(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _json_safe(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def item_text(item: MissionItem) -> str | None:
    """What an item does beyond flying to its position (None: nothing more)."""
    if item.command == DO_JUMP:
        repeat = "for ever" if item.param2 == -1 else f"{item.param2:g} times"
        return f"jump to item {item.param1:g}, {repeat}"
    if item.command == DO_SET_CAM_TRIGG_DIST:
        if item.param1 == 0:
            return "stop triggering the camera"
        return f"trigger the camera every {item.param1:g} m"
    if item.command == DO_CHANGE_SPEED:
        return "planned speed" if item.param2 == -2 else f"speed {item.param2:g} m/s"
    if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME) and item.param1 > 0:
        return f"{'hold' if item.command == NAV_WAYPOINT else 'loiter'} {item.param1:g} s"
    if not item.has_position and item.command_name.startswith(("DO_", "IMAGE_")):
        return f"params {item.param1:g}, {item.param2:g}, {item.param3:g}, {item.param4:g}"
    return None


def _items_noted(mission: Mission) -> list[dict]:
    return [
        {"seq": i.seq, "command": i.command_name, "does": text}
        for i in mission.items
        if (text := item_text(i)) is not None
    ]


def _fence_json(mission: Mission) -> list[dict]:
    return [
        {"kind": z.kind, "inclusion": z.inclusion, "vertices": [list(v) for v in z.vertices],
         "center": list(z.center) if z.center else None, "radius_m": z.radius_m}
        for z in mission.fence
    ]  # fmt: skip


def summary_json(mission: Mission, summary: MissionSummary, *, fmt: str) -> str:
    document = {
        "file": mission.path,
        "format": fmt,
        "items": len(mission.items),
        **dataclasses.asdict(summary),
        "item_notes": _items_noted(mission),
        "fence": _fence_json(mission),
        "rally": [dataclasses.asdict(p) for p in mission.rally],
    }
    return json.dumps(_json_safe(document), indent=2)


def _fence_lines(mission: Mission) -> list[str]:
    lines = []
    if mission.fence:
        lines += ["", f"geofence: {len(mission.fence)} zones (uploaded with the mission)"]
    for zone in mission.fence:
        keep = "inclusion (stay inside)" if zone.inclusion else "exclusion (stay out)"
        if zone.kind == "circle":
            lines.append(
                f"  circle {keep}: centre {zone.center[0]:.7f}, {zone.center[1]:.7f}, "
                f"radius {zone.radius_m:g} m"
            )
        else:
            lines.append(f"  polygon {keep}: {len(zone.vertices)} vertices")
    if mission.rally:
        lines += ["", f"rally points: {len(mission.rally)}"]
    for point in mission.rally:
        lines.append(f"  {point.lat_deg:.7f}, {point.lon_deg:.7f}, {point.alt_m:g} m above home")
    return lines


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
    notes = _items_noted(mission)
    if notes:
        lines += ["", f"{'seq':>4}  {'command':<22} does"]
        lines += [f"{n['seq']:>4}  {n['command']:<22} {n['does']}" for n in notes]
    lines += _fence_lines(mission)
    lines += [
        "",
        f"total {summary.total_distance_m:.1f} m, {duration_text(summary.total_duration_s)} "
        f"at {summary.speed_m_s:g} m/s (and the mission's DO_CHANGE_SPEED items)",
    ]
    return "\n".join(lines)
