"""A minimal ArduPilot DataFlash (.bin) writer, for tests of the importer (no real .bin
is shipped).

A DataFlash log is a sequence of records ``A3 95 <type id> <fields>``, the fields packed
little-endian without padding. The first record is the FMT (type 128) that describes
FMT itself; every other type is described by an FMT record (Type, Length of the whole
record, Name char[4], Format char[16], Columns char[64]) before its first use. Format
characters as ArduPilot's AP_Logger (and pymavlink's DFReader) read them: b B h H i I f d
q Q as in struct, n/N/Z char[4]/[16]/[64], c/C int16/uint16 x100, e/E int32/uint32 x100,
L int32 latitude/longitude x1e7, M uint8 flight mode. ``record`` takes values in the
logged units and applies those scalings.
"""

from __future__ import annotations

import struct

STRUCT = {"b": "b", "B": "B", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f", "d": "d",
          "q": "q", "Q": "Q", "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H",
          "e": "i", "E": "I", "L": "i", "M": "B"}  # fmt: skip
SCALE = {"c": 100, "C": 100, "e": 100, "E": 100, "L": 1e7}
FMT_ID = 0x80


class DataFlashWriter:
    def __init__(self) -> None:
        self.data = bytearray()
        self.formats: dict[str, tuple[int, str]] = {}
        self.define(FMT_ID, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")

    def define(self, type_id: int, name: str, fmt: str, columns: str) -> None:
        """Write the FMT record of a message type."""
        self.formats[name] = (type_id, fmt)
        length = 3 + struct.calcsize("<" + "".join(STRUCT[c] for c in fmt))
        self.record("FMT", type_id, length, name, fmt, columns)

    def record(self, name: str, *values) -> None:
        type_id, fmt = self.formats[name]
        packed = []
        for c, v in zip(fmt, values, strict=True):
            if c in "nNZ":
                packed.append(v.encode() if isinstance(v, str) else v)
            elif c in SCALE:
                packed.append(round(v * SCALE[c]))
            else:
                packed.append(v)
        body = struct.pack("<" + "".join(STRUCT[c] for c in fmt), *packed)
        self.data += bytes((0xA3, 0x95, type_id)) + body

    def save(self, path) -> None:
        with open(path, "wb") as f:
            f.write(bytes(self.data))


def rest_then_turn_log(path, *, imu=True, seconds: float = 12.0) -> dict:
    """A small ArduCopter-like log: 100 Hz IMU at rest for 4 s, then a slow roll and yaw
    wave; 10 Hz MAG, BARO, ATT, RCOU; 5 Hz GPS and POS at a fixed point; MODE, MSG, EV.
    Returns the facts the log was written from (imu: (time_us, gyro, accel) rows)."""
    import math

    w = DataFlashWriter()
    w.define(129, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    w.define(130, "MAG", "QBhhh", "TimeUS,I,MagX,MagY,MagZ")
    w.define(131, "BARO", "QBffc", "TimeUS,I,Alt,Press,Temp")
    w.define(132, "GPS", "QBBIHBcLLefffB",
             "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,U")  # fmt: skip
    w.define(133, "ATT", "QccccCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw")
    w.define(134, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn")
    w.define(135, "MSG", "QZ", "TimeUS,Message")
    w.define(136, "RCOU", "QHHHH", "TimeUS,C1,C2,C3,C4")
    w.define(137, "POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt")
    w.define(138, "EV", "QB", "TimeUS,Id")
    lat, lon, alt = 47.397742, 8.545594, 488.0
    facts = {"imu": [], "gps": [], "lat": lat, "lon": lon, "alt": alt, "bias": (0.01, -0.02, 0.005)}
    w.record("MODE", 1000, 5, 5, 0)  # LOITER
    w.record("MSG", 1500, "ArduCopter V4.5.7")
    bx, by, bz = facts["bias"]
    for k in range(int(seconds * 100)):
        t = 2000 + k * 10_000
        ts = k * 0.01
        rate = 0.3 * math.sin(0.8 * (ts - 4.0)) if ts > 4.0 else 0.0  # rad/s roll and yaw
        gyro = (rate + bx, by, 0.5 * rate + bz)
        accel = (0.0, 0.0, -9.81)  # a test stream, not a consistent flight
        if imu:
            w.record("IMU", t, 0, *gyro, *accel)
            as_logged = struct.unpack("<6f", struct.pack("<6f", *gyro, *accel))  # float32
            facts["imu"].append((t, as_logged[:3], as_logged[3:]))
        if k % 10 == 0:
            w.record("MAG", t, 0, 200, 10, 400)
            w.record("BARO", t, 0, 0.0, 95000.0, 21.5)
            w.record("ATT", t, 0, 1.0, 0, -2.0, 0, 30.0)
            w.record("RCOU", t, 1500, 1510, 1520, 1530)
        if k % 20 == 0:
            w.record("GPS", t, 0, 3, 0, 2200, 12, 0.8, lat, lon, alt, 0.0, 0.0, 0.0, 1)
            facts["gps"].append(t)
            w.record("POS", t, lat, lon, alt + 0.2, 0.0, 0.0)
        if k == 300:
            w.record("EV", t, 10)  # armed
        if k == 400:
            w.record("EV", t, 28)  # not landed
    w.save(path)
    return facts
