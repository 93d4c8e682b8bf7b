"""The companion's telemetry messages: a `VehicleStatus` as HEARTBEAT, SYS_STATUS, ...

A `VehicleStatus` (radians, degrees, metres, m/s) becomes HEARTBEAT, SYS_STATUS, ATTITUDE,
... The scaling to 1e-7 degrees, millimetres, cm/s and centidegrees is `core.mavlink`'s.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.interfaces import VehicleStatus
from core.geodesy import geodetic2ned
from core.mavlink import INT16_MAX, INT32_MAX, UINT16_MAX, cdeg_0_36000, clip, deg_to_e7, scaled_int

MAV_TYPE_QUADROTOR = mavlink.MAV_TYPE_QUADROTOR
MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MAV_BATTERY_FUNCTION_ALL = mavlink.MAV_BATTERY_FUNCTION_ALL
MAV_BATTERY_TYPE_LIPO = mavlink.MAV_BATTERY_TYPE_LIPO


def heartbeat(s: VehicleStatus) -> mavlink.MAVLink_message:
    base_mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
    return mavlink.MAVLink_heartbeat_message(
        MAV_TYPE_QUADROTOR,
        MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode,
        s.custom_mode,
        s.system_status,
        3,  # MAVLink version
    )


def sys_status(s: VehicleStatus) -> mavlink.MAVLink_message:
    present = s.sensors_present & 0xFFFFFFFF
    return mavlink.MAVLink_sys_status_message(
        present,
        present,
        s.sensors_health & 0xFFFFFFFF,
        0,
        scaled_int(s.battery_voltage_v, 1000.0, 0, UINT16_MAX - 1, UINT16_MAX),  # mV
        scaled_int(s.battery_current_a, 100.0, -1, INT16_MAX, -1),  # cA
        clip(int(s.battery_remaining_pct), -1, 100),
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
        scaled_int(s.alt_msl_m, 1000.0, -INT32_MAX, INT32_MAX, 0),  # mm
        scaled_int(s.rel_alt_m, 1000.0, -INT32_MAX, INT32_MAX, 0),  # mm
        scaled_int(vn, 100.0, *cms),
        scaled_int(ve, 100.0, *cms),
        scaled_int(vd, 100.0, *cms),  # cm/s
        cdeg_0_36000(math.degrees(s.yaw_rad)),
    )


def local_position_ned(s: VehicleStatus) -> mavlink.MAVLink_message:
    x, y, z = s.pos_ned_m
    vx, vy, vz = s.vel_ned_mps
    return mavlink.MAVLink_local_position_ned_message(s.time_boot_ms, x, y, z, vx, vy, vz)


def gps_raw_int(s: VehicleStatus) -> mavlink.MAVLink_message:
    # eph/epv carry the accuracy in cm, as HIL_GPS does (docs/INTEROP.md); h_acc/v_acc in mm.
    return mavlink.MAVLink_gps_raw_int_message(
        s.time_boot_ms * 1000,
        s.gps_fix_type,
        deg_to_e7(s.gps_lat_deg),
        deg_to_e7(s.gps_lon_deg),
        scaled_int(s.gps_alt_msl_m, 1000.0, -INT32_MAX, INT32_MAX, 0),
        scaled_int(s.gps_eph_m, 100.0, 0, UINT16_MAX - 1, UINT16_MAX),
        scaled_int(s.gps_epv_m, 100.0, 0, UINT16_MAX - 1, UINT16_MAX),
        scaled_int(s.gps_speed_mps, 100.0, 0, UINT16_MAX - 1, UINT16_MAX),
        cdeg_0_36000(s.gps_course_deg),
        clip(s.gps_satellites, 0, 254),
        0,
        scaled_int(s.gps_eph_m, 1000.0, 0, 2**32 - 1, 0),
        scaled_int(s.gps_epv_m, 1000.0, 0, 2**32 - 1, 0),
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
        scaled_int(alt0, 1000.0, -INT32_MAX, INT32_MAX, 0),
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
    voltages = [scaled_int(s.battery_voltage_v, 1000.0, 0, UINT16_MAX - 1, UINT16_MAX)]
    voltages += [UINT16_MAX] * 9
    return mavlink.MAVLink_battery_status_message(
        0,
        MAV_BATTERY_FUNCTION_ALL,
        MAV_BATTERY_TYPE_LIPO,
        INT16_MAX,
        voltages,
        scaled_int(s.battery_current_a, 100.0, -1, INT16_MAX, -1),
        -1,
        -1,
        clip(int(s.battery_remaining_pct), -1, 100),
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
        clip(seq, 0, UINT16_MAX),
        clip(s.mission_total, 0, UINT16_MAX),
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
