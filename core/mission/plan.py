"""Missions on the vehicle: validation of uploaded items and the plan in NED metres.

Items are kept as received (MAVLink seq 0..n-1), so a download returns exactly what was
uploaded. Each item is checked with the ground station's own item model
(`core.mission.model.MissionItem`: commands, frames, NaN, latitude and longitude ranges),
then against the vehicle's limits (count, altitude ceiling, geofence radius about home).

Item 0 (documented in the README): by ArduPilot convention a QGC WPL file's seq 0, which
MAVProxy uploads, is home. The companion treats item 0 as home, and does not fly it, when
it is a NAV_WAYPOINT in an absolute-altitude frame (GLOBAL or GLOBAL_INT), which is how
those files write home; anything else at seq 0 (MAVSDK sends its first waypoint there, in
GLOBAL_RELATIVE_ALT_INT) is flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from core.errors import MissionFileError
from core.geodesy import distance_bearing, geodetic2ned
from core.mission.limits import MissionLimits
from core.mission.model import (
    ABSOLUTE_ALT_FRAMES,
    CAMERA_COMMANDS,
    DO_CHANGE_SPEED,
    DO_DIGICAM_CONTROL,
    DO_JUMP,
    DO_SET_CAM_TRIGG_DIST,
    IMAGE_START_CAPTURE,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    MissionItem,
)

__all__ = ["MissionItem", "MissionLimits", "PlanStep", "build_plan", "check_items", "home_item"]

_FIELD_RESULT = {
    "lat_deg": mavlink.MAV_MISSION_INVALID_PARAM5_X,
    "lon_deg": mavlink.MAV_MISSION_INVALID_PARAM6_Y,
    "alt_m": mavlink.MAV_MISSION_INVALID_PARAM7,
    "frame": mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
    "command": mavlink.MAV_MISSION_UNSUPPORTED,
    "seq": mavlink.MAV_MISSION_INVALID_SEQUENCE,
    "param1": mavlink.MAV_MISSION_INVALID_PARAM1,
    "param2": mavlink.MAV_MISSION_INVALID_PARAM2,
    "param3": mavlink.MAV_MISSION_INVALID_PARAM3,
    "param4": mavlink.MAV_MISSION_INVALID_PARAM4,
}


def home_item(items: list[MissionItem]) -> MissionItem | None:
    """Item 0 if it is home by the rule in the module docstring."""
    if items and items[0].command == NAV_WAYPOINT and items[0].frame in ABSOLUTE_ALT_FRAMES:
        return items[0]
    return None


# The commands `build_plan` turns into steps: the NAV items and DO_CHANGE_SPEED are
# flown, DO_JUMP is executed with its repeat count, camera items (QGC surveys write them)
# are accepted and logged: this vehicle carries no camera. A command of the item model
# that is not here is refused at upload rather than skipped without a word.
FLOWN_COMMANDS = frozenset(
    {NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED,
     DO_JUMP} | CAMERA_COMMANDS
)  # fmt: skip
NAV_COMMANDS = frozenset({NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND,
                          NAV_RETURN_TO_LAUNCH})  # fmt: skip


def make_item(**fields) -> tuple[MissionItem | None, int, str]:
    """Build one item from wire fields: (item, MAV_MISSION_RESULT, reason)."""
    try:
        item = MissionItem(**fields)
        if item.command not in FLOWN_COMMANDS:
            return (
                None,
                mavlink.MAV_MISSION_UNSUPPORTED,
                f"item {item.seq}: {item.command_name} ({item.command}) is not executed by "
                "this vehicle",
            )
        return item, mavlink.MAV_MISSION_ACCEPTED, ""
    except MissionFileError as exc:
        return None, _FIELD_RESULT.get(exc.field or "", mavlink.MAV_MISSION_ERROR), str(exc)
    except (TypeError, ValueError) as exc:
        return None, mavlink.MAV_MISSION_ERROR, str(exc)


def check_items(
    items: list[MissionItem],
    limits: MissionLimits,
    home: tuple[float, float, float] | None,
) -> tuple[int, str]:
    """(MAV_MISSION_RESULT, reason) for a whole mission against the vehicle's limits.

    Every item with an altitude is held against the floor and the ceiling with its real
    height above home, also one at lat/lon 0 (flown where the vehicle is, at that
    altitude); the horizontal checks need a position. A NAV_LAND's altitude is not flown
    (it descends to the ground) and meets no floor. Item 0 taken as home must be this
    vehicle's home: within the geofence radius of it."""
    if len(items) > limits.max_items:
        return mavlink.MAV_MISSION_NO_SPACE, f"{len(items)} items, the limit is {limits.max_items}"
    if [it.seq for it in items] != list(range(len(items))):
        return mavlink.MAV_MISSION_INVALID_SEQUENCE, "items are not numbered 0..n-1 in order"
    skip = home_item(items)
    jump = _check_jumps(items, skip)
    if jump:
        return mavlink.MAV_MISSION_INVALID_PARAM1, jump
    if skip is not None and home is not None:
        dist, _ = distance_bearing(home[0], home[1], skip.lat_deg, skip.lon_deg)
        if dist > limits.fence_radius_m:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X, (
                f"item 0 (home) is {dist:.0f} m from the vehicle's home, beyond the "
                f"geofence radius of {limits.fence_radius_m:.0f} m"
            )
    for it in items:
        if it is skip or not it.has_position:
            continue
        if not it.relative_alt and home is None:
            continue  # an absolute altitude needs home; checked when home is known
        rel_alt = it.alt_m if it.relative_alt else it.alt_m - home[2]
        if rel_alt > limits.ceiling_m:
            return mavlink.MAV_MISSION_INVALID_PARAM7, (
                f"item {it.seq}: altitude {rel_alt:.1f} m above home is over the "
                f"ceiling of {limits.ceiling_m:.0f} m"
            )
        if it.command != NAV_LAND and rel_alt < limits.floor_m:
            return mavlink.MAV_MISSION_INVALID_PARAM7, (
                f"item {it.seq}: altitude {rel_alt:.1f} m above home is under the "
                f"floor of {limits.floor_m:.0f} m"
            )
        if home is not None and not it.at_current_position:
            dist, _ = distance_bearing(home[0], home[1], it.lat_deg, it.lon_deg)
            if dist > limits.fence_radius_m:
                return mavlink.MAV_MISSION_INVALID_PARAM5_X, (
                    f"item {it.seq}: {dist:.0f} m from home is beyond the geofence radius "
                    f"of {limits.fence_radius_m:.0f} m"
                )
    return mavlink.MAV_MISSION_ACCEPTED, ""


def _check_jumps(items: list[MissionItem], skip: MissionItem | None) -> str:
    """Why a DO_JUMP cannot be executed ("" when all can): its target must be another
    item of the mission, not home, and a jump back must pass a NAV item on its way (a
    loop of DO items alone would never end)."""
    for it in items:
        if it.command != DO_JUMP:
            continue
        target = int(it.param1)
        if not 0 <= target < len(items) or target == it.seq or items[target] is skip:
            return (f"item {it.seq}: DO_JUMP to item {target}, which is not another item of "
                    f"the mission (1..{len(items) - 1})")  # fmt: skip
        if target < it.seq and not any(
            items[k].command in NAV_COMMANDS for k in range(target, it.seq)
        ):
            return f"item {it.seq}: DO_JUMP back to item {target} passes no NAV item"
    return ""


def camera_text(it: MissionItem) -> str:
    """What a camera item asks for, in words (it is logged, not executed)."""
    if it.command == DO_SET_CAM_TRIGG_DIST:
        return f"trigger every {it.param1:g} m" if it.param1 > 0 else "distance trigger off"
    if it.command == DO_DIGICAM_CONTROL:
        return "take a picture"
    if it.command == IMAGE_START_CAPTURE:
        count = "" if math.isnan(it.param3) or it.param3 <= 0 else f", {it.param3:g} images"
        every = "" if math.isnan(it.param2) or it.param2 <= 0 else f" every {it.param2:g} s"
        return f"start capture{every}{count}"
    return "stop capture"


@dataclass(frozen=True, kw_only=True)
class PlanStep:
    """One thing to do, in NED metres about home. `seq` is the mission item's."""

    seq: int
    kind: str  # "takeoff", "waypoint", "loiter", "land", "rtl", "speed", "jump", "camera"
    target_ned_m: tuple[float, float, float] | None = None  # None: where the vehicle is
    hold_s: float = 0.0
    radius_m: float = 1.0
    speed_mps: float | None = None
    yaw_deg: float | None = None  # None: keep the yaw behaviour
    jump_seq: int = -1  # a jump's target item
    repeat: int = 0  # a jump's repeat count, -1 for ever (ArduPilot's)
    note: str = ""  # a camera item, in words


def _target(
    it: MissionItem, home: tuple[float, float, float], here_ned_m: tuple[float, float, float]
) -> tuple[float, float, float]:
    alt_msl = it.alt_m + home[2] if it.relative_alt else it.alt_m
    if it.at_current_position:
        return (here_ned_m[0], here_ned_m[1], home[2] - alt_msl)
    n, e, d = geodetic2ned(it.lat_deg, it.lon_deg, alt_msl, *home)
    return (float(n), float(e), float(d))


def build_plan(
    items: list[MissionItem],
    home: tuple[float, float, float],
    here_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    *,
    default_radius_m: float = 1.0,
) -> list[PlanStep]:
    """The mission as NED steps. Lat/lon become NED through the geodesy about home."""
    steps: list[PlanStep] = []
    skip = home_item(items)
    for it in items:
        if it is skip:
            continue
        yaw = None if math.isnan(it.param4) else it.param4
        if it.command == NAV_TAKEOFF:
            steps.append(PlanStep(seq=it.seq, kind="takeoff",
                                  target_ned_m=_target(it, home, here_ned_m)))  # fmt: skip
        elif it.command == NAV_WAYPOINT:
            radius = it.param2 if it.param2 > 0 else default_radius_m
            steps.append(PlanStep(seq=it.seq, kind="waypoint", target_ned_m=_target(
                it, home, here_ned_m), hold_s=it.param1, radius_m=radius, yaw_deg=yaw))  # fmt: skip
        elif it.command == NAV_LOITER_TIME:
            steps.append(PlanStep(seq=it.seq, kind="loiter", target_ned_m=_target(
                it, home, here_ned_m), hold_s=it.param1, radius_m=default_radius_m))  # fmt: skip
        elif it.command == NAV_LAND:
            target = None if it.at_current_position else _target(it, home, here_ned_m)
            steps.append(PlanStep(seq=it.seq, kind="land", target_ned_m=target))
        elif it.command == NAV_RETURN_TO_LAUNCH:
            steps.append(PlanStep(seq=it.seq, kind="rtl"))
        elif it.command == DO_CHANGE_SPEED:
            speed = it.param2 if it.param2 > 0 else None
            steps.append(PlanStep(seq=it.seq, kind="speed", speed_mps=speed))
        elif it.command == DO_JUMP:
            steps.append(PlanStep(seq=it.seq, kind="jump", jump_seq=int(it.param1),
                                  repeat=int(it.param2)))  # fmt: skip
        elif it.command in CAMERA_COMMANDS:
            steps.append(PlanStep(seq=it.seq, kind="camera",
                                  note=f"{it.command_name}: {camera_text(it)}"))  # fmt: skip
    return steps
