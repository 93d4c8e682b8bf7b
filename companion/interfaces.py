"""What the ground-station side of the companion sees of the autopilot.

The ground-station server (`companion/gcs_server.py`) speaks MAVLink; the autopilot
(`companion/autopilot/`) flies. They meet here: the server reads `VehicleStatus`
snapshots (SI units; the server converts to MAVLink's scaled integers, once) and calls
the `Autopilot` methods below; the autopilot queues `Event`s the server turns into
STATUSTEXT and MISSION_ITEM_REACHED / MISSION_CURRENT messages.

Identity (docs/INTEROP.md): system 1, component 1, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA
(autopilot 3) so that MAVProxy and MAVSDK both show and set the modes; the custom-mode
numbers follow ArduCopter's (below).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as copter  # ArduCopter's COPTER_MODE
from pymavlink.dialects.v20 import common as mavlink

from core.mavlink import PositionTarget
from core.mission.plan import MissionItem

# ArduCopter custom-mode numbers (docs/INTEROP.md) and the companion's mode behind each.
CUSTOM_MODES = {
    # standby: on the ground, or level hold without position (not flown)
    "STABILIZE": copter.COPTER_MODE_STABILIZE,
    "AUTO": copter.COPTER_MODE_AUTO,  # mission
    "GUIDED": copter.COPTER_MODE_GUIDED,  # take-off and go-to (reposition)
    "LOITER": copter.COPTER_MODE_LOITER,  # hold
    "RTL": copter.COPTER_MODE_RTL,  # return
    "LAND": copter.COPTER_MODE_LAND,  # land
    "BRAKE": copter.COPTER_MODE_BRAKE,  # hold (MAVSDK's hold asks for BRAKE)
}


@dataclass(frozen=True)
class CommandResult:
    result: (
        int  # MAV_RESULT_* (0 accepted, 1 temporarily rejected, 2 denied, 3 unsupported, 4 failed)
    )
    reason: str = ""  # sent as a STATUSTEXT when not accepted

    @property
    def accepted(self) -> bool:
        return self.result == mavlink.MAV_RESULT_ACCEPTED


def refuse_non_finite(name: str, params: tuple[float, ...], used: tuple[int, ...]):
    """A DENIED `CommandResult` naming the first parameter of `used` (0-based indices
    into the 7 of COMMAND_LONG) that is NaN or infinite, or None when all are finite.
    No NaN ever stands for 0 or for a default (issue 17)."""
    for i in used:
        value = params[i] if i < len(params) else 0.0
        if not math.isfinite(value):
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"{name} refused: param{i + 1} {value}")
    return None


@dataclass(frozen=True)
class Event:
    kind: str  # "text", "reached" (a mission item was reached), "current" (current item changed)
    text: str = ""
    severity: int = mavlink.MAV_SEVERITY_INFO  # MAV_SEVERITY_*
    seq: int = -1


@dataclass(frozen=True, kw_only=True)
class VehicleStatus:
    """A snapshot for telemetry. Angles in radians, positions in degrees and metres."""

    time_boot_ms: int
    armed: bool
    mode: str  # companion mode: standby, takeoff, mission, hold, return, land, guided
    custom_mode: int  # ArduCopter number for the heartbeat
    system_status: int  # MAV_STATE_*
    landed_state: int  # MAV_LANDED_STATE_* (1 ground, 2 air, 3 takeoff, 4 landing)
    quat_wxyz: tuple[float, float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    rel_alt_m: float  # above home
    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    home: tuple[float, float, float] | None  # lat_deg, lon_deg, alt_msl_m
    gps_fix_type: int
    gps_satellites: int
    gps_lat_deg: float
    gps_lon_deg: float
    gps_alt_msl_m: float
    gps_eph_m: float
    gps_epv_m: float
    gps_speed_mps: float
    gps_course_deg: float
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining_pct: int
    sensors_present: int  # MAV_SYS_STATUS_SENSOR_* bits
    sensors_health: int
    mission_seq: int
    mission_total: int
    mission_state: int  # MISSION_STATE_* (1 no mission, 2 not started, 3 active, 5 complete)
    position_valid: bool
    failsafes: tuple[str, ...] = field(default_factory=tuple)


class Autopilot(Protocol):
    def status(self) -> VehicleStatus: ...

    def command(
        self, command: int, params: tuple[float, ...], *, frame: int = mavlink.MAV_FRAME_GLOBAL
    ) -> CommandResult:
        """A MAV_CMD (COMMAND_LONG or COMMAND_INT; for COMMAND_INT, params 5/6 are
        already converted to degrees). Handles 400 arm/disarm, 22 takeoff, 21 land,
        20 return, 300 mission start, 176 set mode, 192 reposition, 178 change speed,
        224 set current mission item, 17 / 19 loiter. Other commands: unsupported."""
        ...

    def set_mode(self, custom_mode: int) -> CommandResult: ...

    def position_target(self, target: PositionTarget) -> str:
        """A SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT (decoded): '' when taken, else
        why not (the server says it as a STATUSTEXT)."""
        ...

    def mission_items(self) -> list[MissionItem]: ...

    def replace_mission(self, items: list[MissionItem]) -> tuple[int, str]:
        """Validate and install atomically: (MAV_MISSION_RESULT, reason). On any error
        the old mission stays."""
        ...

    def clear_mission(self) -> tuple[int, str]: ...

    def geo_items(self, mission_type: int) -> list:
        """The fence (MAV_MISSION_TYPE_FENCE) or rally (_RALLY) items, as uploaded."""
        ...

    def replace_geo(self, mission_type: int, items: list) -> tuple[int, str]:
        """Install a fence or rally list atomically: (MAV_MISSION_RESULT, reason)."""
        ...

    def set_current(self, seq: int) -> bool: ...

    def drain_events(self) -> list[Event]: ...

    def gcs_heartbeat(self, wall_time_s: float) -> None:
        """A ground-station heartbeat arrived (for the link-loss failsafe)."""
        ...
