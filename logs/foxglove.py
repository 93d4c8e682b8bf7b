"""Foxglove messages derived from the bus messages, for the files and the live view.

The recorder keeps every bus message as it came; where a Foxglove schema fits it also
writes a derived message so Foxglove's Map, 3D and Log panels work on the file, and the
live bridge (``quad-logs live``, logs/live.py) sends the same messages:

- ``foxglove/gps`` (foxglove.LocationFix): each ``sensors/gps`` message with a fix;
- ``foxglove/estimate_fix`` (foxglove.LocationFix): each valid ``estimate/position``;
- ``foxglove/tf`` (foxglove.FrameTransform): once a static ``enu`` -> ``ned``, then
  ``ned`` -> ``base_link_truth`` from ``truth`` and ``ned`` -> ``base_link_estimate``
  from ``estimate/attitude`` with the last ``estimate/position``;
- ``foxglove/pose_truth``, ``foxglove/pose_estimate`` (foxglove.PoseInFrame): the same
  poses in frame ``ned``;
- ``foxglove/log`` (foxglove.Log): each ``event``;
- ``foxglove/mission`` (foxglove.GeoJSON): the mission each time one has been transferred
  complete on the ``mavlink`` channel (MISSION_COUNT, then every MISSION_ITEM_INT): the
  positioned items as points (``seq``, ``command``) and the line through them.

The messages and their schemas are the ``foxglove-sdk`` package's own
(``foxglove.messages``: protobuf, the schema a FileDescriptorSet), not copies. Timestamps
are the sample's own time (its ``time_us``: the file's log time), so derived messages
share the file's time line. Foxglove quaternions are ``{x, y, z, w}``.
"""

from __future__ import annotations

import base64
import json
import math
from dataclasses import dataclass, field
from typing import Any

from foxglove import messages as fm

COVARIANCE_APPROXIMATED = 1
COVARIANCE_DIAGONAL_KNOWN = 2
FIX_2D = 2  # MAVLink GPS_FIX_TYPE_2D_FIX: the first with a position

COVARIANCE_TYPES = {
    0: fm.LocationFixPositionCovarianceType.Unknown,
    COVARIANCE_APPROXIMATED: fm.LocationFixPositionCovarianceType.Approximated,
    COVARIANCE_DIAGONAL_KNOWN: fm.LocationFixPositionCovarianceType.DiagonalKnown,
}

# MAVLink severity name -> foxglove.Log level
LOG_LEVELS = {
    "debug": fm.LogLevel.Debug,
    "info": fm.LogLevel.Info,
    "notice": fm.LogLevel.Info,
    "warning": fm.LogLevel.Warning,
    "error": fm.LogLevel.Error,
    "critical": fm.LogLevel.Fatal,
    "alert": fm.LogLevel.Fatal,
    "emergency": fm.LogLevel.Fatal,
}

# The NED frame seen from ENU: x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu, a half turn
# about (1, 1, 0)/sqrt(2), as (x, y, z, w).
ENU_TO_NED_ROTATION = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)


FOXGLOVE_TYPES = {
    cls.get_schema().name: cls
    for cls in (fm.LocationFix, fm.FrameTransform, fm.PoseInFrame, fm.Log, fm.GeoJson)
}
SCHEMA_NAMES = {cls: name for name, cls in FOXGLOVE_TYPES.items()}  # foxglove.GeoJSON


@dataclass(frozen=True)
class FoxgloveSchema:
    """A Foxglove schema as the SDK ships it: name, encoding (protobuf), data."""

    name: str
    encoding: str
    data: bytes


def foxglove_schema(name: str) -> FoxgloveSchema:
    """The SDK's schema of ``name`` (e.g. ``foxglove.LocationFix``)."""
    schema = FOXGLOVE_TYPES[name].get_schema()
    return FoxgloveSchema(name=schema.name, encoding=schema.encoding, data=bytes(schema.data))


def foxglove_time(time_ns: int) -> fm.Timestamp:
    sec, nsec = divmod(int(time_ns), 1_000_000_000)
    return fm.Timestamp(sec=sec, nsec=nsec)


def _vector3(values) -> fm.Vector3:
    return fm.Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def _quaternion(quat_wxyz) -> fm.Quaternion:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return fm.Quaternion(x=x, y=y, z=z, w=w)


DERIVED_FROM = frozenset(
    {"sensors/gps", "estimate/position", "truth", "estimate/attitude", "event", "mavlink"}
)
MISSION_FRAMES = frozenset({"MISSION_COUNT", "MISSION_ITEM_INT"})


UNTHINNED = frozenset({"sensors/gps", "event", "mavlink"})  # every fix, line and mission


@dataclass(frozen=True)
class Derived:
    """One derived message: channel topic and the SDK message."""

    topic: str
    message: Any  # a foxglove.messages object
    lasting: bool = False  # holds until replaced (the static transform, the mission)

    @property
    def schema_name(self) -> str:
        return SCHEMA_NAMES[type(self.message)]


@dataclass
class FoxgloveDeriver:
    """Turns one vehicle's bus messages into Foxglove messages; keeps the last position."""

    # thin the pose and estimate channels to at most 1e9/min_interval_ns Hz of sample time
    min_interval_ns: int = 0
    last_position_ned_m: list[float] | None = None
    static_sent: bool = False
    _last_derived_ns: dict[str, int] = field(default_factory=dict)
    _mission: MissionCollector | None = None

    def derive(self, topic: str, message: dict[str, Any], log_time_ns: int) -> list[Derived]:
        """The derived messages for one bus message (often none). Malformed input is skipped;
        poses and fixes closer than ``min_interval_ns`` to the last one are skipped too."""
        if topic not in DERIVED_FROM:
            return []
        if topic == "mavlink" and message.get("msg_name") not in MISSION_FRAMES:
            return []
        if topic not in UNTHINNED:
            last_ns = self._last_derived_ns.get(topic)
            if last_ns is not None and log_time_ns - last_ns < self.min_interval_ns:
                if topic == "estimate/position":
                    self.last_position_ned_m = _position(message)
                return []
            self._last_derived_ns[topic] = log_time_ns
        stamp = foxglove_time(log_time_ns)
        try:
            if topic == "sensors/gps":
                return _gps_fix(stamp, message)
            if topic == "estimate/position":
                self.last_position_ned_m = _position(message)
                return _estimate_fix(stamp, message)
            if topic == "truth":
                return self._pose(stamp, "truth", message["pos_ned_m"], message["quat_wxyz"])
            if topic == "estimate/attitude":
                position = self.last_position_ned_m or [0.0, 0.0, 0.0]
                return self._pose(stamp, "estimate", position, message["quat_wxyz"])
            if topic == "event":
                return _log(stamp, message)
            if topic == "mavlink":
                if self._mission is None:
                    self._mission = MissionCollector()
                geojson = self._mission.add(base64.b64decode(message["data_b64"]))
                if geojson is not None:
                    mission = fm.GeoJson(geojson=geojson)
                    return [Derived("foxglove/mission", mission, lasting=True)]
        except (KeyError, TypeError, ValueError, IndexError):
            pass  # the raw message is still recorded; there is just nothing to draw
        return []

    def _pose(self, stamp, child: str, pos_ned_m: list, quat_wxyz: list) -> list[Derived]:
        derived = []
        if not self.static_sent:
            self.static_sent = True
            x, y, z, w = ENU_TO_NED_ROTATION
            static = fm.FrameTransform(
                timestamp=stamp,
                parent_frame_id="enu",
                child_frame_id="ned",
                translation=_vector3([0.0, 0.0, 0.0]),
                rotation=fm.Quaternion(x=x, y=y, z=z, w=w),
            )
            derived.append(Derived("foxglove/tf", static, lasting=True))
        transform = fm.FrameTransform(
            timestamp=stamp,
            parent_frame_id="ned",
            child_frame_id=f"base_link_{child}",
            translation=_vector3(pos_ned_m),
            rotation=_quaternion(quat_wxyz),
        )
        pose = fm.PoseInFrame(
            timestamp=stamp,
            frame_id="ned",
            pose=fm.Pose(position=_vector3(pos_ned_m), orientation=_quaternion(quat_wxyz)),
        )
        derived.append(Derived("foxglove/tf", transform))
        derived.append(Derived(f"foxglove/pose_{child}", pose))
        return derived


def _position(message: dict[str, Any]) -> list[float] | None:
    try:
        north, east, down = message["pos_ned_m"]
        return [float(north), float(east), float(down)]
    except (KeyError, TypeError, ValueError):
        return None


def _gps_fix(stamp, message: dict[str, Any]) -> list[Derived]:
    if message["fix_type"] < FIX_2D or message["lat_deg"] is None:
        return []
    var_h_m2, var_v_m2 = float(message["eph_m"]) ** 2, float(message["epv_m"]) ** 2
    fix = fm.LocationFix(
        timestamp=stamp,
        frame_id="gps",
        latitude=float(message["lat_deg"]),
        longitude=float(message["lon_deg"]),
        altitude=float(message["alt_msl_m"]),
        position_covariance=[var_h_m2, 0.0, 0.0, 0.0, var_h_m2, 0.0, 0.0, 0.0, var_v_m2],
        position_covariance_type=COVARIANCE_TYPES[COVARIANCE_APPROXIMATED],
    )
    return [Derived("foxglove/gps", fix)]


def _estimate_fix(stamp, message: dict[str, Any]) -> list[Derived]:
    if not message["position_valid"]:
        return []
    covariance = [0.0] * 9
    covariance_type = 0
    diag = message.get("covariance_diag")
    if diag and len(diag) >= 3:
        # the state order N, E, D onto Foxglove's ENU diagonal
        covariance[0], covariance[4], covariance[8] = (float(diag[i]) for i in (1, 0, 2))
        covariance_type = COVARIANCE_DIAGONAL_KNOWN
    fix = fm.LocationFix(
        timestamp=stamp,
        frame_id="base_link_estimate",
        latitude=float(message["lat_deg"]),
        longitude=float(message["lon_deg"]),
        altitude=float(message["alt_msl_m"]),
        position_covariance=covariance,
        position_covariance_type=COVARIANCE_TYPES[covariance_type],
    )
    return [Derived("foxglove/estimate_fix", fix)]


def _log(stamp, message: dict[str, Any]) -> list[Derived]:
    log = fm.Log(
        timestamp=stamp,
        level=LOG_LEVELS.get(message["severity"], fm.LogLevel.Unknown),
        message=str(message["text"]),
        name=str(message.get("source") or ""),
        file="",
        line=0,
    )
    return [Derived("foxglove/log", log)]


class MissionCollector:
    """Follows a mission transfer in MAVLink frames; ``add`` returns the GeoJSON text of
    the mission once its last item has come (None before)."""

    def __init__(self) -> None:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._count: int | None = None
        self._items: dict[int, Any] = {}

    def add(self, frame: bytes) -> str | None:
        from core.mavlink import item_fields

        done = None
        for msg in self._parser.parse_buffer(frame) or []:
            if getattr(msg, "mission_type", 0) != 0:
                continue
            kind = msg.get_type()
            if kind == "MISSION_COUNT":
                self._count, self._items = int(msg.count), {}
            elif kind == "MISSION_ITEM_INT" and self._count is not None:
                self._items[int(msg.seq)] = item_fields(msg)
                if sorted(self._items) == list(range(self._count)):
                    done = mission_geojson([self._items[k] for k in range(self._count)])
        return done


def mission_geojson(items: list[dict]) -> str:
    """The positioned items (a latitude and longitude, not 0, 0) as GeoJSON points and
    the line through them in order; item 0 (home) included."""
    points = [
        item
        for item in items
        if math.isfinite(item["lat_deg"])
        and math.isfinite(item["lon_deg"])
        and (item["lat_deg"], item["lon_deg"]) != (0.0, 0.0)
    ]
    features = [
        {
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [p["lon_deg"], p["lat_deg"]]},
            "properties": {"name": f"item {p['seq']}", "seq": p["seq"], "command": p["command"]},
        }
        for p in points
    ]
    if len(points) >= 2:
        line = [[p["lon_deg"], p["lat_deg"]] for p in points]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": line},
                "properties": {"name": "mission"},
            }
        )
    return json.dumps({"type": "FeatureCollection", "features": features})
