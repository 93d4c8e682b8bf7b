"""The checks a mission must pass before anything is sent to a vehicle.

Syntax, unknown commands and frames, latitudes beyond 90 degrees, longitudes beyond 180,
NaN and infinities are refused while the file is read (`core.mission.formats`, `MissionItem`).
`check_mission` adds the limits: how many items, the altitude band [0, ceiling] above
home, and the longest leg (horizontal geodesic, home to the first item included, and
back to home for NAV_RETURN_TO_LAUNCH). Every refusal is a `MissionFileError` naming the
file, the line and the field.
"""

from __future__ import annotations

from core.errors import MissionFileError
from core.mission.limits import MissionLimits
from core.mission.model import ABSOLUTE_ALT_FRAMES, Home, Mission
from core.mission.summary import alt_above_home_m, reference_of, summarize


def check_mission(
    mission: Mission, limits: MissionLimits | None = None, *, home: Home | None = None
) -> None:
    """Raise MissionFileError for the first limit the mission breaks; `home` overrides."""
    limits = limits if limits is not None else MissionLimits()
    path = mission.path
    if len(mission.items) > limits.max_items:
        seq = limits.max_items + 1
        raise MissionFileError(
            f"{len(mission.items)} items, more than the limit of {limits.max_items}",
            path=path,
            line=mission.line_of(seq),
            field="items",
        )
    if not mission.items:
        return
    effective_home = home if home is not None else mission.home
    reference = reference_of(mission, effective_home)
    for item in mission.items:
        if not item.has_position:
            continue
        if item.frame in ABSOLUTE_ALT_FRAMES and effective_home is None:
            raise MissionFileError(
                f"item {item.seq} gives its altitude above sea level (frame {item.frame}) but "
                "the mission has no home to measure the ceiling from; give a home or use "
                "frame 3 (relative to home)",
                path=path,
                line=mission.line_of(item.seq),
                field="frame",
            )
        alt_m = alt_above_home_m(item, reference)
        if alt_m < 0 or alt_m > limits.ceiling_m:
            frame_note = (
                f" ({item.alt_m!r} m above sea level, home at {reference.alt_msl_m!r} m)"
                if item.frame in ABSOLUTE_ALT_FRAMES
                else ""
            )
            raise MissionFileError(
                f"item {item.seq} altitude {alt_m!r} m above home{frame_note} is outside "
                f"[0, {limits.ceiling_m!r}] m",
                path=path,
                line=mission.line_of(item.seq),
                field="alt_m",
            )
    for leg in summarize(mission, speed_m_s=1.0, home=effective_home).legs:
        if leg.distance_m > limits.max_leg_m:
            raise MissionFileError(
                f"the leg from {_name(leg.from_seq)} to item {leg.to_seq} is "
                f"{leg.distance_m:.1f} m long, more than the limit of {limits.max_leg_m!r} m",
                path=path,
                line=mission.line_of(leg.to_seq),
                field="lat_deg,lon_deg",
            )


def _name(seq: int) -> str:
    return "home" if seq == 0 else f"item {seq}"
