"""The autopilot: modes, commands, mission execution and failsafes.

A small explicit state machine. Modes (ArduCopter number in the heartbeat):

| mode     | custom | does                                                              |
|----------|--------|-------------------------------------------------------------------|
| standby  | 0      | on the ground; motors stopped (disarmed) or idling (armed)        |
| takeoff  | 4      | climbs straight up to the take-off altitude, then guided hold     |
| guided   | 4      | flies to a go-to point (reposition) and holds there               |
| mission  | 3      | flies the mission items; holds at the last one if it does not land |
| hold     | 5 / 17 | holds the position where hold began                               |
| return   | 6      | climbs to the return altitude, flies home, lands                  |
| land     | 9      | descends where it is, lands, disarms                              |

Every transition is an event (STATUSTEXT, Zenoh). The autopilot runs at the control
rate on the companion's clock (sensor time stamps); only the ground-station
heartbeat-loss failsafe counts wall time, because the ground station lives in wall time.

Failsafes (parameters, see `PARAMS`): ground-station heartbeat lost for FS_GCS_TIMEOUT s
-> FS_GCS_ACTION (1 return, 2 hold, 3 land, 0 continue), it stays in that mode when the
link comes back; GPS lost -> hold on dead reckoning, resuming the mission when the fix
returns, land when the position is no longer valid; estimator diverged -> land; geofence
(GF_RADIUS_M about home, GF_ALT_MAX_M above home) -> return; battery below BATT_LOW_PCT ->
return, below BATT_CRIT_PCT -> land.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from companion.battery import Battery
from companion.interfaces import CUSTOM_MODES, CommandResult, Event, VehicleStatus
from companion.params import ParamSpec
from core.mission.limits import DEFAULT_LIMITS
from core.mission.plan import (
    MissionItem,
    MissionLimits,
    PlanStep,
    build_plan,
    check_items,
)

# MAV_RESULT
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED
FORCE_MAGIC = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces it
# MAV_LANDED_STATE
LANDED_ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
LANDED_IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
LANDED_TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
LANDED_LANDING = mavlink.MAV_LANDED_STATE_LANDING
# MAV_STATE
STATE_STANDBY, STATE_ACTIVE = mavlink.MAV_STATE_STANDBY, mavlink.MAV_STATE_ACTIVE
STATE_CRITICAL = mavlink.MAV_STATE_CRITICAL
# MAV_SEVERITY
CRITICAL, WARNING = mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_WARNING
NOTICE, INFO = mavlink.MAV_SEVERITY_NOTICE, mavlink.MAV_SEVERITY_INFO

MODE_NUMBER = {
    "standby": CUSTOM_MODES["STABILIZE"],
    "takeoff": CUSTOM_MODES["GUIDED"],
    "guided": CUSTOM_MODES["GUIDED"],
    "mission": CUSTOM_MODES["AUTO"],
    "hold": CUSTOM_MODES["LOITER"],
    "return": CUSTOM_MODES["RTL"],
    "land": CUSTOM_MODES["LAND"],
}

# The autopilot's parameters, registered with the parameter store (companion/params.py:
# each a typed, validated ParamSpec: the default within its bounds). The vehicle's
# mission limits default to the ground station's (core/mission/limits.py).
PARAMS: dict[str, ParamSpec] = {
    spec.name: spec
    for spec in (
        ParamSpec(name="FS_GCS_ACTION", default=1, min=0, max=3,
                  description="GCS link loss: 0 continue, 1 return, 2 hold, 3 land"),
        ParamSpec(name="FS_GCS_TIMEOUT", default=5.0, min=1.0, max=120.0,
                  description="GCS heartbeat silence before the failsafe, s (wall)"),
        ParamSpec(name="FS_GPS_ENABLE", default=1, min=0, max=1,
                  description="GPS loss: hold on dead reckoning, land when invalid"),
        ParamSpec(name="FS_EST_ENABLE", default=1, min=0, max=1,
                  description="estimator divergence: land"),
        ParamSpec(name="GF_ENABLE", default=1, min=0, max=1,
                  description="geofence: return when outside"),
        ParamSpec(name="GF_RADIUS_M", default=DEFAULT_LIMITS.fence_radius_m, min=10.0, max=50000.0,
                  description="geofence radius about home, m"),
        ParamSpec(name="GF_ALT_MAX_M", default=DEFAULT_LIMITS.ceiling_m, min=2.0, max=1000.0,
                  description="geofence ceiling above home, m"),
        ParamSpec(name="BATT_LOW_PCT", default=20, min=0, max=100,
                  description="battery percentage for return"),
        ParamSpec(name="BATT_CRIT_PCT", default=10, min=0, max=100,
                  description="battery percentage for land"),
        ParamSpec(name="WPNAV_SPEED", default=5.0, min=0.5, max=15.0,
                  description="default horizontal speed, m/s"),
        ParamSpec(name="WPNAV_RADIUS", default=1.0, min=0.2, max=50.0,
                  description="default acceptance radius, m"),
        ParamSpec(name="WPNAV_YAW_MODE", default=0, min=0, max=1,
                  description="yaw: 0 hold, 1 face the direction of travel"),
        ParamSpec(name="PILOT_SPEED_UP", default=2.0, min=0.2, max=5.0,
                  description="climb rate, m/s"),
        ParamSpec(name="LAND_SPEED", default=0.7, min=0.2, max=2.0,
                  description="final descent rate, m/s"),
        ParamSpec(name="RTL_ALT_M", default=15.0, min=2.0, max=120.0,
                  description="return altitude above home, m"),
        ParamSpec(name="TKOFF_ALT_M", default=10.0, min=1.0, max=120.0,
                  description="take-off altitude when a mission has none, m"),
        ParamSpec(name="DISARM_DELAY", default=10.0, min=0.0, max=60.0,
                  description="auto-disarm after landing or idle on ground, s"),
        ParamSpec(name="MIS_MAX_ITEMS", default=DEFAULT_LIMITS.max_items, min=1, max=2000,
                  description="most mission items accepted"),
        ParamSpec(name="COMPASS_OFS_X", default=0.0, min=-2.0, max=2.0,
                  description="magnetometer hard-iron offset x, gauss"),
        ParamSpec(name="COMPASS_OFS_Y", default=0.0, min=-2.0, max=2.0,
                  description="magnetometer hard-iron offset y, gauss"),
        ParamSpec(name="COMPASS_OFS_Z", default=0.0, min=-2.0, max=2.0,
                  description="magnetometer hard-iron offset z, gauss"),
    )
}  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class NavState:
    """What the pipeline knows, once per control step."""

    time_s: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    position_valid: bool
    gps_ok: bool
    estimator_ok: bool
    landed: bool  # the landing detector says the vehicle is on the ground


@dataclass(frozen=True, kw_only=True)
class Target:
    """What the controllers should do this step."""

    motors: str  # "off", "idle", "fly"
    pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    line_start_ned_m: tuple[float, float, float] | None = None  # a leg to follow, or None
    speed_mps: float = 5.0
    climb_mps: float = 2.0
    descend_mps: float = 1.0
    yaw_rad: float | None = None  # None: face the direction of travel
    landing: bool = False  # descend at descend_mps until touch-down


@dataclass
class _Leg:
    step: PlanStep
    start_ned_m: tuple[float, float, float]
    arrived_s: float | None = None


@dataclass
class _State:
    mode: str = "standby"
    armed: bool = False
    landed_state: int = LANDED_ON_GROUND
    hold_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goto_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    takeoff_alt_m: float = 10.0
    plan: list[PlanStep] = field(default_factory=list)
    plan_index: int = 0
    leg: _Leg | None = None
    mission_started: bool = False
    mission_complete: bool = False
    speed_mps: float = 5.0
    yaw_hold_rad: float = 0.0
    rtl_phase: str = ""
    landed_since_s: float | None = None
    gps_hold: bool = False  # holding because the GPS was lost; resume when it returns
    resume_mode: str = "hold"  # the mode to resume when the GPS returns
    failsafes: list[str] = field(default_factory=list)


class FlightAutopilot:
    """Implements `companion.interfaces.Autopilot` over a NavState stream."""

    def __init__(self, *, params: dict[str, float] | None = None) -> None:
        self.p = {name: spec.default for name, spec in PARAMS.items()}
        self.p.update(params or {})
        self.s = _State()
        self.items: list[MissionItem] = []
        self.home: tuple[float, float, float] | None = None
        self.nav: NavState | None = None
        self.battery = Battery()
        self.events: deque[Event] = deque(maxlen=200)  # for the ground station
        self._bus_events: deque[Event] = deque(maxlen=200)  # for Zenoh telemetry
        self.mission_seq = 0
        self.last_gcs_heartbeat_wall_s: float | None = None
        self.status_fn = None  # set by the service: builds VehicleStatus from the pipeline
        self.s.speed_mps = self.p["WPNAV_SPEED"]

    # -- what the rest of the companion reads and sets ----------------------------------
    @property
    def armed(self) -> bool:
        return self.s.armed

    @property
    def mode(self) -> str:
        """The companion's mode: standby, takeoff, mission, hold, return, land, guided."""
        return self.s.mode

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE_*."""
        return self.s.landed_state

    @property
    def failsafes(self) -> tuple[str, ...]:
        """The failsafes that have fired, in order."""
        return tuple(self.s.failsafes)

    @property
    def mission_started(self) -> bool:
        return self.s.mission_started

    @property
    def mission_complete(self) -> bool:
        return self.s.mission_complete

    def set_home(self, lat_deg: float, lon_deg: float, alt_msl_m: float) -> None:
        """Home: the origin of RTL, the geofence and relative altitudes (degrees, m MSL);
        the pipeline sets it from the GPS filter's origin and ground level."""
        self.home = (lat_deg, lon_deg, alt_msl_m)

    # -- events ----------------------------------------------------------------------
    def _emit(self, event: Event) -> None:
        self.events.append(event)
        self._bus_events.append(event)

    def say(self, text: str, severity: int = INFO) -> None:
        self._emit(Event(kind="text", text=text, severity=severity))

    def drain_events(self) -> list[Event]:
        out = list(self.events)
        self.events.clear()
        return out

    def peek_events(self) -> list[Event]:
        """Events since the last call, for telemetry (independent of drain_events)."""
        out = list(self._bus_events)
        self._bus_events.clear()
        return out

    def _set_mode(self, mode: str, why: str = "") -> None:
        if mode != self.s.mode:
            old = self.s.mode
            self.s.mode = mode
            self.say(f"mode {old} -> {mode}" + (f" ({why})" if why else ""), NOTICE)
        if mode == "hold" and self.nav is not None:
            self.s.hold_point = self.nav.pos_ned_m

    def _set_current(self, seq: int) -> None:
        if seq != self.mission_seq:
            self.mission_seq = seq
            self._emit(Event(kind="current", seq=seq))

    # -- the ground station's interface ------------------------------------------------
    def gcs_heartbeat(self, wall_time_s: float) -> None:
        self.last_gcs_heartbeat_wall_s = wall_time_s
        if "gcs" in self.s.failsafes:
            self.s.failsafes.remove("gcs")
            self.say("ground-station link regained", NOTICE)

    def mission_items(self) -> list[MissionItem]:
        return list(self.items)

    def limits(self) -> MissionLimits:
        return MissionLimits(max_items=int(self.p["MIS_MAX_ITEMS"]),
                             ceiling_m=self.p["GF_ALT_MAX_M"],
                             fence_radius_m=self.p["GF_RADIUS_M"])  # fmt: skip

    def replace_mission(self, items: list[MissionItem]) -> tuple[int, str]:
        result, reason = check_items(items, self.limits(), self.home)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.say(f"mission refused: {reason}", WARNING)
            return result, reason
        if self.s.mode == "mission" and self.s.armed:
            self.say("mission replaced in flight: holding", WARNING)
            self._set_mode("hold", "mission replaced")
        self.items = list(items)
        self.s.mission_started = self.s.mission_complete = False
        self.s.plan, self.s.leg = [], None
        self._set_current(0)
        self.say(f"mission of {len(items)} items accepted")
        return mavlink.MAV_MISSION_ACCEPTED, ""

    def clear_mission(self) -> tuple[int, str]:
        return self.replace_mission([])

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < max(1, len(self.items)):
            return False
        self._set_current(seq)
        if self.s.mode == "mission" and self.nav is not None:
            self._start_plan_at(seq)
        return True

    def set_mode(self, custom_mode: int) -> CommandResult:
        name = {v: k for k, v in CUSTOM_MODES.items()}.get(custom_mode)
        if name is None:
            return CommandResult(DENIED, f"unknown mode number {custom_mode}")
        if name in ("LOITER", "BRAKE"):
            return self._cmd_hold()
        if name == "RTL":
            return self._cmd_return()
        if name == "LAND":
            return self._cmd_land()
        if name == "AUTO":
            return self._cmd_auto()
        if name == "GUIDED":
            if self.s.mode in ("mission", "return", "land", "hold") and self.s.armed:
                self._set_mode("guided", "set by the ground station")
                self.s.goto_point = self.nav.pos_ned_m if self.nav else (0.0, 0.0, 0.0)
            elif self.s.mode == "standby":
                self.s.mode = "standby"  # GUIDED on the ground: ready for take-off
            return CommandResult(ACCEPTED)
        if name == "STABILIZE":
            if self.s.armed and self.s.landed_state != LANDED_ON_GROUND:
                return CommandResult(DENIED, "STABILIZE needs a pilot: not in flight")
            self._set_mode("standby")
            return CommandResult(ACCEPTED)
        return CommandResult(DENIED, f"mode {name} not supported")

    def command(
        self, command: int, params: tuple[float, ...], *, frame: int = mavlink.MAV_FRAME_GLOBAL
    ) -> CommandResult:
        p = tuple(params) + (0.0,) * (7 - len(params))
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            force = round(p[1]) == FORCE_MAGIC
            return self._cmd_arm(force) if p[0] >= 0.5 else self._cmd_disarm(force)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._cmd_takeoff(p[6])
        if command == mavlink.MAV_CMD_NAV_LAND:
            return self._cmd_land()
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._cmd_return()
        if command == mavlink.MAV_CMD_MISSION_START:
            return self._cmd_mission_start(int(p[0]) if p[0] > 0 else None)
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self.set_mode(round(p[1]))
        if command == mavlink.MAV_CMD_DO_REPOSITION:  # p5 lat, p6 lon, p7 alt
            return self._cmd_goto(p[4], p[5], p[6], frame)
        if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if not 0.2 <= p[1] <= 15.0:
                return CommandResult(DENIED, f"speed {p[1]} m/s outside 0.2..15")
            self.s.speed_mps = p[1]
            return CommandResult(ACCEPTED)
        if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = self.set_current(int(p[0]))
            return CommandResult(ACCEPTED if ok else DENIED, "" if ok else "no such item")
        if command in (mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME):
            return self._cmd_hold()
        return CommandResult(UNSUPPORTED, f"command {command} not supported")

    # -- commands ----------------------------------------------------------------------
    def ready_to_fly(self) -> str:
        """ "" when the vehicle may arm, else why not (the reason a refusal gives)."""
        n = self.nav
        if n is None:
            return "no sensor data yet"
        if not n.estimator_ok:
            return "attitude estimator not converged"
        if not n.gps_ok:
            return "no GPS fix"
        if self.home is None:
            return "home not set"
        if not n.position_valid:
            return "position estimate not valid"
        if self.battery.remaining_pct <= self.p["BATT_CRIT_PCT"]:
            return "battery critical"
        return ""

    def _cmd_arm(self, force: bool) -> CommandResult:
        if self.s.armed:
            return CommandResult(ACCEPTED)
        why = self.ready_to_fly()
        if why and not force:
            return CommandResult(DENIED, f"arming refused: {why}")
        self.s.armed = True
        self.s.landed_since_s = self.nav.time_s if self.nav else 0.0
        self.say("armed", NOTICE)
        if self.s.mode == "mission":  # AUTO set before arming (MAVProxy's order)
            self._begin_mission(None)
        return CommandResult(ACCEPTED)

    def _cmd_disarm(self, force: bool) -> CommandResult:
        if not self.s.armed:
            return CommandResult(ACCEPTED)
        if self.s.landed_state != LANDED_ON_GROUND and not force:
            return CommandResult(DENIED, "disarm refused: not landed (force to override)")
        self._disarm("by the ground station" + (" (forced)" if force else ""))
        return CommandResult(ACCEPTED)

    def _disarm(self, why: str) -> None:
        self.s.armed = False
        self.say(f"disarmed {why}", NOTICE)
        self._set_mode("standby")

    def _cmd_takeoff(self, alt_m: float) -> CommandResult:
        if not self.s.armed:
            return CommandResult(DENIED, "take-off refused: not armed")
        if self.s.landed_state != LANDED_ON_GROUND:
            return CommandResult(DENIED, "take-off refused: already flying")
        alt = alt_m if math.isfinite(alt_m) and alt_m > 0 else self.p["TKOFF_ALT_M"]
        if alt > self.p["GF_ALT_MAX_M"]:
            return CommandResult(DENIED, f"take-off altitude {alt} m above the ceiling")
        self.s.takeoff_alt_m = alt
        self._set_mode("takeoff", f"to {alt:.1f} m")
        return CommandResult(ACCEPTED)

    def _cmd_auto(self) -> CommandResult:
        if not self.items:
            return CommandResult(DENIED, "AUTO refused: no mission")
        if not self.s.armed:
            self._set_mode("mission", "starts when armed")
            return CommandResult(ACCEPTED)
        return self._cmd_mission_start(None)

    def _cmd_mission_start(self, first: int | None) -> CommandResult:
        if not self.items:
            return CommandResult(DENIED, "mission start refused: no mission")
        if not self.s.armed:
            return CommandResult(DENIED, "mission start refused: not armed")
        if self.home is None:
            return CommandResult(DENIED, "mission start refused: home not set")
        self._begin_mission(first)
        return CommandResult(ACCEPTED)

    def _begin_mission(self, first: int | None) -> None:
        self._set_mode("mission")
        start = first if first is not None else (self.mission_seq if not self.s.mission_complete
                                                 else 0)  # fmt: skip
        self.s.mission_complete = False
        self.s.mission_started = True
        self._start_plan_at(start)

    def _cmd_hold(self) -> CommandResult:
        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "hold refused: not flying")
        self._set_mode("hold", "set by the ground station")
        return CommandResult(ACCEPTED)

    def _cmd_return(self) -> CommandResult:
        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "return refused: not flying")
        self._start_return("set by the ground station")
        return CommandResult(ACCEPTED)

    def _cmd_land(self) -> CommandResult:
        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "land refused: not flying")
        self._set_mode("land", "set by the ground station")
        self.s.hold_point = self.nav.pos_ned_m
        return CommandResult(ACCEPTED)

    def _cmd_goto(self, lat: float, lon: float, alt: float, frame: int) -> CommandResult:
        from core.geodesy import geodetic2ned

        if not self.s.armed or self.s.landed_state == LANDED_ON_GROUND:
            return CommandResult(DENIED, "go-to refused: not flying")
        if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
            return CommandResult(DENIED, f"go-to refused: bad position {lat}, {lon}")
        relative = frame in (3, 6)
        alt_msl = alt + self.home[2] if relative else alt
        if not math.isfinite(alt):
            alt_msl = self.home[2] - self.nav.pos_ned_m[2]
        n, e, d = (float(v) for v in geodetic2ned(lat, lon, alt_msl, *self.home))
        if math.hypot(n, e) > self.p["GF_RADIUS_M"] or -d > self.p["GF_ALT_MAX_M"]:
            return CommandResult(DENIED, "go-to refused: outside the geofence")
        self.s.goto_point = (n, e, min(d, -1.0))
        self._set_mode("guided", f"go to {n:.1f} N {e:.1f} E {-d:.1f} m")
        return CommandResult(ACCEPTED)

    def _start_return(self, why: str) -> None:
        self._set_mode("return", why)
        self.s.rtl_phase = "climb"
        n = self.nav.pos_ned_m
        self.s.hold_point = (n[0], n[1], min(n[2], -self.p["RTL_ALT_M"]))

    # -- mission ---------------------------------------------------------------------
    def _start_plan_at(self, seq: int) -> None:
        here = self.nav.pos_ned_m if self.nav else (0.0, 0.0, 0.0)
        self.s.plan = build_plan(self.items, self.home, here,
                                 default_radius_m=self.p["WPNAV_RADIUS"])  # fmt: skip
        idx = next((i for i, st in enumerate(self.s.plan) if st.seq >= seq), len(self.s.plan))
        self.s.plan_index = idx
        self.s.leg = None
        if self.s.landed_state == LANDED_ON_GROUND and not (
            idx < len(self.s.plan) and self.s.plan[idx].kind == "takeoff"
        ):
            # A mission without a take-off item (MAVSDK sends none): climb first.
            first_alt = next((-st.target_ned_m[2] for st in self.s.plan[idx:]
                              if st.target_ned_m is not None), self.p["TKOFF_ALT_M"])  # fmt: skip
            self.s.takeoff_alt_m = max(2.0, first_alt)
            self.s.rtl_phase = "mission-takeoff"
        else:
            self.s.rtl_phase = ""

    def _mission_target(self, nav: NavState) -> Target:
        s = self.s
        if s.rtl_phase == "mission-takeoff":
            if -nav.pos_ned_m[2] >= s.takeoff_alt_m - 0.5:
                s.rtl_phase = ""
            else:
                return self._takeoff_target(nav, s.takeoff_alt_m)
        while s.plan_index < len(s.plan):
            step = s.plan[s.plan_index]
            self._set_current(step.seq)
            if step.kind == "speed":
                if step.speed_mps is not None:
                    s.speed_mps = step.speed_mps
                self._reached(step)
                continue
            if step.kind == "rtl":
                self._reached(step)
                self._start_return("mission item")
                return self._return_target(nav)
            if step.kind == "land":
                if step.target_ned_m is not None and s.leg is None:
                    s.leg = _Leg(step, nav.pos_ned_m)
                if step.target_ned_m is not None:
                    t = step.target_ned_m
                    if math.hypot(t[0] - nav.pos_ned_m[0], t[1] - nav.pos_ned_m[1]) > 1.0:
                        return self._fly_target(s.leg.start_ned_m, (t[0], t[1], nav.pos_ned_m[2]))
                self._reached(step)
                self._set_mode("land", "mission item")
                s.hold_point = nav.pos_ned_m
                return self._land_target(nav)
            if step.kind == "takeoff":
                if (
                    s.landed_state == LANDED_ON_GROUND
                    or -nav.pos_ned_m[2] < -step.target_ned_m[2] - 0.5
                ):
                    return self._takeoff_target(nav, -step.target_ned_m[2])
                self._reached(step)
                continue
            # waypoint / loiter
            if s.leg is None or s.leg.step is not step:
                s.leg = _Leg(step, nav.pos_ned_m)
            t = step.target_ned_m
            dist = math.dist(t, nav.pos_ned_m)
            if s.leg.arrived_s is None and dist <= step.radius_m:
                s.leg.arrived_s = nav.time_s
            if s.leg.arrived_s is not None and nav.time_s - s.leg.arrived_s >= step.hold_s:
                self._reached(step)
                if s.plan_index >= len(s.plan):
                    break
                continue
            return self._fly_target(s.leg.start_ned_m, t, yaw_deg=step.yaw_deg)
        if not s.mission_complete:
            s.mission_complete = True
            self.say("mission complete: holding at the last item")
            s.hold_point = nav.pos_ned_m
        return self._fly_target(None, s.hold_point)

    def _reached(self, step: PlanStep) -> None:
        self._emit(Event(kind="reached", seq=step.seq))
        if step.kind in ("waypoint", "loiter", "takeoff"):
            self.say(f"reached item {step.seq}")
        self.s.plan_index += 1
        self.s.leg = None
        if self.s.plan_index >= len(self.s.plan):
            self.s.mission_complete = True
        else:
            self._set_current(self.s.plan[self.s.plan_index].seq)

    # -- targets -----------------------------------------------------------------------
    def _yaw(self, yaw_deg: float | None = None) -> float | None:
        if yaw_deg is not None:
            return math.radians(yaw_deg)
        return None if self.p["WPNAV_YAW_MODE"] >= 0.5 else self.s.yaw_hold_rad

    def _fly_target(self, start, point, *, yaw_deg: float | None = None) -> Target:
        return Target(motors="fly", pos_ned_m=point, line_start_ned_m=start,
                      speed_mps=self.s.speed_mps, climb_mps=self.p["PILOT_SPEED_UP"],
                      descend_mps=1.5, yaw_rad=self._yaw(yaw_deg))  # fmt: skip

    def _takeoff_target(self, nav: NavState, alt_m: float) -> Target:
        base = self.s.hold_point
        return Target(motors="fly", pos_ned_m=(base[0], base[1], -alt_m),
                      climb_mps=self.p["PILOT_SPEED_UP"], yaw_rad=self.s.yaw_hold_rad)  # fmt: skip

    def _land_target(self, nav: NavState) -> Target:
        hp = self.s.hold_point
        agl = -nav.pos_ned_m[2]
        rate = self.p["LAND_SPEED"] if agl < 5.0 else 1.5
        return Target(motors="fly", pos_ned_m=(hp[0], hp[1], 0.0), descend_mps=rate,
                      yaw_rad=self.s.yaw_hold_rad, landing=True)  # fmt: skip

    def _return_target(self, nav: NavState) -> Target:
        s = self.s
        rtl_alt = self.p["RTL_ALT_M"]
        if s.rtl_phase == "climb":
            if -nav.pos_ned_m[2] >= min(rtl_alt, -s.hold_point[2]) - 0.5:
                s.rtl_phase = "home"
                s.hold_point = (nav.pos_ned_m[0], nav.pos_ned_m[1], s.hold_point[2])
            else:
                return self._fly_target(None, s.hold_point)
        if s.rtl_phase == "home":
            home_pt = (0.0, 0.0, s.hold_point[2])
            if math.hypot(nav.pos_ned_m[0], nav.pos_ned_m[1]) <= self.p["WPNAV_RADIUS"]:
                s.rtl_phase = "land"
                s.hold_point = (0.0, 0.0, nav.pos_ned_m[2])
                self.say("home reached: landing")
            else:
                return self._fly_target(s.hold_point, home_pt)
        return self._land_target(nav)

    # -- the control step ----------------------------------------------------------------
    def step(self, nav: NavState, *, wall_time_s: float, yaw_rad: float) -> Target:
        """One control step: failsafes, mode logic, and the target for the controllers."""
        self.nav = nav
        s = self.s
        if not s.armed:
            s.yaw_hold_rad = yaw_rad
            s.hold_point = nav.pos_ned_m
            s.landed_state = LANDED_ON_GROUND
            return Target(motors="off")
        self._landing_detector(nav)
        if not s.armed:
            return Target(motors="off")
        self._failsafes(nav, wall_time_s)
        if s.landed_state == LANDED_ON_GROUND and s.mode in ("standby", "guided", "hold"):
            s.hold_point = nav.pos_ned_m
            s.yaw_hold_rad = yaw_rad
            return Target(motors="idle")
        if s.mode == "takeoff":
            if -nav.pos_ned_m[2] >= s.takeoff_alt_m - 0.3:
                self.s.goto_point = (s.hold_point[0], s.hold_point[1], -s.takeoff_alt_m)
                self._set_mode("guided", "take-off altitude reached")
            else:
                return self._takeoff_target(nav, s.takeoff_alt_m)
        if s.mode == "guided":
            return self._fly_target(None, s.goto_point)
        if s.mode == "mission":
            return self._mission_target(nav)
        if s.mode == "hold":
            return self._fly_target(None, s.hold_point)
        if s.mode == "return":
            return self._return_target(nav)
        if s.mode == "land":
            return self._land_target(nav)
        return Target(motors="idle")

    def _landing_detector(self, nav: NavState) -> None:
        s = self.s
        if nav.landed:
            if s.landed_state != LANDED_ON_GROUND:
                if s.mode in ("land", "return") or s.landed_state == LANDED_LANDING:
                    s.landed_state = LANDED_ON_GROUND
                    self.say("landed")
                    self._disarm("after landing")
                    return
                if s.mode not in ("takeoff", "mission", "guided"):
                    s.landed_state = LANDED_ON_GROUND
            if s.landed_since_s is None:
                s.landed_since_s = nav.time_s
            idle = s.mode in ("standby", "guided", "hold") and s.landed_state == LANDED_ON_GROUND
            if idle and nav.time_s - s.landed_since_s > self.p["DISARM_DELAY"] > 0:
                self._disarm("after idling on the ground")
        else:
            s.landed_since_s = None
            if -nav.pos_ned_m[2] > 0.5:
                s.landed_state = LANDED_LANDING if s.mode == "land" else LANDED_IN_AIR
            elif s.mode in ("takeoff", "mission", "guided"):
                s.landed_state = LANDED_TAKEOFF

    def _failsafe(self, name: str, text: str) -> bool:
        """Record a failsafe once; True the first time."""
        if name in self.s.failsafes:
            return False
        self.s.failsafes.append(name)
        self.say(f"FAILSAFE {name}: {text}", CRITICAL)
        return True

    def _failsafes(self, nav: NavState, wall_time_s: float) -> None:
        s, p = self.s, self.p
        if s.landed_state == LANDED_ON_GROUND:
            return
        flying = s.mode not in ("land",)
        if p["FS_EST_ENABLE"] >= 0.5 and not nav.estimator_ok and flying:
            if self._failsafe("estimator", "attitude estimate diverged: landing"):
                self._set_mode("land", "estimator failsafe")
                s.hold_point = nav.pos_ned_m
        if p["FS_GPS_ENABLE"] >= 0.5:
            if not nav.position_valid and s.mode != "land":
                if self._failsafe("position", "position no longer valid: landing"):
                    self._set_mode("land", "position failsafe")
                    s.hold_point = nav.pos_ned_m
            elif not nav.gps_ok and not s.gps_hold and s.mode in ("mission", "guided", "return"):
                self._failsafe("gps", "GPS lost: holding on dead reckoning")
                s.gps_hold = True
                s.resume_mode = s.mode
                self._set_mode("hold", "GPS lost")
            elif nav.gps_ok and s.gps_hold:
                s.gps_hold = False
                if "gps" in s.failsafes:
                    s.failsafes.remove("gps")
                resume = s.resume_mode
                self.say(f"GPS regained: resuming {resume}", NOTICE)
                if resume == "mission":
                    self._set_mode("mission", "GPS regained")
                elif resume == "return":
                    self._start_return("GPS regained")
                else:
                    self._set_mode(resume, "GPS regained")
        if p["FS_GCS_ACTION"] >= 0.5 and self.last_gcs_heartbeat_wall_s is not None:
            silent = wall_time_s - self.last_gcs_heartbeat_wall_s
            if silent > p["FS_GCS_TIMEOUT"] and self._failsafe(
                "gcs", f"no ground-station heartbeat for {silent:.1f} s"
            ):
                self._act(int(p["FS_GCS_ACTION"]), "GCS failsafe", nav)
        if p["GF_ENABLE"] >= 0.5:
            outside = (
                math.hypot(nav.pos_ned_m[0], nav.pos_ned_m[1]) > p["GF_RADIUS_M"]
                or -nav.pos_ned_m[2] > p["GF_ALT_MAX_M"]
            )
            if outside and s.mode not in ("return", "land"):
                if self._failsafe("geofence", "outside the geofence: returning"):
                    self._start_return("geofence")
            elif not outside and "geofence" in s.failsafes:
                s.failsafes.remove("geofence")  # back inside: the next breach fires again
                self.say("inside the geofence again", NOTICE)
        pct = self.battery.remaining_pct
        if pct <= p["BATT_CRIT_PCT"] and s.mode != "land":
            if self._failsafe("battery-critical", f"battery {pct} %: landing"):
                self._set_mode("land", "battery critical")
                s.hold_point = nav.pos_ned_m
        elif pct <= p["BATT_LOW_PCT"] and s.mode not in ("return", "land"):
            if self._failsafe("battery-low", f"battery {pct} %: returning"):
                self._start_return("battery low")

    def _act(self, action: int, why: str, nav: NavState) -> None:
        if action == 1:
            self._start_return(why)
        elif action == 2:
            self._set_mode("hold", why)
        elif action == 3:
            self._set_mode("land", why)
            self.s.hold_point = nav.pos_ned_m

    # -- status ------------------------------------------------------------------------
    def status(self) -> VehicleStatus:
        if self.status_fn is None:
            raise RuntimeError("status() before the service set status_fn")
        return self.status_fn()
