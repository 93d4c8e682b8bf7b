"""The one adapter between MAVLink's scaled integers and the ground station's units.

Degrees * 1e7 -> degrees, millimetres -> metres, cm/s -> m/s, centidegrees -> degrees,
millivolts -> volts: done here and nowhere else in `gcs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gcs.errors import MissionFileError
from gcs.mission_model import FRAME_GLOBAL, NAV_WAYPOINT, Home, MissionItem

DEGE7 = 1e7


def deg_to_e7(value_deg: float) -> int:
    """Degrees -> MAVLink's int32 degrees * 1e7 (NaN, an unused field, becomes 0)."""
    if math.isnan(value_deg):
        return 0
    return int(round(value_deg * DEGE7))


def e7_to_deg(value_e7: int) -> float:
    return value_e7 / DEGE7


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


def wire_from_message(msg) -> WireItem:
    """A WireItem from a received MISSION_ITEM_INT, or MISSION_ITEM (float degrees)."""
    if msg.get_type() == "MISSION_ITEM":
        x, y = deg_to_e7(msg.x), deg_to_e7(msg.y)
    else:
        x, y = msg.x, msg.y
    return WireItem(
        seq=msg.seq,
        frame=msg.frame,
        command=msg.command,
        current=msg.current,
        autocontinue=msg.autocontinue,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        x=x,
        y=y,
        z=msg.z,
    )


def home_from_wire(wire: WireItem) -> Home | None:
    if wire.x == 0 and wire.y == 0:
        return None
    try:
        return Home(lat_deg=e7_to_deg(wire.x), lon_deg=e7_to_deg(wire.y), alt_m=wire.z)
    except MissionFileError as error:
        raise MissionFileError(error.reason, path="<vehicle>", field=error.field) from None


def item_from_wire(wire: WireItem, *, seq: int) -> MissionItem:
    """A MissionItem numbered `seq` from a downloaded item (MissionFileError if unusable)."""
    try:
        return MissionItem(
            seq=seq,
            frame=wire.frame,
            command=wire.command,
            param1=wire.param1,
            param2=wire.param2,
            param3=wire.param3,
            param4=wire.param4,
            lat_deg=e7_to_deg(wire.x),
            lon_deg=e7_to_deg(wire.y),
            alt_m=wire.z,
            autocontinue=bool(wire.autocontinue),
            current=bool(wire.current),
        )
    except MissionFileError as error:
        raise MissionFileError(
            f"vehicle item {wire.seq}: {error.reason}", path="<vehicle>", field=error.field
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
