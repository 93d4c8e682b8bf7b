"""The one adapter between MAVLink's scaled integers and the project's SI units.

Degrees * 1e7 -> degrees, millimetres -> metres, cm/s -> m/s, centidegrees -> degrees,
millivolts -> volts, COMMAND_INT's x/y (1e-7 degrees in global frames, 1e-4 m in local
ones), mission items in both encodings (MISSION_ITEM_INT and the legacy float MISSION_ITEM)
to and from `core.mission.model.MissionItem`. Nothing else in the project scales MAVLink
values. Enumerations come from pymavlink's generated constants (`mavlink.MAV_*`).

Unknown values use MAVLink's markers: UINT16_MAX for an unknown heading or course, -1 for
an unknown current or charge, INT32_MAX for "x/y not set".
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from core.errors import MissionFileError
from core.mission.model import FRAME_GLOBAL, NAV_WAYPOINT, Home, MissionItem

INT32_MAX = 2**31 - 1
UINT16_MAX = 65535
INT16_MAX = 32767

# Frames whose x/y are latitude/longitude (1e-7 degrees in the *_INT messages).
GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
# Frames whose x/y are metres (1e-4 m in COMMAND_INT and MISSION_ITEM_INT).
LOCAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_ENU,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)


# -- scalars -------------------------------------------------------------------------
def deg_to_e7(deg: float) -> int:
    """Degrees -> int32 degrees * 1e7, clipped; NaN or infinity (an unused field) -> 0."""
    return clip(round(deg * 1e7), -INT32_MAX, INT32_MAX) if math.isfinite(deg) else 0


def e7_to_deg(value: int) -> float:
    return value / 1e7


def mm_to_m(value: int) -> float:
    return value * 1e-3


def cm_to_m(value: int) -> float:
    """Centimetres -> metres, and cm/s -> m/s."""
    return value * 0.01


def cdeg_to_deg(value: int) -> float | None:
    """Centidegrees -> degrees; None for UINT16_MAX, MAVLink's "unknown" heading or course."""
    return None if value == UINT16_MAX else value * 0.01


def clip(value: int, lo: int, hi: int) -> int:
    return lo if value < lo else hi if value > hi else value


def scaled_int(value: float, scale: float, lo: int, hi: int, unknown: int) -> int:
    """round(value * scale) clipped to [lo, hi]; `unknown` for NaN or infinity."""
    if not math.isfinite(value):
        return unknown
    return clip(round(value * scale), lo, hi)


def cdeg_0_36000(angle_deg: float) -> int:
    """An angle as centidegrees 0..35999, UINT16_MAX if unknown."""
    if not math.isfinite(angle_deg):
        return UINT16_MAX
    return round(angle_deg * 100.0) % 36000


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
        return clip(round(value * 1e4), -INT32_MAX, INT32_MAX)
    return clip(round(value), -INT32_MAX, INT32_MAX)


def item_message(
    item: MissionItem,
    target_system: int,
    target_component: int,
    *,
    legacy: bool,
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
) -> mavlink.MAVLink_message:
    """A MissionItem as MISSION_ITEM_INT, or as MISSION_ITEM (float degrees) if `legacy`
    (a fence or rally item, `core.mission.fence.GeoItem`, has the same fields)."""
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
            *common, item.lat_deg, item.lon_deg, item.alt_m, mission_type
        )
    return mavlink.MAVLink_mission_item_int_message(
        *common,
        _xy_to_int(item.lat_deg, item.frame),
        _xy_to_int(item.lon_deg, item.frame),
        item.alt_m,
        mission_type,
    )


@dataclass(frozen=True, kw_only=True)
class WireItem:
    """The fields of a MISSION_ITEM_INT, positions still scaled."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float


def item_to_wire(item: MissionItem, *, seq: int) -> WireItem:
    return WireItem(
        seq=seq,
        frame=item.frame,
        command=item.command,
        current=int(item.current),
        autocontinue=int(item.autocontinue),
        param1=item.param1,
        param2=item.param2,
        param3=item.param3,
        param4=item.param4,
        x=deg_to_e7(item.lat_deg),
        y=deg_to_e7(item.lon_deg),
        z=item.alt_m,
    )


def home_to_wire(home: Home | None) -> WireItem:
    """Seq 0 for an ArduPilot vehicle: home, or zeros for an unknown home."""
    lat_deg, lon_deg, alt_m = (home.lat_deg, home.lon_deg, home.alt_m) if home else (0, 0, 0)
    return WireItem(
        seq=0,
        frame=FRAME_GLOBAL,
        command=NAV_WAYPOINT,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=deg_to_e7(lat_deg),
        y=deg_to_e7(lon_deg),
        z=float(alt_m),
    )


def home_from_message(msg) -> Home | None:
    """Home from a received seq 0 (ArduPilot's convention); None for zeros (unknown home)."""
    fields = item_fields(msg)
    if fields["lat_deg"] == 0 and fields["lon_deg"] == 0:
        return None
    try:
        return Home(lat_deg=fields["lat_deg"], lon_deg=fields["lon_deg"], alt_m=fields["alt_m"])
    except MissionFileError as error:
        raise MissionFileError(error.reason, path="<vehicle>", field=error.field) from None


def item_from_message(msg, *, seq: int) -> MissionItem:
    """A MissionItem numbered `seq` from a received MISSION_ITEM_INT or MISSION_ITEM
    (decoded by `item_fields`, as the vehicle decodes an upload; MissionFileError naming the
    wire item if unusable)."""
    try:
        return MissionItem(**{**item_fields(msg), "seq": seq})
    except MissionFileError as error:
        raise MissionFileError(
            f"vehicle item {msg.seq}: {error.reason}", path="<vehicle>", field=error.field
        ) from None


# ------------------------------------------------------------------------- telemetry
@dataclass(frozen=True, kw_only=True)
class GlobalPosition:
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    relative_alt_m: float
    north_m_s: float
    east_m_s: float
    down_m_s: float
    heading_deg: float | None

    @property
    def ground_speed_m_s(self) -> float:
        return math.hypot(self.north_m_s, self.east_m_s)


def global_position(msg) -> GlobalPosition:
    """GLOBAL_POSITION_INT: 1e-7 deg, mm, cm/s, cdeg (65535 = unknown heading)."""
    return GlobalPosition(
        lat_deg=e7_to_deg(msg.lat),
        lon_deg=e7_to_deg(msg.lon),
        alt_msl_m=msg.alt / 1000.0,
        relative_alt_m=msg.relative_alt / 1000.0,
        north_m_s=msg.vx / 100.0,
        east_m_s=msg.vy / 100.0,
        down_m_s=msg.vz / 100.0,
        heading_deg=None if msg.hdg == 65535 else msg.hdg / 100.0,
    )


@dataclass(frozen=True, kw_only=True)
class GpsFix:
    fix_type: int
    satellites: int | None
    eph_m: float | None


def gps_fix(msg) -> GpsFix:
    """GPS_RAW_INT: eph in cm (UINT16_MAX unknown), satellites 255 unknown."""
    return GpsFix(
        fix_type=msg.fix_type,
        satellites=None if msg.satellites_visible == 255 else msg.satellites_visible,
        eph_m=None if msg.eph == 65535 else msg.eph / 100.0,
    )


@dataclass(frozen=True, kw_only=True)
class Battery:
    voltage_v: float | None
    current_a: float | None
    remaining_pct: int | None


def battery(msg) -> Battery:
    """BATTERY_STATUS: cell voltages in mV (UINT16_MAX unused), current in cA (-1 unknown)."""
    cells_mv = [v for v in msg.voltages if v != 65535]
    return Battery(
        voltage_v=sum(cells_mv) / 1000.0 if cells_mv else None,
        current_a=None if msg.current_battery == -1 else msg.current_battery / 100.0,
        remaining_pct=None if msg.battery_remaining == -1 else msg.battery_remaining,
    )


# -- parameter values ----------------------------------------------------------------
# PARAM_VALUE / PARAM_SET carry every value in a float field. An integer parameter is
# either the float of the integer (ArduPilot: MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
# or the integer's bytes in the float's four (PX4: ..._PARAM_ENCODE_BYTEWISE); the vehicle
# says which in AUTOPILOT_VERSION.capabilities (mavlink.io, services/parameter).
PARAM_CAST, PARAM_BYTEWISE = "cast", "bytewise"
PARAM_ENCODINGS = (PARAM_CAST, PARAM_BYTEWISE)
_INT_FORMATS = {  # MAV_PARAM_TYPE -> struct format of the integer in the low bytes
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}
PARAM_INTEGER_TYPES = frozenset(_INT_FORMATS)


def param_encoding(capabilities: int) -> str:
    """The encoding a vehicle declares; neither bit: ArduPilot's cast (the older rule)."""
    if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE and not (
        capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    ):
        return PARAM_BYTEWISE
    return PARAM_CAST


def param_to_wire(value: float, param_type: int, encoding: str) -> float:
    """The float field that carries `value` of `param_type`."""
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None or encoding == PARAM_CAST:
        return float(value)
    data = struct.pack(fmt, int(value)).ljust(4, b"\0")
    return struct.unpack("<f", data)[0]


def param_from_wire(raw: float, param_type: int, encoding: str) -> float:
    """The value a float field of `param_type` carries (an integer type: a whole number)."""
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None or encoding == PARAM_CAST:
        return float(raw)
    data = struct.pack("<f", raw)
    return float(struct.unpack(fmt, data[: struct.calcsize(fmt)])[0])


def mavlink_fields(msg) -> dict:
    """A message's fields as JSON-ready values, pymavlink's names and raw units (the
    ``mavlink`` topic's ``fields``): char arrays as text, other arrays as lists, bytes
    (e.g. a signing key field) as lists of integers."""
    out = {}
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        if isinstance(value, bytes | bytearray | tuple):
            value = list(value)
        out[name] = value
    return out


# ------------------------------------------------------------ position targets (guided)
IGNORE_POSITION = 0b0000_0000_0111  # POSITION_TARGET_TYPEMASK_X/Y/Z_IGNORE
IGNORE_VELOCITY = 0b0000_0011_1000  # VX/VY/VZ
IGNORE_ACCEL = 0b0001_1100_0000  # AX/AY/AZ
IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048


@dataclass(frozen=True, kw_only=True)
class PositionTarget:
    """SET_POSITION_TARGET_LOCAL_NED or _GLOBAL_INT, decoded by its type_mask: a part that
    is ignored is None. As ArduCopter reads the mask, one ignored axis ignores the whole
    vector. `position` is north, east, down (m) in a local frame, or latitude, longitude
    (degrees) and altitude (m) in a global one."""

    frame: int
    is_global: bool
    position: tuple[float, float, float] | None
    velocity_mps: tuple[float, float, float] | None  # north, east, down (or body x, y, z)
    accel_mps2: tuple[float, float, float] | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None


def position_target(msg) -> PositionTarget:
    mask = msg.type_mask
    is_global = msg.get_msgId() == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT
    if is_global:
        position = (e7_to_deg(msg.lat_int), e7_to_deg(msg.lon_int), float(msg.alt))
    else:
        position = (float(msg.x), float(msg.y), float(msg.z))

    def unless(bits: int, value):
        return None if mask & bits else value

    return PositionTarget(
        frame=msg.coordinate_frame,
        is_global=is_global,
        position=unless(IGNORE_POSITION, position),
        velocity_mps=unless(IGNORE_VELOCITY, (float(msg.vx), float(msg.vy), float(msg.vz))),
        accel_mps2=unless(IGNORE_ACCEL, (float(msg.afx), float(msg.afy), float(msg.afz))),
        yaw_rad=unless(IGNORE_YAW, float(msg.yaw)),
        yaw_rate_rad_s=unless(IGNORE_YAW_RATE, float(msg.yaw_rate)),
    )
