"""Foxglove well-known schemas for the recorder's derived channels, and the conversions.

The recorder keeps every bus message as it came; where a Foxglove schema fits it also
writes a derived message so Foxglove's Map, 3D and Log panels work on the file:

- ``foxglove/gps`` (foxglove.LocationFix): each ``sensors/gps`` message with a fix;
- ``foxglove/estimate_fix`` (foxglove.LocationFix): each valid ``estimate/position``;
- ``foxglove/tf`` (foxglove.FrameTransform): once a static ``enu`` -> ``ned``, then
  ``ned`` -> ``base_link_truth`` from ``truth`` and ``ned`` -> ``base_link_estimate``
  from ``estimate/attitude`` with the last ``estimate/position``;
- ``foxglove/pose_truth``, ``foxglove/pose_estimate`` (foxglove.PoseInFrame): the same
  poses in frame ``ned``;
- ``foxglove/log`` (foxglove.Log): each ``event``.

Field names are those of the Foxglove schema reference (foxglove/schemas, jsonschema):
timestamps are ``{"sec", "nsec"}`` and are the sample's own time (the log time), so derived messages
share the file's time line. Foxglove quaternions are ``{x, y, z, w}``.
"""

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

_TIME = {
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}
_VECTOR3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUATERNION = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}


def _object(title: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": properties}


FOXGLOVE_SCHEMAS: Mapping[str, dict[str, Any]] = MappingProxyType(
    {
        "foxglove.LocationFix": _object(
            "foxglove.LocationFix",
            {
                "timestamp": _TIME,
                "frame_id": {"type": "string"},
                "latitude": {"type": "number"},  # deg
                "longitude": {"type": "number"},  # deg
                "altitude": {"type": "number"},  # m
                # m^2, ENU, row-major, about the reported position
                "position_covariance": {
                    "type": "array",
                    "items": {"type": "number"},
                    "minItems": 9,
                    "maxItems": 9,
                },
                # 0 unknown, 1 approximated, 2 diagonal known, 3 known
                "position_covariance_type": {"enum": [0, 1, 2, 3]},
            },
        ),
        "foxglove.FrameTransform": _object(
            "foxglove.FrameTransform",
            {
                "timestamp": _TIME,
                "parent_frame_id": {"type": "string"},
                "child_frame_id": {"type": "string"},
                "translation": _VECTOR3,
                "rotation": _QUATERNION,
            },
        ),
        "foxglove.PoseInFrame": _object(
            "foxglove.PoseInFrame",
            {
                "timestamp": _TIME,
                "frame_id": {"type": "string"},
                "pose": {
                    "type": "object",
                    "properties": {"position": _VECTOR3, "orientation": _QUATERNION},
                },
            },
        ),
        "foxglove.Log": _object(
            "foxglove.Log",
            {
                "timestamp": _TIME,
                # 0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal
                "level": {"enum": [0, 1, 2, 3, 4, 5]},
                "message": {"type": "string"},
                "name": {"type": "string"},
                "file": {"type": "string"},
                "line": {"type": "integer", "minimum": 0},
            },
        ),
    }
)

COVARIANCE_APPROXIMATED = 1
COVARIANCE_DIAGONAL_KNOWN = 2
FIX_2D = 2  # MAVLink GPS_FIX_TYPE_2D_FIX: the first with a position

# MAVLink severity name -> foxglove.Log level
LOG_LEVELS = {
    "debug": 1,
    "info": 2,
    "notice": 2,
    "warning": 3,
    "error": 4,
    "critical": 5,
    "alert": 5,
    "emergency": 5,
}

# The NED frame seen from ENU: x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu, a half turn
# about (1, 1, 0)/sqrt(2).
ENU_TO_NED_ROTATION = MappingProxyType(
    {"x": math.sqrt(0.5), "y": math.sqrt(0.5), "z": 0.0, "w": 0.0}
)


def foxglove_schema_bytes(name: str) -> bytes:
    return json.dumps(FOXGLOVE_SCHEMAS[name], separators=(",", ":")).encode()


def foxglove_time(log_time_ns: int) -> dict[str, int]:
    sec, nsec = divmod(log_time_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _vector3(values: list[float]) -> dict[str, float]:
    return {"x": values[0], "y": values[1], "z": values[2]}


def _quaternion(quat_wxyz: list[float]) -> dict[str, float]:
    w, x, y, z = quat_wxyz
    return {"x": x, "y": y, "z": z, "w": w}


DERIVED_FROM = frozenset(
    {"sensors/gps", "estimate/position", "truth", "estimate/attitude", "event"}
)


UNTHINNED = frozenset({"sensors/gps", "event"})  # every fix, every log line


@dataclass(frozen=True)
class Derived:
    """One derived message: channel topic, Foxglove schema name, message object."""

    topic: str
    schema_name: str
    message: dict[str, Any]


@dataclass
class FoxgloveDeriver:
    """Turns one vehicle's bus messages into Foxglove messages; keeps the last position."""

    # thin the pose and estimate channels to at most 1e9/min_interval_ns Hz of sample time
    min_interval_ns: int = 0
    last_position_ned_m: list[float] | None = None
    static_sent: bool = False
    _last_derived_ns: dict[str, int] = field(default_factory=dict)

    def derive(self, topic: str, message: dict[str, Any], log_time_ns: int) -> list[Derived]:
        """The derived messages for one bus message (often none). Malformed input is skipped;
        poses and fixes closer than ``min_interval_ns`` to the last one are skipped too."""
        if topic not in DERIVED_FROM:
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
        except (KeyError, TypeError, ValueError, IndexError):
            pass  # the raw message is still recorded; there is just nothing to draw
        return []

    def _pose(self, stamp: dict, child: str, pos_ned_m: list, quat_wxyz: list) -> list[Derived]:
        translation, rotation = _vector3(pos_ned_m), _quaternion(quat_wxyz)
        derived = []
        if not self.static_sent:
            self.static_sent = True
            static = {
                "timestamp": stamp,
                "parent_frame_id": "enu",
                "child_frame_id": "ned",
                "translation": _vector3([0.0, 0.0, 0.0]),
                "rotation": dict(ENU_TO_NED_ROTATION),
            }
            derived.append(Derived("foxglove/tf", "foxglove.FrameTransform", static))
        transform = {
            "timestamp": stamp,
            "parent_frame_id": "ned",
            "child_frame_id": f"base_link_{child}",
            "translation": translation,
            "rotation": rotation,
        }
        pose = {
            "timestamp": stamp,
            "frame_id": "ned",
            "pose": {"position": translation, "orientation": rotation},
        }
        derived.append(Derived("foxglove/tf", "foxglove.FrameTransform", transform))
        derived.append(Derived(f"foxglove/pose_{child}", "foxglove.PoseInFrame", pose))
        return derived


def _position(message: dict[str, Any]) -> list[float] | None:
    try:
        north, east, down = message["pos_ned_m"]
        return [float(north), float(east), float(down)]
    except (KeyError, TypeError, ValueError):
        return None


def _gps_fix(stamp: dict, message: dict[str, Any]) -> list[Derived]:
    if message["fix_type"] < FIX_2D or message["lat_deg"] is None:
        return []
    var_h_m2, var_v_m2 = float(message["eph_m"]) ** 2, float(message["epv_m"]) ** 2
    fix = {
        "timestamp": stamp,
        "frame_id": "gps",
        "latitude": float(message["lat_deg"]),
        "longitude": float(message["lon_deg"]),
        "altitude": float(message["alt_msl_m"]),
        "position_covariance": [var_h_m2, 0.0, 0.0, 0.0, var_h_m2, 0.0, 0.0, 0.0, var_v_m2],
        "position_covariance_type": COVARIANCE_APPROXIMATED,
    }
    return [Derived("foxglove/gps", "foxglove.LocationFix", fix)]


def _estimate_fix(stamp: dict, message: dict[str, Any]) -> list[Derived]:
    if not message["position_valid"]:
        return []
    covariance = [0.0] * 9
    covariance_type = 0
    diag = message.get("covariance_diag")
    if diag and len(diag) >= 3:
        # the state order N, E, D onto Foxglove's ENU diagonal
        covariance[0], covariance[4], covariance[8] = (float(diag[i]) for i in (1, 0, 2))
        covariance_type = COVARIANCE_DIAGONAL_KNOWN
    fix = {
        "timestamp": stamp,
        "frame_id": "base_link_estimate",
        "latitude": float(message["lat_deg"]),
        "longitude": float(message["lon_deg"]),
        "altitude": float(message["alt_msl_m"]),
        "position_covariance": covariance,
        "position_covariance_type": covariance_type,
    }
    return [Derived("foxglove/estimate_fix", "foxglove.LocationFix", fix)]


def _log(stamp: dict, message: dict[str, Any]) -> list[Derived]:
    log = {
        "timestamp": stamp,
        "level": LOG_LEVELS.get(message["severity"], 0),
        "message": str(message["text"]),
        "name": str(message.get("source") or ""),
        "file": "",
        "line": 0,
    }
    return [Derived("foxglove/log", "foxglove.Log", log)]
