"""QGroundControl .plan files (JSON, "fileType": "Plan"), mission part only.

Reading takes `mission.items` of type "SimpleItem" (command, frame, autoContinue and the
seven `params`, where null means NaN, as QGC writes it) and `mission.plannedHomePosition`
[lat, lon, alt above mean sea level], which becomes `Mission.home` (None when latitude
and longitude are both 0). "ComplexItem" entries (surveys, corridor scans) are refused:
QGroundControl expands them only when it uploads. `doJumpId` is ignored; item k of the
list is seq k + 1. Geofence and rally points are not read.

Writing produces what MAVSDK's importer requires: top-level "version": 1, a mission
with "version": 2, and "geoFence" and "rallyPoints" objects of version 2 (empty), with
sorted keys and a 4-space indent, like QGroundControl.
"""

from __future__ import annotations

import bisect
import json
import json.decoder
import json.scanner
import math

from pymavlink.dialects.v20 import common as mavlink

from core.errors import MissionFileError
from core.mission.formats.numbers import json_number
from core.mission.model import Home, Mission, MissionItem, MissionOrigin

MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
MAV_TYPE_QUADROTOR = mavlink.MAV_TYPE_QUADROTOR


class _LocatedDict(dict):
    """A JSON object that remembers the line of its opening brace."""

    line: int = 0


def _decode(text: str, *, path: str):
    """json.loads, but every object carries the line it starts on (for error messages)."""
    line_starts = [0] + [i + 1 for i, char in enumerate(text) if char == "\n"]
    decoder = json.JSONDecoder()

    def parse_object(s_and_end, strict, scan_once, object_hook, object_pairs_hook, memo=None):
        _, end = s_and_end
        obj, new_end = json.decoder.JSONObject(
            s_and_end, strict, scan_once, object_hook, object_pairs_hook, memo
        )
        located = _LocatedDict(obj)
        located.line = bisect.bisect_right(line_starts, end - 1)
        return located, new_end

    decoder.parse_object = parse_object
    decoder.scan_once = json.scanner.py_make_scanner(decoder)
    try:
        return decoder.decode(text)
    except json.JSONDecodeError as error:
        raise MissionFileError(
            f"JSON syntax error: {error.msg} (column {error.colno})",
            path=path,
            line=error.lineno,
            field="json",
        ) from None


def _line(obj) -> int | None:
    return obj.line if isinstance(obj, _LocatedDict) else None


def _require(obj, key: str, kind, *, path: str, where: str):
    if not isinstance(obj, dict) or key not in obj:
        raise MissionFileError(
            f"missing {where}{key}", path=path, line=_line(obj), field=f"{where}{key}"
        )
    value = obj[key]
    if kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise MissionFileError(
            f"{where}{key} must be {getattr(kind, '__name__', kind)}, got {value!r}",
            path=path,
            line=_line(obj),
            field=f"{where}{key}",
        )
    return value


def parse(text: str, *, path: str) -> Mission:
    root = _decode(text, path=path)
    if not isinstance(root, dict):
        raise MissionFileError(
            "the top level must be a JSON object", path=path, line=1, field="json"
        )
    file_type = _require(root, "fileType", str, path=path, where="")
    if file_type != "Plan":
        raise MissionFileError(
            f'fileType must be "Plan", got {file_type!r}',
            path=path,
            line=_line(root),
            field="fileType",
        )
    version = _require(root, "version", int, path=path, where="")
    if version != 1:
        raise MissionFileError(
            f"unsupported .plan version {version!r} (only 1)",
            path=path,
            line=_line(root),
            field="version",
        )
    mission = _require(root, "mission", dict, path=path, where="")
    mission_version = _require(mission, "version", int, path=path, where="mission.")
    if mission_version != 2:
        raise MissionFileError(
            f"unsupported mission version {mission_version!r} (only 2)",
            path=path,
            line=_line(mission),
            field="mission.version",
        )
    home = _parse_home(mission, path=path)
    json_items = _require(mission, "items", list, path=path, where="mission.")
    items: list[MissionItem] = []
    lines: list[int] = []
    for index, json_item in enumerate(json_items):
        where = f"mission.items[{index}]."
        line = _line(json_item) or _line(mission)
        try:
            items.append(_parse_item(json_item, seq=index + 1, path=path, where=where))
        except MissionFileError as error:
            located = error.located(path=path, line=line)
            if error.field is not None and not error.field.startswith("mission."):
                located = MissionFileError(
                    located.reason,
                    path=located.path,
                    line=located.line,
                    field=f"{where}{error.field}",
                )
            raise located from None
        lines.append(line or 0)
    origin = MissionOrigin(path=path, home_line=_line(mission), item_lines=tuple(lines))
    return Mission(items=tuple(items), home=home, origin=origin)


def _parse_home(mission: dict, *, path: str) -> Home | None:
    position = _require(mission, "plannedHomePosition", list, path=path, where="mission.")
    if len(position) != 3 or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in position
    ):
        raise MissionFileError(
            f"plannedHomePosition must be [lat, lon, alt], got {position!r}",
            path=path,
            line=_line(mission),
            field="mission.plannedHomePosition",
        )
    lat_deg, lon_deg, alt_m = (float(v) for v in position)
    if lat_deg == 0 and lon_deg == 0:
        return None
    try:
        return Home(lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)
    except MissionFileError as error:
        raise MissionFileError(
            error.reason, path=path, line=_line(mission), field="mission.plannedHomePosition"
        ) from None


def _parse_item(json_item, *, seq: int, path: str, where: str) -> MissionItem:
    if not isinstance(json_item, dict):
        raise MissionFileError(f"an item must be an object, got {json_item!r}", field="type")
    item_type = _require(json_item, "type", str, path=path, where="")
    if item_type != "SimpleItem":
        raise MissionFileError(
            f'unsupported item type {item_type!r}: only "SimpleItem" (QGroundControl '
            "expands survey and corridor items only when it uploads them)",
            field="type",
        )
    command = _require(json_item, "command", int, path=path, where="")
    frame = _require(json_item, "frame", int, path=path, where="")
    autocontinue = _require(json_item, "autoContinue", bool, path=path, where="")
    params = _require(json_item, "params", list, path=path, where="")
    if len(params) != 7:
        raise MissionFileError(f"params must hold 7 values, got {len(params)}", field="params")
    values = []
    for index, value in enumerate(params):
        if value is None:
            values.append(math.nan)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            values.append(float(value))
        else:
            raise MissionFileError(
                f"params[{index}] must be a number or null, got {value!r}", field=f"params[{index}]"
            )
    return MissionItem(
        seq=seq,
        frame=frame,
        command=command,
        param1=values[0],
        param2=values[1],
        param3=values[2],
        param4=values[3],
        lat_deg=values[4],
        lon_deg=values[5],
        alt_m=values[6],
        autocontinue=autocontinue,
    )


def write(mission: Mission, *, path: str | None = None) -> str:
    home = mission.home
    planned_home = [home.lat_deg, home.lon_deg, home.alt_m] if home else [0.0, 0.0, 0.0]
    items = [
        {
            "autoContinue": item.autocontinue,
            "command": item.command,
            "doJumpId": item.seq,
            "frame": item.frame,
            "params": [
                json_number(v)
                for v in (
                    item.param1,
                    item.param2,
                    item.param3,
                    item.param4,
                    item.lat_deg,
                    item.lon_deg,
                    item.alt_m,
                )
            ],
            "type": "SimpleItem",
        }
        for item in mission.items
    ]
    document = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "quad-gcs",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [json_number(v) for v in planned_home],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(document, indent=4, sort_keys=True, allow_nan=False) + "\n"
