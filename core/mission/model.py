"""The typed mission: MissionItem, Home, Mission, and what each MAVLink command may hold.

Item numbering (the item-0 convention). A `Mission` keeps the home position apart from
the items it flies: `Mission.home` (or None when the file has none) and `Mission.items`,
numbered `seq` 1..n. Seq 0 is home, as in ArduPilot, QGC WPL 110 files and MAVProxy:

- QGC WPL 110: the line with seq 0 is read as the home position (by ArduPilot
  convention), never as an item to fly; its altitude is taken as metres above mean sea
  level whatever its frame column says. Writing puts home back as seq 0 (all zeros when
  the mission has no home, as ArduPilot does for an unknown home).
- QGroundControl .plan: `mission.plannedHomePosition` is home; `mission.items[k]` is
  item k + 1.
- CSV: no home; row k is item k.
- On the wire (`gcs.link`): to a vehicle that identifies as ArduPilot (HEARTBEAT
  autopilot 3, which the companion does) home goes as MAVLink seq 0 and item k as seq
  k; to any other autopilot item k goes as seq k - 1, with no home item (the PX4 and
  MAVSDK convention).

Values are in the units their names say; `alt_m` is in the item's frame: metres above
mean sea level in the GLOBAL frames (0, 5), metres above home in the RELATIVE_ALT frames
(3, 6). A NAV item whose latitude and longitude are both 0 means "where the vehicle is
when the item starts" (ArduPilot's rule), for example a take-off or a land in place.
NaN follows MAVLink's meaning: param4 of a NAV item may be NaN ("keep the current yaw
behaviour"), and fields a command does not use may be NaN (MAVSDK sends z = NaN with
DO_CHANGE_SPEED); any other NaN, and any infinity, is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from pymavlink.dialects.v20 import common as mavlink

from core.errors import MissionFileError

NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
NAV_LAND = mavlink.MAV_CMD_NAV_LAND
NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
DO_JUMP = mavlink.MAV_CMD_DO_JUMP  # 177: param1 the item to jump to, param2 the repeat count
# Camera items, as QGroundControl's surveys write them (the vehicle may refuse them).
DO_DIGICAM_CONTROL = mavlink.MAV_CMD_DO_DIGICAM_CONTROL  # 203
DO_SET_CAM_TRIGG_DIST = mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST  # 206: param1 metres, 0 = stop
IMAGE_START_CAPTURE = mavlink.MAV_CMD_IMAGE_START_CAPTURE  # 2000
IMAGE_STOP_CAPTURE = mavlink.MAV_CMD_IMAGE_STOP_CAPTURE  # 2001
CAMERA_COMMANDS = frozenset(
    {DO_DIGICAM_CONTROL, DO_SET_CAM_TRIGG_DIST, IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE}
)

COMMAND_NAMES = {
    NAV_WAYPOINT: "NAV_WAYPOINT",
    NAV_LOITER_TIME: "NAV_LOITER_TIME",
    NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH",
    NAV_LAND: "NAV_LAND",
    NAV_TAKEOFF: "NAV_TAKEOFF",
    DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
    DO_JUMP: "DO_JUMP",
    DO_DIGICAM_CONTROL: "DO_DIGICAM_CONTROL",
    DO_SET_CAM_TRIGG_DIST: "DO_SET_CAM_TRIGG_DIST",
    IMAGE_START_CAPTURE: "IMAGE_START_CAPTURE",
    IMAGE_STOP_CAPTURE: "IMAGE_STOP_CAPTURE",
}

FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL
FRAME_MISSION = mavlink.MAV_FRAME_MISSION
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

FRAME_NAMES = {
    FRAME_GLOBAL: "GLOBAL",
    FRAME_MISSION: "MISSION",
    FRAME_GLOBAL_RELATIVE_ALT: "GLOBAL_RELATIVE_ALT",
    FRAME_GLOBAL_INT: "GLOBAL_INT",
    FRAME_GLOBAL_RELATIVE_ALT_INT: "GLOBAL_RELATIVE_ALT_INT",
}
ABSOLUTE_ALT_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT})
RELATIVE_ALT_FRAMES = frozenset({FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT})
POSITION_FRAMES = ABSOLUTE_ALT_FRAMES | RELATIVE_ALT_FRAMES

# Commands that fly to a position (params 5-7 are latitude, longitude, altitude).
POSITION_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF})
# Commands whose position fields are unused; MAV_FRAME_MISSION (2) is accepted for them,
# as QGroundControl and MAVSDK write it.
NO_POSITION_COMMANDS = frozenset({NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED, DO_JUMP} | CAMERA_COMMANDS)

_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "lat_deg", "lon_deg", "alt_m")


def _same_float(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@dataclass(frozen=True, kw_only=True)
class Home:
    """The home position: latitude and longitude in degrees, altitude above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise MissionFileError(
                    f"home {name} must be a finite number, got {value!r}", field=name
                )
        _check_lat_lon(self.lat_deg, self.lon_deg, prefix="home ")


@dataclass(frozen=True, kw_only=True, eq=False)
class MissionItem:
    """One MAVLink mission item, as in MISSION_ITEM_INT but with positions in degrees.

    Equality treats NaN as equal to NaN, so that a mission with NaN yaws survives a
    round trip through a file unchanged.
    """

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    autocontinue: bool = True
    current: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.seq, int) or self.seq < 0:
            raise MissionFileError(f"seq must be an integer >= 0, got {self.seq!r}", field="seq")
        if self.command not in COMMAND_NAMES:
            known = ", ".join(f"{k} {v}" for k, v in COMMAND_NAMES.items())
            raise MissionFileError(
                f"unknown or unsupported command {self.command!r} (supported: {known})",
                field="command",
            )
        allowed_frames = POSITION_FRAMES | (
            {FRAME_MISSION} if self.command in NO_POSITION_COMMANDS else set()
        )
        if self.frame not in allowed_frames:
            names = ", ".join(f"{k} {FRAME_NAMES[k]}" for k in sorted(allowed_frames))
            raise MissionFileError(
                f"unsupported frame {self.frame!r} for {self.command_name} (supported: {names})",
                field="frame",
            )
        for name in _FLOAT_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise MissionFileError(f"{name} must be a number, got {value!r}", field=name)
            if math.isinf(value):
                raise MissionFileError(f"{name} is {value!r}; it must be finite", field=name)
            if math.isnan(value) and not self._may_be_nan(name):
                raise MissionFileError(
                    f"{name} is NaN, which {self.command_name} does not allow here", field=name
                )
        if self.has_position:
            _check_lat_lon(self.lat_deg, self.lon_deg, prefix="")
        self._check_params()

    def _may_be_nan(self, name: str) -> bool:
        if self.command == NAV_RETURN_TO_LAUNCH:
            return True  # RTL uses none of its fields
        if self.command == DO_CHANGE_SPEED or self.command in CAMERA_COMMANDS:
            return name in ("lat_deg", "lon_deg", "alt_m") or (
                self.command in CAMERA_COMMANDS and name.startswith("param")
            )
        if self.command == DO_JUMP:
            return name not in ("param1", "param2")
        return name == "param4"  # yaw (or fixed-wing xtrack): NaN = keep the current behaviour

    def _check_params(self) -> None:
        if self.command == NAV_WAYPOINT:
            if self.param1 < 0:
                raise MissionFileError(
                    f"hold time must be >= 0 s, got {self.param1!r}", field="param1"
                )
            if self.param2 < 0:
                raise MissionFileError(
                    f"acceptance radius must be >= 0 m, got {self.param2!r}", field="param2"
                )
        elif self.command == NAV_LOITER_TIME and self.param1 < 0:
            raise MissionFileError(
                f"loiter time must be >= 0 s, got {self.param1!r}", field="param1"
            )
        elif self.command == DO_JUMP:
            if not (self.param1 >= 1 and self.param1 == int(self.param1)):
                raise MissionFileError(
                    f"DO_JUMP target must be an item number >= 1, got {self.param1!r}",
                    field="param1",
                )
            if not (self.param2 >= -1 and self.param2 == int(self.param2)):
                raise MissionFileError(
                    f"DO_JUMP repeat count must be an integer >= -1 (-1: for ever), "
                    f"got {self.param2!r}",
                    field="param2",
                )
        elif self.command == DO_SET_CAM_TRIGG_DIST and self.param1 < 0:
            raise MissionFileError(
                f"camera trigger distance must be >= 0 m, got {self.param1!r}", field="param1"
            )
        elif self.command == DO_CHANGE_SPEED and not (self.param2 > 0 or self.param2 in (-1, -2)):
            raise MissionFileError(
                f"speed must be > 0 m/s, or -1 (no change) or -2 (default), got {self.param2!r}",
                field="param2",
            )

    @property
    def command_name(self) -> str:
        return COMMAND_NAMES.get(self.command, str(self.command))

    @property
    def has_position(self) -> bool:
        """True if the item flies to (lat_deg, lon_deg, alt_m)."""
        return self.command in POSITION_COMMANDS

    @property
    def at_current_position(self) -> bool:
        """True for a NAV item with latitude and longitude 0: 'where the vehicle is'."""
        return self.has_position and self.lat_deg == 0 and self.lon_deg == 0

    @property
    def relative_alt(self) -> bool:
        return self.frame in RELATIVE_ALT_FRAMES

    def _key(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if f.name in _FLOAT_FIELDS:
                if not _same_float(a, b):
                    return False
            elif a != b:
                return False
        return True

    def __hash__(self) -> int:
        return hash(
            tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in self._key())
        )


@dataclass(frozen=True, kw_only=True)
class FenceZone:
    """One geofence zone, as QGroundControl plans it: a polygon (`vertices`, degrees) or a
    circle (`center` and `radius_m`); `inclusion` True keeps the vehicle inside it, False
    keeps it out."""

    inclusion: bool
    vertices: tuple[tuple[float, float], ...] = ()
    center: tuple[float, float] | None = None
    radius_m: float | None = None

    def __post_init__(self) -> None:
        if self.center is None:
            if len(self.vertices) < 3:
                raise MissionFileError(
                    f"a fence polygon needs at least 3 vertices, got {len(self.vertices)}",
                    field="geoFence",
                )
        elif not (self.radius_m is not None and math.isfinite(self.radius_m) and self.radius_m > 0):
            raise MissionFileError(
                f"a fence circle's radius must be > 0 m, got {self.radius_m!r}", field="geoFence"
            )
        for lat_deg, lon_deg in self.vertices + ((self.center,) if self.center else ()):
            _check_lat_lon(lat_deg, lon_deg, prefix="fence ")

    @property
    def kind(self) -> str:
        return "circle" if self.center is not None else "polygon"


@dataclass(frozen=True, kw_only=True)
class RallyPoint:
    """A rally point: degrees, and metres above home (QGC's rally altitude)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        _check_lat_lon(self.lat_deg, self.lon_deg, prefix="rally point ")


@dataclass(frozen=True, kw_only=True)
class MissionOrigin:
    """Where a mission was read from: the file, the line of home and of each item."""

    path: str
    home_line: int | None
    item_lines: tuple[int, ...]


@dataclass(frozen=True, kw_only=True)
class Mission:
    """A mission: the items it flies (seq 1..n) and, apart, the home position if known.

    `origin` records the file and lines it was read from (for error messages); it takes
    no part in equality.
    """

    items: tuple[MissionItem, ...]
    home: Home | None = None
    fence: tuple[FenceZone, ...] = ()
    rally: tuple[RallyPoint, ...] = ()
    origin: MissionOrigin | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.items, tuple):
            raise MissionFileError(
                f"items must be a tuple of MissionItem, got {type(self.items).__name__}",
                field="items",
            )
        for index, item in enumerate(self.items):
            if not isinstance(item, MissionItem):
                raise MissionFileError(
                    f"item {index} is not a MissionItem: {item!r}", field="items"
                )
            if item.seq != index + 1:
                raise MissionFileError(
                    f"item {index} has seq {item.seq}; items are numbered 1..n in order "
                    "(seq 0 is home)",
                    field="seq",
                    line=self.line_of(index + 1),
                    path=self.origin.path if self.origin else None,
                )
        for item in self.items:
            if item.command == DO_JUMP and not (
                1 <= item.param1 <= len(self.items) and item.param1 != item.seq
            ):
                raise MissionFileError(
                    f"DO_JUMP (item {item.seq}) jumps to item {item.param1:g}, which is not "
                    f"another item of the mission (1..{len(self.items)})",
                    field="param1",
                    line=self.line_of(item.seq),
                    path=self.origin.path if self.origin else None,
                )
        if self.origin is not None and len(self.origin.item_lines) != len(self.items):
            raise MissionFileError(
                f"origin has {len(self.origin.item_lines)} lines for {len(self.items)} items",
                field="origin",
            )

    def line_of(self, seq: int) -> int | None:
        """The file line of item `seq` (0 = home), or None when not read from a file."""
        if self.origin is None:
            return None
        if seq == 0:
            return self.origin.home_line
        if 1 <= seq <= len(self.origin.item_lines):
            return self.origin.item_lines[seq - 1]
        return None

    @property
    def path(self) -> str | None:
        return self.origin.path if self.origin is not None else None


def _check_lat_lon(lat_deg: float, lon_deg: float, *, prefix: str) -> None:
    if not -90.0 <= lat_deg <= 90.0:
        raise MissionFileError(
            f"{prefix}latitude {lat_deg!r} is beyond +-90 degrees", field="lat_deg"
        )
    if not -180.0 <= lon_deg <= 180.0:
        raise MissionFileError(
            f"{prefix}longitude {lon_deg!r} is beyond +-180 degrees", field="lon_deg"
        )
