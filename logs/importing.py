"""``quad-logs convert``: any supported log to MCAP, the input recognised by its content.

| input | recognised by | module |
|---|---|---|
| PX4 ULog | the bytes ``ULog`` 01 12 35 at the start | logs/ulog.py |
| ArduPilot DataFlash ``.bin`` | a record head A3 95 80 (the first FMT) | logs/dataflash.py |
| MAVLink telemetry log ``.tlog`` | a plausible timestamp, then a MAVLink frame | logs/tlog.py |
| qdr trajectory folder | ``IMU_1.csv`` and ``GT.csv`` | logs/datasets.py |
| EuRoC MAV folder | ``mav0/imu0/data.csv`` | logs/datasets.py |

Each importer converts units and frames in one place and writes the recorder's topics
and schemas (``sensors/imu``, ``sensors/gps``, ``sensors/baro``, ``sensors/sonar``,
``actuators``, ``mode``, ``event``), plus the log's reference on ``reference/attitude``
and ``reference/position`` with ``kind`` "autopilot estimate" or "ground truth". Message
times (``time_us``, and the MCAP log time) are the log's own sensor clock.

The output is written beside ``OUT`` under a temporary name and renamed when complete,
so a failure leaves no half-written ``OUT``.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from scipy.spatial.transform import Rotation

from core import bus, schemas
from core.errors import LogFileError, StorageError
from logs import foxglove
from logs.flight_file import FlightFile, SchemaSpec, foxglove_spec

ULOG_MAGIC = b"ULog\x01\x12\x35"
DATAFLASH_HEAD = b"\xa3\x95\x80"  # record head (A3 95) of the first record, an FMT (128)
MCAP_MAGIC = b"\x89MCAP"
AUTOPILOT, GROUND_TRUTH = schemas.REFERENCE_KINDS
VEHICLE_ID = "imported"
SEVERITIES = ("emergency", "alert", "critical", "error", "warning", "notice", "info", "debug")


def detect(path: Path) -> str:
    """The kind of ``path``: "ulog", "dataflash", "tlog", "qdr" or "euroc";
    LogFileError naming what it is instead."""
    path = Path(path)
    if path.is_dir():
        if (path / "mav0" / "imu0").is_dir() or (path / "imu0" / "data.csv").is_file():
            return "euroc"
        if (path / "IMU_1.csv").exists() or (path / "GT.csv").exists():
            return "qdr"
        raise LogFileError(path, "a folder, but neither a qdr path (IMU_1.csv, GT.csv) nor "
                           "EuRoC MAV (mav0/imu0/data.csv)")  # fmt: skip
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except FileNotFoundError:
        raise LogFileError(path, "no such file") from None
    except OSError as error:
        raise LogFileError(path, f"cannot read ({error.strerror})") from None
    if not head:
        raise LogFileError(path, "empty file (0 bytes)")
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_HEAD):
        return "dataflash"
    if head.startswith(MCAP_MAGIC):
        raise LogFileError(path, "already an MCAP file (review it as it is)")
    if len(head) >= 9 and head[8] in (0xFD, 0xFE):
        return "tlog"
    raise LogFileError(
        path, "not a log this tool reads (not PX4 ULog, ArduPilot DataFlash, MAVLink tlog, "
        "MCAP, or a qdr / EuRoC folder)"
    )  # fmt: skip


@dataclass
class ImportResult:
    output: Path
    kind: str
    topics: dict[str, int] = field(default_factory=dict)  # messages written per topic
    notes: list[str] = field(default_factory=list)  # what the user should know (lag, cut)
    complete: bool = True  # False: --partial converted a damaged file as far as it read
    skipped_bytes: int = 0  # bytes of the input that did not parse


class ImportWriter:
    """The MCAP being written by an importer: the recorder's schemas, Foxglove channels,
    written under a temporary name until ``commit``."""

    def __init__(self, output: Path, *, source: Path, kind: str) -> None:
        self.output = Path(output)
        if self.output.exists():
            raise ValueError(f"{self.output} exists; remove it or choose another output")
        try:
            self.output.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise StorageError(self.output, error) from error
        self._tmp = self.output.with_name(f".{self.output.name}.{os.getpid()}.part")
        self.file = FlightFile(path=self._tmp, vehicle_id=VEHICLE_ID)
        self.result = ImportResult(output=self.output, kind=kind)
        self._specs = {
            t.topic: SchemaSpec(name=t.schema_id, data=t.json_schema_bytes())
            for t in schemas.TOPICS.values()
        }
        self._fox = foxglove.FoxgloveDeriver(min_interval_ns=20_000_000)  # 50 Hz
        self._fox_specs = {name: foxglove_spec(name) for name in foxglove.FOXGLOVE_TYPES}
        self.source = Path(source)
        self.vehicle_id = VEHICLE_ID  # an importer may name the vehicle before writing

    def write(self, topic: str, time_us: int, payload: dict) -> None:
        time_us = int(time_us)
        spec = self._specs[topic]
        key = f"{bus.KEY_PREFIX}/{self.vehicle_id}/{topic}"
        data = bus.encode_message(spec.name, time_us, payload)
        self.file.write(key, spec, data, time_us * 1000)
        counts = self.result.topics
        counts[topic] = counts.get(topic, 0) + 1
        for derived in self._fox.derive(topic, {"time_us": time_us, **payload}, time_us * 1000):
            spec = self._fox_specs[derived.schema_name]
            self.file.write(derived.topic, spec, derived.message.encode(), time_us * 1000)

    def meta(self, time_us: int, parameters: dict, *, source: str | None = None) -> None:
        values = {"source": source or f"quad-logs convert ({self.result.kind})",
                  "software_version": "quad-logs convert", "parameters": parameters}  # fmt: skip
        self.write("meta", time_us, values)
        self.file.add_metadata(f"meta/{values['source']}", values)  # as the recorder does

    def commit(self) -> ImportResult:
        self.file.close()
        try:
            os.replace(self._tmp, self.output)
        except OSError as error:
            raise StorageError(self.output, error) from error
        return self.result

    def abandon(self) -> None:
        with contextlib.suppress(OSError):
            self.file.close()
        with contextlib.suppress(OSError):
            self._tmp.unlink()


def imu_payload(gyro_rad_s, accel_mps2, mag_gauss=None) -> dict:
    return {
        "gyro_rad_s": [float(v) for v in gyro_rad_s],
        "accel_mps2": [float(v) for v in accel_mps2],
        "mag_gauss": None if mag_gauss is None else [float(v) for v in mag_gauss],
    }


def attitude_reference(kind: str, source: str, quat_wxyz) -> dict:
    """A reference/attitude payload from a quaternion (body FRD -> NED), w >= 0."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0:
        n = -n
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))  # (3.12), inverted
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return {
        "kind": kind,
        "source": source,
        "quat_wxyz": [w, x, y, z],
        "euler_deg": [math.degrees(roll), math.degrees(pitch), math.degrees(yaw)],
    }


def quat_from_euler_deg(roll_deg: float, pitch_deg: float, yaw_deg: float) -> tuple:
    """[w, x, y, z] of q_z(yaw) q_y(pitch) q_x(roll) (3.12, 3.13), body FRD -> NED."""
    x, y, z, w = Rotation.from_euler("ZYX", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_quat()
    return (float(w), float(x), float(y), float(z))


def position_reference(kind, source, pos_ned_m, vel_ned_mps=None, lla=None) -> dict:
    lat, lon, alt = lla if lla is not None else (None, None, None)
    return {
        "kind": kind,
        "source": source,
        "pos_ned_m": [float(v) for v in pos_ned_m],
        "vel_ned_mps": None if vel_ned_mps is None else [float(v) for v in vel_ned_mps],
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_msl_m": alt,
    }


def isa_altitude_m(pressure_hpa: float) -> float:
    """Pressure altitude of the standard atmosphere (ISA troposphere, 1013.25 hPa)."""
    return 44_330.77 * (1.0 - (pressure_hpa / 1013.25) ** 0.190263)


def convert(
    source: Path,
    output: Path,
    *,
    partial: bool = False,
    imu_rotation_deg: tuple[float, float, float] | None = None,
    progress=None,
) -> ImportResult:
    """Convert ``source`` (any kind of :func:`detect`) to the MCAP ``output``.
    LogFileError for an unreadable or unsupported input (nothing is left at ``output``);
    ValueError if ``output`` exists or an option does not apply."""
    source = Path(source)
    kind = detect(source)
    if imu_rotation_deg is not None and kind not in ("qdr", "euroc"):
        raise ValueError(f"--imu-rotation applies to dataset folders, not a {kind} file")
    if kind == "tlog":
        from logs.tlog import import_tlog as run
    elif kind == "ulog":
        from logs.ulog import import_ulog as run
    elif kind == "dataflash":
        from logs.dataflash import import_dataflash as run
    else:
        from logs.datasets import import_dataset as run
    writer = ImportWriter(output, source=source, kind=kind)
    try:
        if kind in ("qdr", "euroc"):
            run(source, writer, partial=partial, imu_rotation_deg=imu_rotation_deg)
        else:
            run(source, writer, partial=partial, progress=progress)
        if kind != "tlog" and not writer.result.topics.get("sensors/imu"):
            raise LogFileError(source, f"no IMU samples in this {kind} log: nothing to replay")
        return writer.commit()
    except BaseException:
        writer.abandon()
        raise
