"""ArduPilot DataFlash ``.bin`` -> the recorder's topics (pymavlink's DFReader); the one
place for ArduPilot's log units.

DFReader applies the format's scalings (``c``/``C``/``e``/``E`` x0.01, ``L`` 1e-7 deg),
so the fields arrive in ArduPilot's logged units. ArduPilot's body frame is FRD and its
earth frame NED, as ours:
- IMU (instance 0; older logs: IMU): GyrX/Y/Z rad/s, AccX/Y/Z m/s^2 (about -9.8 on z at
  rest); MAG (instance 0): MagX/Y/Z milligauss, offsets applied -> gauss, carried on
  each IMU sample up to MAG_HOLD_S old; BARO (instance 0): Press Pa -> hPa, the ISA
  pressure altitude (Alt is relative to the ground at boot), Temp degC.
- GPS (instance 0): Status (the MAVLink fix types), Lat/Lng deg, Alt m, Spd m/s, GCrs
  deg, VZ m/s, NSats; accuracies from GPA (HAcc, VAcc, SAcc m, m/s) where logged,
  else HDop as eph (as a tlog's GPS_RAW_INT is read) and 2 HDop as epv.
- RCOU C1-C4 (PWM us) -> actuators (ms); MODE (ArduCopter mode numbers, pymavlink's
  names, lower case) with the arming and landing events EV 10/11 (armed/disarmed) and
  18/28 (land complete / not landed) -> mode; MSG -> event.
- Reference ("autopilot estimate", ArduPilot EKF3/EKF2): ATT Roll/Pitch/Yaw deg ->
  reference/attitude; POS Lat/Lng/Alt -> reference/position (NED about its first
  position), else XKF1 (core 0) PN/PE/PD and VN/VE/VD about the EKF origin.
Times are TimeUS, microseconds since boot. A file cut inside a record (a log copied
while written, a crash) is found by walking the records and refused unless ``partial``.
"""

from __future__ import annotations

import struct
from pathlib import Path

from core.errors import LogFileError, TruncatedLogError
from core.geodesy import geodetic2ned, speed_course2ned
from logs.importing import (
    AUTOPILOT,
    SEVERITIES,
    attitude_reference,
    imu_payload,
    isa_altitude_m,
    position_reference,
    quat_from_euler_deg,
)

MAG_HOLD_S = 1.0
FMT_ID, FMT_LENGTH = 0x80, 89
EV_ARMED, EV_DISARMED, EV_LAND_COMPLETE, EV_NOT_LANDED = 10, 11, 18, 28
TYPES = ["IMU", "MAG", "BARO", "GPS", "GPA", "RCOU", "MODE", "MSG", "EV", "ATT", "POS", "XKF1"]


def dataflash_cut(path: Path) -> tuple[int, int] | None:
    """(bytes readable, file size) if the file ends inside a record, else None. Records
    are A3 95 <type> <payload>, the payload length given by the type's FMT record."""
    data = Path(path).read_bytes()
    lengths = {FMT_ID: FMT_LENGTH}
    at = 0
    while at + 3 <= len(data):
        if data[at] != 0xA3 or data[at + 1] != 0x95 or data[at + 2] not in lengths:
            nxt = data.find(b"\xa3\x95", at + 1)  # garbage: DFReader skips it too
            if nxt < 0:
                return None
            at = nxt
            continue
        length = lengths[data[at + 2]]
        if at + length > len(data):
            return at, len(data)
        if data[at + 2] == FMT_ID:
            lengths[data[at + 3]] = data[at + 4]
        at += length
    return None if at == len(data) else (at, len(data))


def _instance0(m) -> bool:
    return getattr(m, "I", 0) == 0 and getattr(m, "C", 0) == 0


def import_dataflash(source: Path, writer, *, partial: bool = False, progress=None) -> None:
    """Write the DataFlash log ``source`` through ``writer`` (see the module docstring)."""
    from pymavlink import DFReader, mavutil

    cut = dataflash_cut(source)
    if cut is not None and not partial:
        raise TruncatedLogError(
            source,
            f"truncated DataFlash log: it ends inside a record "
            f"at byte {cut[0]} of {cut[1]}; --partial converts what reads",
        )
    try:
        log = DFReader.DFReader_binary(str(source))
    except (struct.error, ValueError, IndexError, KeyError, OSError) as error:
        raise LogFileError(source, f"not a readable DataFlash log ({error})") from None
    messages = []
    while True:
        try:
            m = log.recv_match(type=TYPES)
        except (struct.error, ValueError, IndexError, KeyError) as error:
            if not partial:
                raise LogFileError(source, f"a damaged record ({error}); --partial converts "
                                   "what reads") from None  # fmt: skip
            break
        if m is None:
            break
        if m.get_type() != "BAD_DATA" and hasattr(m, "TimeUS"):
            messages.append(m)
    if not any(m.get_type() == "IMU" for m in messages):
        raise LogFileError(source, "no IMU samples (no IMU records) in this DataFlash log")
    messages.sort(key=lambda m: m.TimeUS)
    writer.meta(int(messages[0].TimeUS), {"dataflash": source.name}, source="ardupilot")
    gpa = {}  # GPS accuracies by time
    mag, mag_us = None, -(10**12)
    mode, armed, landed, last_mode = "unknown", False, True, None
    origin = None
    counts: dict[str, int] = {}
    has_pos = any(m.get_type() == "POS" for m in messages)
    for m in messages:
        kind, t = m.get_type(), int(m.TimeUS)
        counts[kind] = counts.get(kind, 0) + 1
        if kind == "MAG" and _instance0(m):
            mag, mag_us = (m.MagX * 1e-3, m.MagY * 1e-3, m.MagZ * 1e-3), t
        elif kind == "IMU" and _instance0(m):
            held = mag if t - mag_us <= MAG_HOLD_S * 1e6 else None
            writer.write("sensors/imu", t, imu_payload((m.GyrX, m.GyrY, m.GyrZ),
                                                       (m.AccX, m.AccY, m.AccZ), held))  # fmt: skip
        elif kind == "BARO" and _instance0(m):
            hpa = m.Press * 0.01
            writer.write("sensors/baro", t, {"pressure_hpa": hpa, "temperature_degc": m.Temp,
                                             "pressure_alt_m": isa_altitude_m(hpa)})  # fmt: skip
        elif kind == "GPA" and _instance0(m):
            gpa = {"eph_m": m.HAcc, "epv_m": m.VAcc, "speed_acc_mps": m.SAcc}
        elif kind == "GPS" and _instance0(m):
            vn, ve, _ = (float(v) for v in speed_course2ned(m.Spd, m.GCrs, 0.0))
            writer.write("sensors/gps", t, {
                "fix_type": int(m.Status), "lat_deg": m.Lat, "lon_deg": m.Lng,
                "alt_msl_m": m.Alt, "vel_ned_mps": [vn, ve, float(m.VZ)],
                "eph_m": gpa.get("eph_m", m.HDop), "epv_m": gpa.get("epv_m", 2 * m.HDop),
                "satellites_visible": int(m.NSats), "speed_acc_mps": gpa.get("speed_acc_mps"),
            })  # fmt: skip
        elif kind == "RCOU":
            writer.write("actuators", t, {"pulse_ms": [getattr(m, f"C{i}") * 1e-3
                                                       for i in range(1, 5)]})  # fmt: skip
        elif kind in ("MODE", "EV"):
            if kind == "MODE":
                number = int(getattr(m, "ModeNum", m.Mode))
                mode = str(mavutil.mode_mapping_acm.get(number, f"mode {number}")).lower()
            else:
                armed = {EV_ARMED: True, EV_DISARMED: False}.get(m.Id, armed)
                landed = {EV_LAND_COMPLETE: True, EV_NOT_LANDED: False}.get(m.Id, landed)
            if (mode, armed, landed) != last_mode:
                last_mode = (mode, armed, landed)
                writer.write("mode", t, {"mode": mode, "armed": armed, "landed": landed})
        elif kind == "MSG":
            writer.write("event", t, {"severity": SEVERITIES[6], "text": str(m.Message),
                                      "source": "ardupilot"})  # fmt: skip
        elif kind == "ATT":
            q = quat_from_euler_deg(m.Roll, m.Pitch, m.Yaw)
            writer.write("reference/attitude", t,
                         attitude_reference(AUTOPILOT, "ArduPilot ATT", q))  # fmt: skip
        elif kind == "POS":
            lla = (float(m.Lat), float(m.Lng), float(m.Alt))
            origin = origin or lla
            writer.write("reference/position", t, position_reference(
                AUTOPILOT, "ArduPilot POS", geodetic2ned(*lla, *origin), None, lla))  # fmt: skip
        elif kind == "XKF1" and not has_pos and _instance0(m):
            writer.write("reference/position", t, position_reference(
                AUTOPILOT, "ArduPilot XKF1", (m.PN, m.PE, m.PD), (m.VN, m.VE, m.VD)))  # fmt: skip
    notes = writer.result.notes
    notes.append(", ".join(f"{k} {counts[k]}" for k in TYPES if counts.get(k)) + " records")
    if cut is not None:
        writer.result.complete = False
        notes.append(f"truncated: converted the first {cut[0]} of {cut[1]} bytes")
    if progress is not None:
        progress(1, 1)
