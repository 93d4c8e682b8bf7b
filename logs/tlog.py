"""``quad-logs convert``: a MAVProxy / QGroundControl telemetry log (.tlog) to MCAP.

A tlog is a sequence of records, each an 8-byte big-endian timestamp (microseconds since
the Unix epoch, when the ground station received or sent the frame) followed by one raw
MAVLink 1 or 2 frame. Frames are decoded with pymavlink (ardupilotmega dialect, a
superset of common); a record that does not parse is skipped by looking for the next
plausible timestamp and frame start, and counted.

Every frame goes on the ``mavlink`` channel as it was (direction ``rx`` for the
vehicle's frames, ``tx`` for the others, e.g. the ground station's). The vehicle's
telemetry is also mapped onto our topics so that ``quad-logs report`` works on it:
ATTITUDE -> estimate/attitude, GLOBAL_POSITION_INT -> estimate/position (NED about home:
HOME_POSITION if the log has it, else the first position with its relative altitude),
GPS_RAW_INT -> sensors/gps, HEARTBEAT (+ EXTENDED_SYS_STATE) -> mode, STATUSTEXT and
MISSION_ITEM_REACHED -> event. Message times (``time_us``) are the tlog's timestamps.
The vehicle is the first system whose HEARTBEAT is not a ground station's (type 6) nor
an invalid autopilot's (8).

This module is the logs package's one adapter for MAVLink's scaled integers (1e-7 deg,
mm, cm, cm/s, cdeg).
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from core import bus
from core.errors import LogFileError
from core.geodesy import geodetic2ned, speed_course2ned
from logs.importing import (
    AUTOPILOT,
    attitude_reference,
    imu_payload,
    isa_altitude_m,
    position_reference,
)

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_LANDED_STATE_ON_GROUND = 1
UINT16_MAX = 65535
# ArduCopter custom modes as the companion uses them (companion/autopilot/state.py MODE_NUMBER)
ARDUCOPTER_MODES = {0: "standby", 3: "mission", 4: "guided", 5: "hold", 6: "return",
                    9: "land", 17: "hold"}  # fmt: skip
SEVERITIES = ("emergency", "alert", "critical", "error", "warning", "notice", "info", "debug")
_TIMESTAMP = struct.Struct(">Q")
_MAGIC = re.compile(rb"[\xfd\xfe]")
_GIVE_UP_BYTES = 1 << 16  # no frame in the first 64 KiB: not a tlog
_PLAUSIBLE_US = (946_684_800 * 10**6, 4_102_444_800 * 10**6)  # years 2000 to 2100


@dataclass(frozen=True)
class TlogRecord:
    time_us: int
    frame: bytes
    message: object  # a pymavlink message


@dataclass(frozen=True)
class ConvertResult:
    output: Path
    frames: int
    skipped_bytes: int
    vehicle_system_id: int | None
    topics: dict[str, int]  # messages written per topic


def _frame_length(data: bytes, at: int) -> int | None:
    """Length of the MAVLink frame starting at ``at``, or None if it cannot start one."""
    if at + 3 > len(data):
        return None
    magic = data[at]
    if magic == 0xFD:  # MAVLink 2: 10-byte header, payload, CRC, optional 13-byte signature
        signed = data[at + 2] & 0x01
        return 10 + data[at + 1] + 2 + (13 if signed else 0)
    if magic == 0xFE:  # MAVLink 1: 6-byte header
        return 6 + data[at + 1] + 2
    return None


def read_tlog(path: Path) -> tuple[list[TlogRecord], int]:
    """(records, skipped bytes) of a tlog; LogFileError if it holds no MAVLink frame."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise LogFileError(path, "no such file") from None
    except IsADirectoryError:
        raise LogFileError(path, "is a directory, not a telemetry log") from None
    except OSError as error:
        raise LogFileError(path, f"cannot read ({error.strerror})") from None
    if not data:
        raise LogFileError(path, "empty file (0 bytes)")
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    records: list[TlogRecord] = []
    skipped = 0
    at = 0
    while at + 8 < len(data):
        (time_us,) = _TIMESTAMP.unpack_from(data, at)
        length = _frame_length(data, at + 8)
        message = None
        if length is not None and _PLAUSIBLE_US[0] <= time_us <= _PLAUSIBLE_US[1]:
            frame = data[at + 8 : at + 8 + length]
            if len(frame) == length:
                try:
                    messages = parser.parse_buffer(frame) or []
                except (mavlink.MAVError, struct.error, ValueError, TypeError):
                    messages = []
                good = [m for m in messages if m.get_type() != "BAD_DATA"]
                if good:
                    message = good[0]
        if message is None:
            if not records and at > _GIVE_UP_BYTES:
                break
            nxt = _resync(data, at + 1)
            skipped += nxt - at
            at = nxt
            continue
        records.append(TlogRecord(int(time_us), bytes(frame), message))
        at += 8 + length
    skipped += max(0, len(data) - at)
    if not records:
        raise LogFileError(path, "not a telemetry log: no MAVLink frame after a timestamp")
    return records, skipped


def _resync(data: bytes, start: int) -> int:
    """The next offset that looks like a record: a plausible timestamp then a magic."""
    for match in _MAGIC.finditer(data, start + 8):
        at = match.start() - 8
        (time_us,) = _TIMESTAMP.unpack_from(data, at)
        if _PLAUSIBLE_US[0] <= time_us <= _PLAUSIBLE_US[1]:
            return at
    return len(data)


def _vehicle(records: list[TlogRecord]) -> tuple[int, int] | None:
    for r in records:
        m = r.message
        if m.get_type() == "HEARTBEAT" and m.type != MAV_TYPE_GCS:
            if m.autopilot != MAV_AUTOPILOT_INVALID:
                return m.get_srcSystem(), m.get_srcComponent()
    return None


def _home(records: list[TlogRecord], sysid: int) -> tuple[float, float, float] | None:
    for r in records:
        m = r.message
        if m.get_srcSystem() == sysid and m.get_type() == "HOME_POSITION":
            return m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3
    for r in records:
        m = r.message
        if m.get_srcSystem() == sysid and m.get_type() == "GLOBAL_POSITION_INT":
            if m.lat or m.lon:
                return m.lat * 1e-7, m.lon * 1e-7, (m.alt - m.relative_alt) * 1e-3
    return None


def mode_name(message) -> str:
    """Our mode name for a HEARTBEAT: the companion's names for ArduCopter custom modes,
    else pymavlink's name for the mode, lower case."""
    if message.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA and message.base_mode & 1:
        name = ARDUCOPTER_MODES.get(message.custom_mode)
        if name is not None:
            return name
    return str(mavutil.mode_string_v10(message)).lower()


def _quat_wxyz(roll_rad: float, pitch_rad: float, yaw_rad: float) -> list[float]:
    """Body -> NED quaternion [w, x, y, z] of ATTITUDE's angles (yaw, then pitch, then roll)."""
    x, y, z, w = Rotation.from_euler("ZYX", [yaw_rad, pitch_rad, roll_rad]).as_quat()
    return [float(w), float(x), float(y), float(z)]


class _Mapper:
    """MAVLink messages of the vehicle -> (topic, payload)."""

    def __init__(self, home) -> None:
        self.home = home
        self.landed: bool | None = None

    def __call__(self, m) -> tuple[str, dict] | None:
        kind = m.get_type()
        if kind == "ATTITUDE":
            roll, pitch, yaw = float(m.roll), float(m.pitch), float(m.yaw)
            return "estimate/attitude", {
                "estimator": "mavlink",
                "quat_wxyz": _quat_wxyz(roll, pitch, yaw),
                "euler_deg": [math.degrees(roll), math.degrees(pitch), math.degrees(yaw)],
                "rates_rad_s": [float(m.rollspeed), float(m.pitchspeed), float(m.yawspeed)],
                "gyro_bias_rad_s": None,
                "covariance_diag": None,
            }
        if kind == "GLOBAL_POSITION_INT":
            if self.home is None or not (m.lat or m.lon):
                return None
            lat, lon, alt = m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3
            n, e, d = geodetic2ned(lat, lon, alt, *self.home)
            return "estimate/position", {
                "pos_ned_m": [float(n), float(e), float(d)],
                "vel_ned_mps": [m.vx * 0.01, m.vy * 0.01, m.vz * 0.01],
                "lat_deg": lat,
                "lon_deg": lon,
                "alt_msl_m": alt,
                "covariance_diag": None,
                "position_valid": True,
                "innovation": None,
            }
        if kind == "GPS_RAW_INT":
            speed = None if m.vel == UINT16_MAX else m.vel * 0.01
            course = None if m.cog == UINT16_MAX else m.cog * 0.01
            vel = [0.0, 0.0, 0.0]
            if speed is not None and course is not None:
                vel = [float(v) for v in speed_course2ned(speed, course, 0.0)]
            h_acc = getattr(m, "h_acc", 0) or 0
            v_acc = getattr(m, "v_acc", 0) or 0
            eph = h_acc * 1e-3 if h_acc else (99.99 if m.eph == UINT16_MAX else m.eph * 0.01)
            epv = v_acc * 1e-3 if v_acc else (99.99 if m.epv == UINT16_MAX else m.epv * 0.01)
            return "sensors/gps", {
                "fix_type": int(m.fix_type),
                "lat_deg": m.lat * 1e-7,
                "lon_deg": m.lon * 1e-7,
                "alt_msl_m": m.alt * 1e-3,
                "vel_ned_mps": vel,
                "eph_m": eph,
                "epv_m": epv,
                "satellites_visible": 0 if m.satellites_visible == 255 else m.satellites_visible,
            }
        if kind == "EXTENDED_SYS_STATE":
            self.landed = m.landed_state == MAV_LANDED_STATE_ON_GROUND
            return None
        if kind == "HEARTBEAT":
            armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            landed = (not armed) if self.landed is None else self.landed
            return "mode", {"mode": mode_name(m), "armed": armed, "landed": landed}
        if kind == "STATUSTEXT":
            severity = SEVERITIES[m.severity] if 0 <= m.severity < 8 else "info"
            text = m.text.decode(errors="replace") if isinstance(m.text, bytes) else m.text
            return "event", {"severity": severity, "text": str(text).rstrip("\0"),
                             "source": "vehicle"}  # fmt: skip
        if kind == "MISSION_ITEM_REACHED":
            return "event", {"severity": "info", "text": f"reached item {m.seq}",
                             "source": "mavlink"}  # fmt: skip
        return None


IMU_MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "RAW_IMU", "SCALED_IMU2", "SCALED_IMU3")
_MG_TO_MPS2 = 9.80665e-3  # SCALED_IMU/RAW_IMU acceleration: milli-g
_BOOT_LIMIT_US = 10**15  # a time_usec below this counts from boot, above it is Unix time


def _boot_us(m) -> int | None:
    """The vehicle's own time of a message (microseconds since boot), where it has one."""
    if hasattr(m, "time_usec"):
        return int(m.time_usec) if 0 < m.time_usec < _BOOT_LIMIT_US else None
    if hasattr(m, "time_boot_ms"):
        return int(m.time_boot_ms) * 1000
    return None


def _imu(m) -> dict | None:
    """An IMU message as sensors/imu: SI units, body FRD (MAVLink's body frame)."""
    kind = m.get_type()
    if kind == "HIGHRES_IMU":  # m/s^2, rad/s, gauss
        mag = (m.xmag, m.ymag, m.zmag)
        return imu_payload((m.xgyro, m.ygyro, m.zgyro), (m.xacc, m.yacc, m.zacc),
                           mag if any(mag) else None)  # fmt: skip
    # RAW_IMU as ArduPilot sends it and SCALED_IMU*: mG, mrad/s, mgauss
    mag = (m.xmag * 1e-3, m.ymag * 1e-3, m.zmag * 1e-3)
    return imu_payload(
        (m.xgyro * 1e-3, m.ygyro * 1e-3, m.zgyro * 1e-3),
        (m.xacc * _MG_TO_MPS2, m.yacc * _MG_TO_MPS2, m.zacc * _MG_TO_MPS2),
        mag if any(mag) else None,
    )


def _reference(m, home) -> tuple[str, dict] | None:
    """The autopilot's estimate as the reference (ATTITUDE*, *_POSITION_*)."""
    kind = m.get_type()
    if kind == "ATTITUDE_QUATERNION":
        return "reference/attitude", attitude_reference(
            AUTOPILOT, "MAVLink ATTITUDE_QUATERNION", (m.q1, m.q2, m.q3, m.q4)
        )
    if kind == "ATTITUDE":
        q = _quat_wxyz(float(m.roll), float(m.pitch), float(m.yaw))
        return "reference/attitude", attitude_reference(AUTOPILOT, "MAVLink ATTITUDE", q)
    if kind == "LOCAL_POSITION_NED":
        return "reference/position", position_reference(
            AUTOPILOT, "MAVLink LOCAL_POSITION_NED", (m.x, m.y, m.z), (m.vx, m.vy, m.vz)
        )
    if kind == "GLOBAL_POSITION_INT" and home is not None and (m.lat or m.lon):
        lla = (m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)
        return "reference/position", position_reference(
            AUTOPILOT, "MAVLink GLOBAL_POSITION_INT", geodetic2ned(*lla, *home),
            (m.vx * 0.01, m.vy * 0.01, m.vz * 0.01), lla)  # fmt: skip
    if kind == "SCALED_PRESSURE":  # hPa, cdegC
        return "sensors/baro", {"pressure_hpa": float(m.press_abs),
                                "pressure_alt_m": isa_altitude_m(float(m.press_abs)),
                                "temperature_degc": m.temperature * 0.01}  # fmt: skip
    return None


def _choices(records: list[TlogRecord], sysid: int | None) -> tuple[str | None, str | None]:
    """The IMU message (the most frequent of IMU_MESSAGES) and the reference position
    message (LOCAL_POSITION_NED if the log has it) of the vehicle."""
    counts: dict[str, int] = {}
    for r in records:
        if r.message.get_srcSystem() == sysid:
            counts[r.message.get_type()] = counts.get(r.message.get_type(), 0) + 1
    imus = [k for k in IMU_MESSAGES if counts.get(k)]
    imu = max(imus, key=lambda k: counts[k]) if imus else None
    pos = "LOCAL_POSITION_NED" if counts.get("LOCAL_POSITION_NED") else "GLOBAL_POSITION_INT"
    return imu, pos


def import_tlog(source: Path, writer, *, partial: bool = False, progress=None) -> None:
    """Write the tlog ``source`` through ``writer`` (logs.importing.ImportWriter).

    Raw frames, estimate/*, sensors/gps, mode and event keep the tlog's timestamps (as
    before); the IMU (the most frequent of HIGHRES_IMU, SCALED_IMU*, RAW_IMU), the
    barometer (SCALED_PRESSURE) and the reference (ATTITUDE_QUATERNION or ATTITUDE,
    LOCAL_POSITION_NED or GLOBAL_POSITION_INT) are stamped with the vehicle's own time
    (time_usec / time_boot_ms) put onto the tlog's clock by one constant offset, the
    smallest tlog-minus-vehicle difference (the least delayed frame), so the sample
    intervals are the vehicle's, not the radio link's (the reader orders each topic by
    that time, so frames the link reordered fall back into place)."""
    del partial  # a tlog is read as far as it parses (damaged records are skipped)
    records, skipped = read_tlog(source)
    vehicle = _vehicle(records)
    sysid = vehicle[0] if vehicle else None
    writer.vehicle_id = str(sysid) if sysid is not None else "tlog"
    home = _home(records, sysid) if sysid is not None else None
    imu_kind, pos_kind = _choices(records, sysid)
    att_kind = (
        "ATTITUDE_QUATERNION"
        if any(r.message.get_type() == "ATTITUDE_QUATERNION" for r in records)
        else "ATTITUDE"
    )
    offsets = [r.time_us - b for r in records if r.message.get_srcSystem() == sysid
               and (b := _boot_us(r.message)) is not None]  # fmt: skip
    offset_us = min(offsets) if offsets else 0
    writer.result.skipped_bytes = skipped
    writer.result.notes.append(f"{len(records)} frames" + (f", skipped {skipped} bytes"
                                                           if skipped else ""))  # fmt: skip
    writer.meta(records[0].time_us, {"tlog": source.name, "vehicle_system_id": sysid},
                source="tlog")  # fmt: skip
    writer.file.add_metadata(
        "tlog",
        {"source": source.name, "frames": len(records), "skipped_bytes": skipped,
         "vehicle_system_id": sysid, "home": home, "imu": imu_kind,
         "vehicle_clock_offset_us": offset_us},
    )  # fmt: skip
    mapper = _Mapper(home)
    step = max(1, len(records) // 100)
    imu_seen: set[int] = set()  # a frame received twice is one sample
    for i, r in enumerate(records):
        m = r.message
        own = sysid is not None and m.get_srcSystem() == sysid
        writer.write("mavlink", r.time_us, bus.mavlink_frame_payload(
            frame=r.frame, direction="rx" if own else "tx", link=f"tlog:{source.name}",
            msg_name=m.get_type()))  # fmt: skip
        if own:
            mapped = mapper(m)
            if mapped is not None:
                writer.write(mapped[0], r.time_us, mapped[1])
            kind = m.get_type()
            boot = _boot_us(m)
            t_us = r.time_us if boot is None else boot + offset_us
            if kind == imu_kind and t_us not in imu_seen:
                imu_seen.add(t_us)
                writer.write("sensors/imu", t_us, _imu(m))
            elif kind in (att_kind, pos_kind, "SCALED_PRESSURE"):
                ref = _reference(m, home)
                if ref is not None:
                    writer.write(ref[0], t_us, ref[1])
        if progress is not None and i % step == 0:
            progress(i, len(records))


def convert_tlog(source: Path, output: Path, *, progress=None) -> ConvertResult:
    """Write the MCAP ``output`` from the tlog ``source`` (see the module docstring).
    LogFileError for a file that is not a tlog; ValueError if ``output`` exists."""
    from logs.importing import ImportWriter

    writer = ImportWriter(output, source=source, kind="tlog")
    try:
        import_tlog(Path(source), writer, progress=progress)
        result = writer.commit()
    except BaseException:
        writer.abandon()
        raise
    return ConvertResult(
        output=result.output,
        frames=result.topics.get("mavlink", 0),
        skipped_bytes=result.skipped_bytes,
        vehicle_system_id=int(writer.vehicle_id) if writer.vehicle_id.isdigit() else None,
        topics=result.topics,
    )


def write_tlog(path: Path, records: list[tuple[int, bytes]]) -> None:
    """A tlog from (time_us, frame) pairs, as MAVProxy writes one (for tests and tools)."""
    with open(path, "wb") as f:
        for time_us, frame in records:
            f.write(_TIMESTAMP.pack(int(time_us)) + bytes(frame))
