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
# each a typed, validated ParamSpec: the default within its bounds). The vehicle's
# mission limits default to the ground station's (core/mission/limits.py).
PARAMS: dict[str, ParamSpec] = {
    spec.name: spec
    for spec in (
        ParamSpec(name="FS_GCS_ACTION", default=1, min=0, max=3, integer=True,
                  description="GCS link loss: 0 continue, 1 return, 2 hold, 3 land"),
        ParamSpec(name="FS_GCS_TIMEOUT", default=5.0, min=1.0, max=120.0,
                  description="GCS heartbeat silence before the failsafe, s (wall)"),
        ParamSpec(name="FS_GPS_ENABLE", default=1, min=0, max=1, integer=True,
                  description="GPS loss: hold on dead reckoning, land when invalid"),
        ParamSpec(name="FS_EST_ENABLE", default=1, min=0, max=1, integer=True,
                  description="estimator divergence: land"),
        ParamSpec(name="GF_ENABLE", default=1, min=0, max=1, integer=True,
                  description="geofence: return when outside"),
        ParamSpec(name="GF_RADIUS_M", default=DEFAULT_LIMITS.fence_radius_m, min=10.0, max=50000.0,
                  description="geofence radius about home, m"),
        ParamSpec(name="GF_ALT_MAX_M", default=DEFAULT_LIMITS.ceiling_m, min=2.0, max=1000.0,
                  description="geofence ceiling above home, m"),
        ParamSpec(name="BATT_LOW_PCT", default=20, min=0, max=100, integer=True,
                  description="battery percentage for return"),
        ParamSpec(name="BATT_CRIT_PCT", default=10, min=0, max=100, integer=True,
                  description="battery percentage for land"),
        ParamSpec(name="WPNAV_SPEED", default=5.0, min=0.5, max=15.0,
                  description="default horizontal speed, m/s"),
        ParamSpec(name="WPNAV_RADIUS", default=1.0, min=0.2, max=50.0,
                  description="default acceptance radius, m"),
        ParamSpec(name="WPNAV_YAW_MODE", default=0, min=0, max=1, integer=True,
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
                  integer=True, description="most mission items accepted"),
        ParamSpec(name="COMPASS_OFS_X", default=0.0, min=-2.0, max=2.0,
                  description="magnetometer hard-iron offset x, gauss"),
        ParamSpec(name="COMPASS_OFS_Y", default=0.0, min=-2.0, max=2.0,
                  description="magnetometer hard-iron offset y, gauss"),
        ParamSpec(name="COMPASS_OFS_Z", default=0.0, min=-2.0, max=2.0,
                  description="magnetometer hard-iron offset z, gauss"),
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
