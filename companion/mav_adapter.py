"""The companion's one adapter between SI values and MAVLink's scaled integers.

Telemetry: a `VehicleStatus` (radians, degrees, metres, m/s) becomes HEARTBEAT, SYS_STATUS,
ATTITUDE, ... with 1e-7 degrees, millimetres, cm/s and centidegrees. Missions: a
MISSION_ITEM_INT (1e-7 degrees) or a legacy MISSION_ITEM (float degrees) becomes the
fields of a `companion.mission.MissionItem`, and back. Commands: COMMAND_INT's x/y
become degrees (global frames) or metres (local frames). Nothing else in the companion
scales MAVLink values.

Unknown values use MAVLink's markers: UINT16_MAX for an unknown heading or course, -1 for
an unknown current or charge.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.geodesy import geodetic2ned
from companion.interfaces import VehicleStatus
from companion.mission import MissionItem

INT32_MAX = 2**31 - 1
UINT16_MAX = 65535
INT16_MAX = 32767

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_BATTERY_FUNCTION_ALL = 1
MAV_BATTERY_TYPE_LIPO = 1

# Frames whose x/y are latitude/longitude (1e-7 degrees in the *_INT messages).
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})  # GLOBAL, RELATIVE_ALT, their INT, TERRAIN
# Frames whose x/y are metres (1e-4 m in COMMAND_INT and MISSION_ITEM_INT).
LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9, 12, 20, 21})


# -- scalars -------------------------------------------------------------------------
def deg_to_e7(deg: float) -> int:
    return _clip(round(deg * 1e7), -INT32_MAX, INT32_MAX) if math.isfinite(deg) else 0


def e7_to_deg(value: int) -> float:
    return value * 1e-7


def _clip(value: int, lo: int, hi: int) -> int:
    return lo if value < lo else hi if value > hi else value


def _int(value: float, scale: float, lo: int, hi: int, unknown: int) -> int:
    """round(value * scale) clipped to [lo, hi]; `unknown` for NaN or infinity."""
    if not math.isfinite(value):
        return unknown
    return _clip(round(value * scale), lo, hi)


def _cdeg_0_36000(angle_deg: float) -> int:
    """An angle as centidegrees 0..35999, UINT16_MAX if unknown."""
    if not math.isfinite(angle_deg):
        return UINT16_MAX
    return round(angle_deg * 100.0) % 36000


# -- telemetry -----------------------------------------------------------------------
def heartbeat(s: VehicleStatus) -> mavlink.MAVLink_message:
    base_mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
    return mavlink.MAVLink_heartbeat_message(
        MAV_TYPE_QUADROTOR,
        MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        s.custom_mode,
        s.system_status,
        3,
    )


def sys_status(s: VehicleStatus) -> mavlink.MAVLink_message:
    present = s.sensors_present & 0xFFFFFFFF
    return mavlink.MAVLink_sys_status_message(
        present,
        present,
        s.sensors_health & 0xFFFFFFFF,
        0,
        _int(s.battery_voltage_v, 1000.0, 0, UINT16_MAX - 1, UINT16_MAX),  # mV
        _int(s.battery_current_a, 100.0, -1, INT16_MAX, -1),  # cA
        _clip(int(s.battery_remaining_pct), -1, 100),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def attitude(s: VehicleStatus) -> mavlink.MAVLink_message:
    p, q, r = s.rates_rad_s
    return mavlink.MAVLink_attitude_message(
        s.time_boot_ms, s.roll_rad, s.pitch_rad, s.yaw_rad, p, q, r
    )


def attitude_quaternion(s: VehicleStatus) -> mavlink.MAVLink_message:
    w, x, y, z = s.quat_wxyz
    p, q, r = s.rates_rad_s
    return mavlink.MAVLink_attitude_quaternion_message(s.time_boot_ms, w, x, y, z, p, q, r)


def global_position_int(s: VehicleStatus) -> mavlink.MAVLink_message:
    vn, ve, vd = s.vel_ned_mps
    cms = (-INT16_MAX, INT16_MAX, 0)
    return mavlink.MAVLink_global_position_int_message(
        s.time_boot_ms,
        deg_to_e7(s.lat_deg),
        deg_to_e7(s.lon_deg),
        _int(s.alt_msl_m, 1000.0, -INT32_MAX, INT32_MAX, 0),  # mm
        _int(s.rel_alt_m, 1000.0, -INT32_MAX, INT32_MAX, 0),  # mm
        _int(vn, 100.0, *cms),
        _int(ve, 100.0, *cms),
        _int(vd, 100.0, *cms),  # cm/s
        _cdeg_0_36000(math.degrees(s.yaw_rad)),
    )


def local_position_ned(s: VehicleStatus) -> mavlink.MAVLink_message:
    x, y, z = s.pos_ned_m
    vx, vy, vz = s.vel_ned_mps
    return mavlink.MAVLink_local_position_ned_message(s.time_boot_ms, x, y, z, vx, vy, vz)


def gps_raw_int(s: VehicleStatus) -> mavlink.MAVLink_message:
    # eph/epv carry the accuracy in cm, as HIL_GPS does (INTEROP.md); h_acc/v_acc in mm.
    return mavlink.MAVLink_gps_raw_int_message(
        s.time_boot_ms * 1000,
        s.gps_fix_type,
        deg_to_e7(s.gps_lat_deg),
        deg_to_e7(s.gps_lon_deg),
        _int(s.gps_alt_msl_m, 1000.0, -INT32_MAX, INT32_MAX, 0),
        _int(s.gps_eph_m, 100.0, 0, UINT16_MAX - 1, UINT16_MAX),
        _int(s.gps_epv_m, 100.0, 0, UINT16_MAX - 1, UINT16_MAX),
        _int(s.gps_speed_mps, 100.0, 0, UINT16_MAX - 1, UINT16_MAX),
        _cdeg_0_36000(s.gps_course_deg),
        _clip(s.gps_satellites, 0, 254),
        0,
        _int(s.gps_eph_m, 1000.0, 0, 2**32 - 1, 0),
        _int(s.gps_epv_m, 1000.0, 0, 2**32 - 1, 0),
    )


def home_position(s: VehicleStatus) -> mavlink.MAVLink_message | None:
    """HOME_POSITION, or None while home is unknown.

    x/y/z is home in the local frame of LOCAL_POSITION_NED: the vehicle's local position
    minus where the vehicle is about home (so it holds whatever the local origin is)."""
    if s.home is None:
        return None
    lat0, lon0, alt0 = s.home
    x = y = z = 0.0
    if s.position_valid:
        n, e, d = geodetic2ned(s.lat_deg, s.lon_deg, s.alt_msl_m, lat0, lon0, alt0)
        x, y, z = (float(p - q) for p, q in zip(s.pos_ned_m, (n, e, d), strict=True))
    return mavlink.MAVLink_home_position_message(
        deg_to_e7(lat0),
        deg_to_e7(lon0),
        _int(alt0, 1000.0, -INT32_MAX, INT32_MAX, 0),
        x,
        y,
        z,
        (1.0, 0.0, 0.0, 0.0),
        0.0,
        0.0,
        0.0,
        s.time_boot_ms * 1000,
    )


def extended_sys_state(s: VehicleStatus) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_extended_sys_state_message(0, s.landed_state)


def battery_status(s: VehicleStatus) -> mavlink.MAVLink_message:
    # The pack voltage in cell 0, the other cells unknown (the message's rule).
    voltages = [_int(s.battery_voltage_v, 1000.0, 0, UINT16_MAX - 1, UINT16_MAX)]
    voltages += [UINT16_MAX] * 9
    return mavlink.MAVLink_battery_status_message(
        0,
        MAV_BATTERY_FUNCTION_ALL,
        MAV_BATTERY_TYPE_LIPO,
        INT16_MAX,
        voltages,
        _int(s.battery_current_a, 100.0, -1, INT16_MAX, -1),
        -1,
        -1,
        _clip(int(s.battery_remaining_pct), -1, 100),
    )


def vfr_hud(s: VehicleStatus) -> mavlink.MAVLink_message:
    vn, ve, vd = s.vel_ned_mps
    ground_speed = math.hypot(vn, ve)
    heading = round(math.degrees(s.yaw_rad)) % 360 if math.isfinite(s.yaw_rad) else 0
    # No airspeed sensor and no throttle in VehicleStatus: airspeed = ground speed, throttle 0.
    return mavlink.MAVLink_vfr_hud_message(ground_speed, ground_speed, heading, 0, s.alt_msl_m, -vd)


def mission_current(seq: int, s: VehicleStatus) -> mavlink.MAVLink_message:
    mission_mode = 1 if s.mode == "mission" else 2  # 1 in mission mode, 2 suspended
    return mavlink.MAVLink_mission_current_message(
        _clip(seq, 0, UINT16_MAX),
        _clip(s.mission_total, 0, UINT16_MAX),
        s.mission_state,
        mission_mode,
    )


# Messages built from a VehicleStatus alone, by id (for streams and REQUEST_MESSAGE).
TELEMETRY = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: lambda s: mission_current(s.mission_seq, s),
    mavlink.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
}


# -- commands ------------------------------------------------------------------------
def _xy_from_int(value: int, frame: int) -> float:
    if value == INT32_MAX:
        return math.nan  # "not set": e.g. DO_REPOSITION without a new position
    if frame in GLOBAL_FRAMES:
        return e7_to_deg(value)
    if frame in LOCAL_FRAMES:
        return value * 1e-4
    return float(value)


def command_int_params(msg: mavlink.MAVLink_message) -> tuple[float, ...]:
    """COMMAND_INT's seven parameters with x/y in degrees (global) or metres (local)."""
    return (
        msg.param1,
        msg.param2,
        msg.param3,
        msg.param4,
        _xy_from_int(msg.x, msg.frame),
        _xy_from_int(msg.y, msg.frame),
        msg.z,
    )


# -- mission items -------------------------------------------------------------------
def item_fields(msg: mavlink.MAVLink_message) -> dict:
    """MISSION_ITEM_INT or MISSION_ITEM -> keyword arguments of MissionItem (degrees)."""
    if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT:
        lat, lon = _xy_from_int(msg.x, msg.frame), _xy_from_int(msg.y, msg.frame)
    else:
        lat, lon = float(msg.x), float(msg.y)
    return dict(
        seq=msg.seq,
        frame=msg.frame,
        command=msg.command,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=float(msg.z),
        autocontinue=bool(msg.autocontinue),
        current=bool(msg.current),
    )


def _xy_to_int(value: float, frame: int) -> int:
    if not math.isfinite(value):
        return INT32_MAX  # read back as NaN by _xy_from_int
    if frame in GLOBAL_FRAMES:
        return deg_to_e7(value)
    if frame in LOCAL_FRAMES:
        return _clip(round(value * 1e4), -INT32_MAX, INT32_MAX)
    return _clip(round(value), -INT32_MAX, INT32_MAX)


def item_message(
    item: MissionItem, target_system: int, target_component: int, *, legacy: bool
) -> mavlink.MAVLink_message:
    """A MissionItem as MISSION_ITEM_INT, or as MISSION_ITEM (float degrees) if `legacy`."""
    common = (
        target_system,
        target_component,
        item.seq,
        item.frame,
        item.command,
        int(item.current),
        int(item.autocontinue),
        item.param1,
        item.param2,
        item.param3,
        item.param4,
    )
    if legacy:
        return mavlink.MAVLink_mission_item_message(
            *common, item.lat_deg, item.lon_deg, item.alt_m, 0
        )
    return mavlink.MAVLink_mission_item_int_message(
        *common,
        _xy_to_int(item.lat_deg, item.frame),
        _xy_to_int(item.lon_deg, item.frame),
        item.alt_m,
        0,
    )
