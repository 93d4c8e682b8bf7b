"""The autopilot's vocabulary: MAVLink numbers, its parameters, what it reads and answers.

`NavState` is what the pipeline knows once per control step, `Target` what the controllers
should do; `_State` is the autopilot's own mutable state, shared by its parts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from companion.interfaces import CUSTOM_MODES
from companion.params import ParamSpec
from core.mission.limits import DEFAULT_LIMITS
from core.mission.plan import PlanStep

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
# each a typed, validated ParamSpec: the default within its bounds). The vehicle claims
# ArduCopter (HEARTBEAT autopilot 3), so a parameter ArduCopter has keeps ArduCopter's
# name, units and meaning (cm, cm/s, mGauss: ArduPilot metadata in QGC or MAVProxy then
# tells the truth); ours carry the prefix Q_ (docs/COMPANION.md, "Parameters"). The
# autopilot converts to metres, m/s and gauss once, in `settings.py`. The bounds are this
# vehicle's (they may be narrower than ArduCopter's). The vehicle's mission limits
# default to the ground station's (core/mission/limits.py).
PARAMS: dict[str, ParamSpec] = {
    spec.name: spec
    for spec in (
        ParamSpec(name="FS_GCS_ENABLE", default=1, min=0, max=7, integer=True,
                  description="GCS link loss: 0 none, 1 RTL, 2 RTL (ArduCopter < 4.0), "
                  "3 SmartRTL or RTL: RTL, 4 SmartRTL or Land: Land, 5 Land, "
                  "6 DO_LAND_START or RTL: RTL, 7 Brake or Land: Brake (hold)"),
        ParamSpec(name="FS_GCS_TIMEOUT", default=5.0, min=1.0, max=120.0, units="s",
                  description="GCS heartbeat silence before the failsafe (wall clock)"),
        ParamSpec(name="Q_FS_GPS_ENABLE", default=1, min=0, max=1, integer=True,
                  description="GPS loss: hold on dead reckoning, land when invalid"),
        ParamSpec(name="Q_FS_EST_ENABLE", default=1, min=0, max=1, integer=True,
                  description="estimator divergence: land"),
        ParamSpec(name="FENCE_ENABLE", default=1, min=0, max=1, integer=True,
                  description="geofence: 0 off, 1 on"),
        ParamSpec(name="FENCE_RADIUS", default=DEFAULT_LIMITS.fence_radius_m, min=10.0,
                  max=50000.0, units="m", description="circular fence radius about home"),
        ParamSpec(name="FENCE_ALT_MAX", default=DEFAULT_LIMITS.ceiling_m, min=2.0, max=1000.0,
                  units="m", description="fence ceiling above home"),
        ParamSpec(name="Q_BATT_LOW_PCT", default=20, min=0, max=100, integer=True, units="%",
                  description="battery remaining at which the vehicle returns"),
        ParamSpec(name="Q_BATT_CRIT_PCT", default=10, min=0, max=100, integer=True, units="%",
                  description="battery remaining at which the vehicle lands"),
        ParamSpec(name="WPNAV_SPEED", default=500.0, min=50.0, max=1500.0, units="cm/s",
                  description="horizontal speed between waypoints"),
        ParamSpec(name="WPNAV_RADIUS", default=100.0, min=20.0, max=5000.0, units="cm",
                  description="waypoint acceptance radius (items without their own)"),
        ParamSpec(name="WP_YAW_BEHAVIOR", default=0, min=0, max=3, integer=True,
                  description="yaw in missions and RTL: 0 never change yaw, 1 face next "
                  "waypoint, 2 face next waypoint except RTL, 3 face along GPS course"),
        ParamSpec(name="WPNAV_SPEED_UP", default=200.0, min=20.0, max=500.0, units="cm/s",
                  description="climb rate in take-off, missions, guided and RTL"),
        ParamSpec(name="LAND_SPEED", default=70.0, min=20.0, max=200.0, units="cm/s",
                  description="descent rate of the final stage of landing (below 5 m)"),
        ParamSpec(name="RTL_ALT", default=1500.0, min=200.0, max=12000.0, units="cm",
                  description="RTL climbs to at least this altitude above home"),
        ParamSpec(name="Q_TKOFF_ALT", default=10.0, min=1.0, max=120.0, units="m",
                  description="take-off altitude when the command or mission gives none"),
        ParamSpec(name="DISARM_DELAY", default=10, min=0, max=127, integer=True, units="s",
                  description="auto-disarm after landing or idling on the ground; 0 never"),
        ParamSpec(name="Q_MIS_MAX_ITEMS", default=DEFAULT_LIMITS.max_items, min=1, max=2000,
                  integer=True, description="most mission items accepted"),
        ParamSpec(name="COMPASS_OFS_X", default=0.0, min=-2000.0, max=2000.0, units="mGauss",
                  description="magnetometer hard-iron offset, x"),
        ParamSpec(name="COMPASS_OFS_Y", default=0.0, min=-2000.0, max=2000.0, units="mGauss",
                  description="magnetometer hard-iron offset, y"),
        ParamSpec(name="COMPASS_OFS_Z", default=0.0, min=-2000.0, max=2000.0, units="mGauss",
                  description="magnetometer hard-iron offset, z"),
        ParamSpec(name="FENCE_ACTION", default=1, min=0, max=5, integer=True,
                  allowed=(0, 1, 2, 4),  # 3 and 5 are SmartRTL, which this vehicle lacks
                  description="fence breach: 0 report only, 1 RTL or land, 2 land, "
                              "4 brake or land (ArduCopter's numbers)"),
        ParamSpec(name="FENCE_TYPE", default=7, min=0, max=7, integer=True,
                  description="fences enforced, bits: 1 ceiling, 2 circle about home, "
                              "4 uploaded polygons and circles"),
    )
}  # fmt: skip
# Whole numbers only (a choice, a switch, a percentage, a count): INT32 on the wire.
INTEGER_PARAMS = frozenset(name for name, spec in PARAMS.items() if spec.integer)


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
    return_ne_m: tuple[float, float] = (0.0, 0.0)  # where the return goes: home or rally
    return_name: str = "home"
    jumps_done: dict[int, int] = field(default_factory=dict)  # DO_JUMP seq -> jumps made
    guided_vel_mps: tuple[float, float, float] | None = None  # a guided velocity set-point
    guided_vel_s: float = 0.0  # when it came (nav time)
