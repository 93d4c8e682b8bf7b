"""The vehicle's health as SYS_STATUS carries it (MAV_SYS_STATUS_SENSOR_* bits).

What a ground station decides on: MAVSDK's `is_armable` is the PREARM_CHECK health bit,
its `is_global_position_ok` the GPS bit (present, enabled and healthy), and its examples
arm once global position and home are ok. So while the vehicle is disarmed both bits are
healthy only when `FlightAutopilot.ready_to_fly()` says arming would be accepted: a
client that waits for them arms on the first try (issue 17). Armed, the GPS bit is the
fix and the position estimate, as flown.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

M = mavlink
GYRO = M.MAV_SYS_STATUS_SENSOR_3D_GYRO
ACCEL = M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
MAG = M.MAV_SYS_STATUS_SENSOR_3D_MAG
BARO = M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
GPS = M.MAV_SYS_STATUS_SENSOR_GPS
AHRS = M.MAV_SYS_STATUS_AHRS
GEOFENCE = M.MAV_SYS_STATUS_GEOFENCE
PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
PRESENT = GYRO | ACCEL | MAG | BARO | GPS | AHRS | PREARM


def sensor_health(
    autopilot, *, calibrated: bool, attitude_ok: bool, gyro_ok: bool | None = None
) -> tuple[int, int]:
    """(present, health) bits for SYS_STATUS; `autopilot` is a `FlightAutopilot`;
    `gyro_ok` defaults to `calibrated`."""
    nav = autopilot.nav
    health = 0
    if calibrated:
        health |= ACCEL | BARO
    if calibrated if gyro_ok is None else gyro_ok:
        health |= GYRO
    if attitude_ok:
        health |= MAG | AHRS
    if autopilot.armed:
        if nav is not None and nav.gps_ok and nav.position_valid:
            health |= GPS
    elif not autopilot.ready_to_fly():
        health |= GPS | PREARM
    present = PRESENT
    if autopilot.p["FENCE_ENABLE"] >= 0.5:  # MAVProxy reports a breach when the fence bits are off
        present |= GEOFENCE
        if "geofence" not in autopilot.failsafes:
            health |= GEOFENCE
    return present, health
