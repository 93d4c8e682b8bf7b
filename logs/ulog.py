"""PX4 ULog -> the recorder's topics (read with pyulog); the one place for PX4's units.

PX4 logs SI units in body FRD and NED already (gyro rad/s, accelerometer m/s^2,
magnetometer gauss, quaternions [w, x, y, z] rotating FRD into NED), so this module
mostly picks topics and converts the exceptions:

- IMU: ``sensor_combined`` (gyro time ``timestamp``); magnetometer from
  ``vehicle_magnetometer`` (calibrated, body frame), else ``sensor_mag`` with the log's
  CAL_MAGn offsets and scale matrix (its rotation parameters are not applied), else the
  old ``sensor_combined.magnetometer_ga``; each IMU sample carries the latest
  magnetometer reading up to MAG_HOLD_S old (the companion's IMU message has one on
  every sample), null before it.
- Barometer: ``vehicle_air_data`` (baro_alt_meter, Pa), else ``sensor_baro`` (Pa, ISA
  altitude), else the old ``sensor_combined.baro_alt_meter``.
- GPS: ``vehicle_gps_position``, else ``sensor_gps``; latitude/longitude in degrees
  (older logs: 1e-7 deg integers and altitude in mm), eph/epv (m), s_variance_m_s as
  the speed accuracy, fix_type, satellites_used.
- ``distance_sensor`` (downward only, orientation 25) -> sensors/sonar;
  ``actuator_outputs`` outputs 1-4 (PWM microseconds) -> actuators (ms);
  ``vehicle_status`` (nav_state, arming_state) and ``vehicle_land_detected.landed`` ->
  mode; logged messages -> event.
- Reference ("autopilot estimate", PX4 EKF2): ``vehicle_attitude`` (timestamp_sample
  where logged), ``vehicle_local_position`` (NED about ref_lat/ref_lon/ref_alt, which
  also give its geodetic position when ``xy_global``), ``vehicle_global_position``.

Times are PX4's microseconds since boot. A ULog has no end marker: a file cut inside a
message is found by walking the message headers (uint16 size, uint8 type), and refused
unless ``partial``.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from core.errors import LogFileError, TruncatedLogError
from core.geodesy import ned2geodetic
from logs.importing import (
    AUTOPILOT,
    SEVERITIES,
    attitude_reference,
    imu_payload,
    isa_altitude_m,
    position_reference,
)

MAG_HOLD_S = 1.0
ORIENTATION_DOWNWARD = 25  # distance_sensor ROTATION_DOWNWARD_FACING
ARMING_STATE_ARMED = 2
# PX4 vehicle_status nav_state, as the PX4 flight modes are named
NAV_STATES = {0: "manual", 1: "altctl", 2: "posctl", 3: "auto_mission", 4: "auto_loiter",
              5: "auto_rtl", 10: "acro", 12: "descend", 13: "termination", 14: "offboard",
              15: "stab", 17: "auto_takeoff", 18: "auto_land", 19: "auto_follow_target",
              20: "auto_precland", 21: "orbit", 22: "auto_vtol_takeoff"}  # fmt: skip
_HEADER_BYTES = 16
_MESSAGE_HEAD = struct.Struct("<HB")


def ulog_cut(path: Path) -> tuple[int, int] | None:
    """(bytes readable, file size) if the file ends inside a message, else None."""
    data = Path(path).read_bytes()
    if len(data) < _HEADER_BYTES:  # inside the header: nothing reads
        return 0, len(data)
    at = _HEADER_BYTES
    while at + 3 <= len(data):
        size, _ = _MESSAGE_HEAD.unpack_from(data, at)
        if at + 3 + size > len(data):
            return at, len(data)
        at += 3 + size
    return (at, len(data)) if at != len(data) else None


def _topic(ulog, name: str, instance: int = 0):
    for d in ulog.data_list:
        if d.name == name and d.multi_id == instance and len(d.data["timestamp"]):
            return d.data
    return None


def _vec(data, *names) -> np.ndarray:
    return np.column_stack([np.asarray(data[n], dtype=float) for n in names])


def _sample_time(data) -> np.ndarray:
    t = data.get("timestamp_sample")
    return np.asarray(t if t is not None and np.all(t > 0) else data["timestamp"], dtype=np.int64)


def _magnetometer(ulog) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(time_us, (N, 3) gauss in body FRD, where from), or None without one."""
    d = _topic(ulog, "vehicle_magnetometer")
    if d is not None:
        names = [f"magnetometer_ga[{k}]" for k in range(3)]
        return _sample_time(d), _vec(d, *names), "vehicle_magnetometer"
    d = _topic(ulog, "sensor_mag")
    if d is not None:
        p = ulog.initial_parameters
        off = np.array([p.get(f"CAL_MAG0_{a}OFF", 0.0) for a in "XYZ"])
        sx, sy, sz = (p.get(f"CAL_MAG0_{a}SCALE", 1.0) for a in "XYZ")
        xy, xz, yz = (p.get(f"CAL_MAG0_{a}ODIAG", 0.0) for a in "XYZ")
        scale = np.array([[sx, xy, xz], [xy, sy, yz], [xz, yz, sz]])  # PX4's scale matrix
        raw = _vec(d, "x", "y", "z")
        return _sample_time(d), (raw - off) @ scale.T, "sensor_mag with CAL_MAG0"
    d = _topic(ulog, "sensor_combined")
    if "magnetometer_ga[0]" in d:
        names = [f"magnetometer_ga[{k}]" for k in range(3)]
        t = d["timestamp"] + d["magnetometer_timestamp_relative"].astype(np.int64)
        return t.astype(np.int64), _vec(d, *names), "sensor_combined.magnetometer_ga"
    return None


def _write_imu(ulog, writer, mag) -> int:
    d = _topic(ulog, "sensor_combined")
    if d is None:
        return 0
    t_us = np.asarray(d["timestamp"], dtype=np.int64)
    gyro = _vec(d, *(f"gyro_rad[{k}]" for k in range(3)))
    accel = _vec(d, *(f"accelerometer_m_s2[{k}]" for k in range(3)))
    held = None
    if mag is not None:
        m_t, m_v, _ = mag
        idx = np.searchsorted(m_t, t_us, side="right") - 1
        fresh = (idx >= 0) & ((t_us - m_t[np.maximum(idx, 0)]) <= MAG_HOLD_S * 1e6)
        held = [m_v[i] if ok else None for i, ok in zip(idx, fresh, strict=True)]
    for k in range(len(t_us)):
        writer.write("sensors/imu", t_us[k],
                     imu_payload(gyro[k], accel[k], None if held is None else held[k]))  # fmt: skip
    return len(t_us)


def _write_baro(ulog, writer) -> str | None:
    d = _topic(ulog, "vehicle_air_data")
    if d is not None:
        temp = d.get("ambient_temperature", d.get("baro_temp_celcius"))
        for k, t in enumerate(_sample_time(d)):
            writer.write("sensors/baro", t, {
                "pressure_hpa": float(d["baro_pressure_pa"][k]) * 0.01,
                "pressure_alt_m": float(d["baro_alt_meter"][k]),
                "temperature_degc": None if temp is None else float(temp[k])})  # fmt: skip
        return "vehicle_air_data"
    d = _topic(ulog, "sensor_baro")
    if d is not None:
        for k, t in enumerate(_sample_time(d)):
            hpa = float(d["pressure"][k]) * 0.01
            temp = float(d["temperature"][k])
            writer.write("sensors/baro", t, {"pressure_hpa": hpa, "temperature_degc": temp,
                                             "pressure_alt_m": isa_altitude_m(hpa)})  # fmt: skip
        return "sensor_baro"
    d = _topic(ulog, "sensor_combined")
    if d is not None and "baro_alt_meter" in d and np.ptp(d["baro_alt_meter"]) > 0:
        t = d["timestamp"] + d["baro_timestamp_relative"].astype(np.int64)
        for k in range(len(t)):
            alt = float(d["baro_alt_meter"][k])
            hpa = 1013.25 * (1 - alt / 44_330.77) ** (1 / 0.190263)
            writer.write("sensors/baro", t[k], {"pressure_hpa": hpa, "pressure_alt_m": alt,
                                                "temperature_degc": None})  # fmt: skip
        return "sensor_combined.baro_alt_meter"
    return None


def _write_gps(ulog, writer) -> str | None:
    for name in ("vehicle_gps_position", "sensor_gps"):
        d = _topic(ulog, name)
        if d is None:
            continue
        if "latitude_deg" in d:
            lat, lon, alt = d["latitude_deg"], d["longitude_deg"], d["altitude_msl_m"]
        else:  # older logs: 1e-7 deg and mm
            lat, lon, alt = d["lat"] * 1e-7, d["lon"] * 1e-7, d["alt"] * 1e-3
        sats = d.get("satellites_used", np.zeros(len(lat)))
        for k, t in enumerate(np.asarray(d["timestamp"], dtype=np.int64)):
            writer.write("sensors/gps", t, {
                "fix_type": int(d["fix_type"][k]),
                "lat_deg": float(lat[k]), "lon_deg": float(lon[k]), "alt_msl_m": float(alt[k]),
                "vel_ned_mps": [float(d[f"vel_{a}_m_s"][k]) for a in "ned"],
                "eph_m": max(0.0, float(d["eph"][k])), "epv_m": max(0.0, float(d["epv"][k])),
                "satellites_visible": int(sats[k]),
                "speed_acc_mps": float(d["s_variance_m_s"][k]),
            })  # fmt: skip
        return name
    return None


def _write_others(ulog, writer) -> None:
    d = _topic(ulog, "distance_sensor")
    if d is not None:
        for k, t in enumerate(np.asarray(d["timestamp"], dtype=np.int64)):
            if int(d.get("orientation", [ORIENTATION_DOWNWARD] * len(d["timestamp"]))[k]) != 25:
                continue
            r = float(d["current_distance"][k])
            ok = float(d["min_distance"][k]) <= r <= float(d["max_distance"][k])
            writer.write("sensors/sonar", t, {"distance_m": r if ok else None})
    d = _topic(ulog, "actuator_outputs")
    if d is not None:
        for k, t in enumerate(np.asarray(d["timestamp"], dtype=np.int64)):
            pulse_ms = [float(d[f"output[{i}]"][k]) * 1e-3 for i in range(4)]  # us -> ms
            writer.write("actuators", t, {"pulse_ms": pulse_ms})
    status, land = _topic(ulog, "vehicle_status"), _topic(ulog, "vehicle_land_detected")
    changes: list[tuple[int, str, object]] = []
    if status is not None:
        for k, t in enumerate(status["timestamp"]):
            nav = int(status["nav_state"][k])
            armed = int(status["arming_state"][k]) == ARMING_STATE_ARMED
            changes.append((int(t), "status", (NAV_STATES.get(nav, f"nav_state {nav}"), armed)))
    if land is not None:
        for k, t in enumerate(land["timestamp"]):
            changes.append((int(t), "landed", bool(land["landed"][k])))
    mode, armed, landed, last = "unknown", False, True, None
    for t, what, value in sorted(changes, key=lambda c: c[0]):
        if what == "status":
            mode, armed = value
        else:
            landed = value
        if (mode, armed, landed) != last:
            last = (mode, armed, landed)
            writer.write("mode", t, {"mode": mode, "armed": armed, "landed": landed})
    for m in ulog.logged_messages:
        level = m.log_level - ord("0") if m.log_level >= ord("0") else m.log_level
        severity = SEVERITIES[min(max(level, 0), 7)]
        event = {"severity": severity, "text": m.message.strip(), "source": "px4"}
        writer.write("event", m.timestamp, event)


def _write_reference(ulog, writer) -> list[str]:
    found = []
    d = _topic(ulog, "vehicle_attitude")
    if d is not None:
        q = _vec(d, *(f"q[{k}]" for k in range(4)))
        for k, t in enumerate(_sample_time(d)):
            writer.write("reference/attitude", t,
                         attitude_reference(AUTOPILOT, "PX4 vehicle_attitude", q[k]))  # fmt: skip
        found.append("vehicle_attitude")
    d = _topic(ulog, "vehicle_global_position")
    if d is not None:
        for k, t in enumerate(_sample_time(d)):
            lla = (float(d["lat"][k]), float(d["lon"][k]), float(d["alt"][k]))
            vel = [float(d[f"vel_{a}"][k]) for a in "ned"] if "vel_n" in d else None
            writer.write("reference/position", t, position_reference(
                AUTOPILOT, "PX4 vehicle_global_position", (0.0, 0.0, 0.0), vel, lla))  # fmt: skip
        found.append("vehicle_global_position")
        return found
    d = _topic(ulog, "vehicle_local_position")
    if d is not None:
        glob = d.get("xy_global")
        for k, t in enumerate(_sample_time(d)):
            ned = (float(d["x"][k]), float(d["y"][k]), float(d["z"][k]))
            lla = None
            if glob is not None and glob[k]:
                origin = (float(d["ref_lat"][k]), float(d["ref_lon"][k]), float(d["ref_alt"][k]))
                lla = tuple(float(v) for v in ned2geodetic(*ned, *origin))
            vel = (float(d["vx"][k]), float(d["vy"][k]), float(d["vz"][k]))
            writer.write("reference/position", t, position_reference(
                AUTOPILOT, "PX4 vehicle_local_position", ned, vel, lla))  # fmt: skip
        found.append("vehicle_local_position")
    return found


def import_ulog(source: Path, writer, *, partial: bool = False, progress=None) -> None:
    """Write the ULog ``source`` through ``writer`` (see the module docstring)."""
    from pyulog import ULog

    cut = ulog_cut(source)
    if cut is not None and not partial:
        where = f"a message at byte {cut[0]} of {cut[1]}" if cut[0] else "its 16-byte header"
        raise TruncatedLogError(source, f"truncated ULog: it ends inside {where}; --partial "
                                "converts what reads")  # fmt: skip
    try:
        ulog = ULog(str(source))
    except Exception as error:  # pyulog raises assorted errors on a damaged header
        raise LogFileError(
            source, f"not a readable ULog ({type(error).__name__}: {error})"
        ) from None
    if progress is not None:
        progress(1, 4)
    if _topic(ulog, "sensor_combined") is None:
        raise LogFileError(source, "no IMU samples (no sensor_combined) in this ULog")
    writer.meta(int(ulog.start_timestamp), {"ulog": source.name,
                                            "px4_version": ulog.msg_info_dict.get("ver_sw", "")},
                source="px4")  # fmt: skip
    mag = _magnetometer(ulog)
    n_imu = _write_imu(ulog, writer, mag)
    if progress is not None:
        progress(2, 4)
    baro, gps = _write_baro(ulog, writer), _write_gps(ulog, writer)
    _write_others(ulog, writer)
    refs = _write_reference(ulog, writer)
    if progress is not None:
        progress(4, 4)
    notes = writer.result.notes
    notes.append(f"{n_imu} IMU samples (sensor_combined), magnetometer "
                 f"{mag[2] if mag else 'none'}, barometer {baro or 'none'}, GPS {gps or 'none'}, "
                 f"reference {', '.join(refs) or 'none'}")  # fmt: skip
    if cut is not None:
        writer.result.complete = False
        notes.append(f"truncated: converted the first {cut[0]} of {cut[1]} bytes")
    if ulog.file_corruption:
        notes.append("pyulog found corrupt data and skipped it")
