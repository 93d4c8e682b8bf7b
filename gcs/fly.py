"""`quad-gcs fly FILE`: upload, arm, take off, start, follow the mission to the ground.

The story: refuse a mission that does not end with NAV_LAND or NAV_RETURN_TO_LAUNCH
(it would never land) and a vehicle that is already armed; upload; arm; take off
(GUIDED + NAV_TAKEOFF) to the mission's first take-off altitude and wait until 90 % of
it is reached; start (AUTO + MISSION_START); then print a progress line once a second
(item n/m, distance to go, ETA) and one line per STATUSTEXT or MISSION_ITEM_REACHED.
Success: the mission is complete (MISSION_CURRENT state COMPLETE or the last item
reached) and the vehicle is on the ground (EXTENDED_SYS_STATE) and disarmed.

When the autopilot itself leaves AUTO (a failsafe: LOITER or BRAKE to hold through a GPS
loss, RTL, LAND), fly keeps following, as QGroundControl and MAVProxy do: it says so,
says when the mission resumes (AUTO again), and ends when the mission does or when the
vehicle is down. Failure: VehicleRefused when the vehicle disarms or lands before the
mission ended (naming the mode it came down in), or is switched to a mode no failsafe
chooses (GUIDED, STABILIZE: another ground station took it); LinkTimeout when the
heartbeat stops or the mission outlasts `max_time_s`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkTimeout, MissionFileError, VehicleRefused
from core.geodesy import distance_bearing
from core.mavlink import global_position
from core.mission.model import NAV_LAND, NAV_RETURN_TO_LAUNCH, NAV_TAKEOFF, Mission
from core.mission.summary import MissionSummary, alt_above_home_m, reference_of, summarize
from gcs.link import Link
from gcs.mission_transfer import sends_home_item, upload_mission
from gcs.show import duration_text

LANDED_ON_GROUND = mavlink2.MAV_LANDED_STATE_ON_GROUND
MISSION_STATE_COMPLETE = mavlink2.MISSION_STATE_COMPLETE
TAKEOFF_FRACTION = 0.9
# Modes an autopilot switches to by itself in a failsafe (ArduCopter: GPS loss, GCS loss,
# battery, geofence): the mission may resume, or the vehicle returns or lands.
FAILSAFE_MODES = ("LOITER", "BRAKE", "RTL", "LAND")


@dataclass(frozen=True, kw_only=True)
class FlyResult:
    items: int
    duration_s: float


def takeoff_altitude_m(mission: Mission) -> float:
    """The first NAV_TAKEOFF's altitude above home, else the first positional item's."""
    reference = reference_of(mission)
    candidates = [i for i in mission.items if i.command == NAV_TAKEOFF] or [
        i for i in mission.items if i.has_position
    ]
    if not candidates:
        raise ValueError("the mission has no item with an altitude to take off to")
    alt_m = alt_above_home_m(candidates[0], reference)
    if alt_m <= 0:
        raise ValueError(f"take-off altitude {alt_m!r} m (item {candidates[0].seq}) is not above 0")
    return alt_m


def check_flyable(mission: Mission) -> None:
    flown = [i for i in mission.items if i.has_position or i.command == NAV_RETURN_TO_LAUNCH]
    if not flown or flown[-1].command not in (NAV_LAND, NAV_RETURN_TO_LAUNCH):
        raise ValueError(
            "fly needs a mission whose last navigation item is NAV_LAND (21) or "
            "NAV_RETURN_TO_LAUNCH (20), or it would never land"
        )


class _Progress:
    """What the vehicle told us about the mission so far."""

    def __init__(
        self, link: Link, mission: Mission, summary: MissionSummary, out: Callable[[str], None]
    ) -> None:
        self.link = link
        self.mission = mission
        self.summary = summary
        self.out = out
        self.offset = 0 if sends_home_item(link) else 1  # model seq = wire seq + offset
        self.total = len(mission.items)
        self.current_seq = 1
        self.complete = False
        self.last_reached = 0

    def on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            self.out(f"vehicle: {msg.text}")
        elif kind == "MISSION_ITEM_REACHED":
            seq = msg.seq + self.offset
            if seq != self.last_reached and 1 <= seq <= self.total:
                self.last_reached = seq
                self.current_seq = max(self.current_seq, min(seq + 1, self.total))
                self.out(
                    f"reached item {seq}/{self.total} {self.mission.items[seq - 1].command_name}"
                )
                if seq == self.total:
                    self.complete = True
        elif kind == "MISSION_CURRENT":
            seq = msg.seq + self.offset
            if 1 <= seq <= self.total:
                self.current_seq = seq
            if getattr(msg, "mission_state", 0) == MISSION_STATE_COMPLETE:
                self.complete = True

    def at_last_nav_item(self) -> bool:
        """True when no item after the current one flies anywhere (only DO items remain)."""
        return not any(
            item.has_position or item.command == NAV_RETURN_TO_LAUNCH
            for item in self.mission.items[self.current_seq :]
        )

    def line(self) -> str:
        item = self.mission.items[self.current_seq - 1]
        text = f"item {self.current_seq}/{self.total} {item.command_name}"
        position_msg = self.link.latest.get("GLOBAL_POSITION_INT")
        if position_msg is None:
            return text
        position = global_position(position_msg)
        rows = {row.seq: row for row in self.summary.waypoints}
        row = rows.get(self.current_seq)
        if row is None:  # a DO item: the next row that has a position
            later = [r for r in self.summary.waypoints if r.seq > self.current_seq]
            row = later[0] if later else None
        to_go_m = 0.0
        eta_s = 0.0
        hud = self.link.latest.get("VFR_HUD")
        measured_m_s = float(hud.groundspeed) if hud is not None else position.ground_speed_m_s
        speed_m_s = measured_m_s if measured_m_s > 0.5 else self.summary.speed_m_s
        if row is not None:
            to_go_m, _ = distance_bearing(
                position.lat_deg, position.lon_deg, row.lat_deg, row.lon_deg
            )
            eta_s = to_go_m / speed_m_s
            later_legs = [leg for leg in self.summary.legs if leg.from_seq >= row.seq]
            to_go_m += math.fsum(leg.distance_m for leg in later_legs)
            eta_s += math.fsum(leg.duration_s for leg in later_legs)
        return (
            f"{text}, {to_go_m:.0f} m to go, ETA {duration_text(eta_s)}, "
            f"alt {position.relative_alt_m:.1f} m, {position.ground_speed_m_s:.1f} m/s"
        )


def fly(
    link: Link,
    mission: Mission,
    *,
    speed_m_s: float = 5.0,
    takeoff_alt_m: float | None = None,
    max_time_s: float | None = None,
    max_leg_m: float = 5000.0,
    out: Callable[[str], None] = print,
    status: Callable[[str], None] | None = None,
    progress_interval_s: float = 1.0,
) -> FlyResult:
    """Fly `mission`; events go to `out`, the once-a-second progress line to `status`
    (default `out`; quad-gcs redraws it in place on a terminal)."""
    status = status if status is not None else out
    check_flyable(mission)
    alt_m = takeoff_alt_m if takeoff_alt_m is not None else takeoff_altitude_m(mission)
    summary = summarize(mission, speed_m_s=speed_m_s)
    if max_time_s is None:
        max_time_s = 3.0 * (summary.total_duration_s + alt_m / 1.0) + 120.0
    started_s = time.monotonic()
    link.wait_vehicle()
    link.wait_for({"HEARTBEAT"}, link.timeout_s)
    if link.armed:
        raise VehicleRefused("the vehicle is already armed; fly starts on the ground, disarmed")
    _check_first_leg(link, summary, max_leg_m)

    count = upload_mission(link, mission)
    out(f"uploaded {len(mission.items)} items ({count} on the wire)")
    link.arm()
    _confirm(link, lambda: link.armed is True, "armed")
    out("armed")
    link.takeoff(alt_m)
    out(f"taking off to {alt_m:.1f} m")
    _wait_takeoff(link, alt_m, out=out)
    progress = _Progress(link, mission, summary, out)
    link.listeners.append(progress.on_message)
    try:
        link.start_mission()
        _confirm(link, lambda: link.mode == "AUTO", "in AUTO")
        out("mission started")
        deadline_s = started_s + max_time_s
        next_line_s = time.monotonic()
        away_in: str | None = None  # the mode the autopilot left AUTO for, if it has
        while True:
            now_s = time.monotonic()
            if now_s > deadline_s:
                raise LinkTimeout(
                    f"the mission did not end within {max_time_s:.0f} s "
                    f"(at item {progress.current_seq}/{progress.total})"
                )
            link.receive(min(deadline_s, now_s + 0.2))
            age_s = link.heartbeat_age_s()
            if age_s is not None and age_s > link.timeout_s:
                raise LinkTimeout(f"lost the vehicle: no heartbeat for {age_s:.1f} s")
            landed = _landed(link)
            finished = progress.complete or progress.at_last_nav_item()
            if finished and landed and link.armed is False:
                out(
                    f"mission complete, landed and disarmed after "
                    f"{duration_text(time.monotonic() - started_s)}"
                )
                return FlyResult(items=len(mission.items), duration_s=time.monotonic() - started_s)
            if not progress.complete:
                at = f"at item {progress.current_seq}/{progress.total}"
                if link.armed is False:
                    # LAND and RTL end on the ground; EXTENDED_SYS_STATE may come later
                    if away_in in ("LAND", "RTL") or (away_in is not None and landed):
                        raise VehicleRefused(
                            f"the vehicle landed in {away_in} and disarmed {at}, before the "
                            "mission ended"
                        )
                    raise VehicleRefused(f"the vehicle disarmed {at} before the mission ended")
                mode = link.mode
                if mode not in (None, "AUTO", *FAILSAFE_MODES):
                    raise VehicleRefused(f"the vehicle left AUTO for {mode} {at}")
                if mode in FAILSAFE_MODES and mode != away_in:
                    change = "left AUTO for" if away_in is None else f"went from {away_in} to"
                    out(f"the vehicle {change} {mode} {at}; following it until the "
                        "mission resumes or the vehicle is down")  # fmt: skip
                    away_in = mode
                elif mode == "AUTO" and away_in is not None:
                    out(f"mission resumed in AUTO {at}")
                    away_in = None
            if time.monotonic() >= next_line_s:
                status(progress.line())
                next_line_s = time.monotonic() + progress_interval_s
    finally:
        link.listeners.remove(progress.on_message)


def _check_first_leg(link: Link, summary: MissionSummary, max_leg_m: float) -> None:
    """The real first leg starts where the vehicle is: refuse a mission far from it."""
    msg = link.wait_for({"GLOBAL_POSITION_INT"}, link.timeout_s)
    if msg is None:
        raise LinkTimeout(f"no GLOBAL_POSITION_INT from the vehicle within {link.timeout_s:g} s")
    position = global_position(msg)
    first = next((row for row in summary.waypoints if row.lat_deg or row.lon_deg), None)
    if first is None:
        return
    try:
        distance_m, _ = distance_bearing(
            position.lat_deg, position.lon_deg, first.lat_deg, first.lon_deg
        )
    except ValueError:
        distance_m = math.inf  # nearly antipodal
    if distance_m > max_leg_m:
        raise MissionFileError(
            f"item {first.seq} is {distance_m:.0f} m from the vehicle at {position.lat_deg:.7f}, "
            f"{position.lon_deg:.7f}, more than the leg limit of {max_leg_m:g} m",
            field="lat_deg,lon_deg",
        )


def _confirm(link: Link, condition: Callable[[], bool], what: str) -> None:
    """Wait for a HEARTBEAT that shows `condition` (the ACK came first)."""
    if link.wait_for({"HEARTBEAT"}, link.timeout_s, lambda _: condition()) is None:
        raise VehicleRefused(
            f"the vehicle acknowledged but its heartbeat does not show it {what} "
            f"within {link.timeout_s:g} s"
        )


def _landed(link: Link) -> bool:
    extended = link.latest.get("EXTENDED_SYS_STATE")
    if extended is not None:
        return extended.landed_state == LANDED_ON_GROUND
    position = link.latest.get("GLOBAL_POSITION_INT")
    return position is not None and abs(global_position(position).relative_alt_m) < 0.5


def _wait_takeoff(link: Link, alt_m: float, *, out: Callable[[str], None]) -> None:
    """Wait until the vehicle is at 90 % of the take-off altitude (bounded)."""
    timeout_s = alt_m / 0.5 + 30.0  # a slow 0.5 m/s climb, and some margin
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        msg = link.wait_for({"GLOBAL_POSITION_INT"}, deadline_s - time.monotonic())
        if msg is None:
            break
        if link.armed is False:
            raise VehicleRefused("the vehicle disarmed during take-off")
        if global_position(msg).relative_alt_m >= TAKEOFF_FRACTION * alt_m:
            out(f"reached {global_position(msg).relative_alt_m:.1f} m")
            return
    raise LinkTimeout(
        f"take-off did not reach {TAKEOFF_FRACTION * alt_m:.1f} m in {timeout_s:.0f} s"
    )
