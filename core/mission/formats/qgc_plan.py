"""QGroundControl .plan files (JSON, "fileType": "Plan"), mission part only.

Reading takes `mission.items` of type "SimpleItem" (command, frame, autoContinue and the
seven `params`, where null means NaN, as QGC writes it) and `mission.plannedHomePosition`
[lat, lon, alt above mean sea level], which becomes `Mission.home` (None when latitude
and longitude are both 0). A "ComplexItem" of complexItemType "survey" or "CorridorScan"
(QGC 4.x) contributes the simple items QGC generated and stored in it,
`TransectStyleComplexItem.Items`, which are what QGC uploads; a structure scan stores none
and is refused. Items are numbered in file order (seq 1..n, complex items expanded); a
DO_JUMP's param1, which QGC writes as the target's `doJumpId`, becomes the target's seq.
`geoFence` (polygons and circles, inclusion or exclusion) becomes `Mission.fence` and
`rallyPoints.points` [lat, lon, alt above home] `Mission.rally`.

Writing produces what MAVSDK's importer requires: top-level "version": 1, a mission
with "version": 2, and "geoFence" and "rallyPoints" objects of version 2 (empty), with
sorted keys and a 4-space indent, like QGroundControl.
"""

from __future__ import annotations

import bisect
import dataclasses
import json
import json.decoder
import json.scanner
import math

from pymavlink.dialects.v20 import common as mavlink

from core.errors import MissionFileError
from core.mission.formats.numbers import json_number
from core.mission.model import (
    DO_JUMP,
    FenceZone,
    Home,
    Mission,
    MissionItem,
    MissionOrigin,
    RallyPoint,
)

EXPANDED_COMPLEX_ITEMS = ("survey", "CorridorScan")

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
    jump_ids: dict[int, int] = {}  # doJumpId -> seq
    for where, json_item, line in _simple_items(json_items, mission, path=path):
        try:
            items.append(_parse_item(json_item, seq=len(items) + 1, path=path, where=where))
        except MissionFileError as error:
            raise _located(error, path=path, line=line, where=where) from None
        lines.append(line or 0)
        jump_id = json_item.get("doJumpId")
        if isinstance(jump_id, int) and not isinstance(jump_id, bool):
            jump_ids.setdefault(jump_id, len(items))
    for index, item in enumerate(items):
        if item.command == DO_JUMP:
            target = jump_ids.get(int(item.param1)) if item.param1 == int(item.param1) else None
            if target is None:
                raise MissionFileError(
                    f"DO_JUMP to doJumpId {item.param1:g}: no item has that doJumpId",
                    path=path,
                    line=lines[index],
                    field="params[0]",
                )
            items[index] = dataclasses.replace(item, param1=float(target))
    origin = MissionOrigin(path=path, home_line=_line(mission), item_lines=tuple(lines))
    return Mission(
        items=tuple(items),
        home=home,
        fence=_parse_fence(root.get("geoFence"), path=path),
        rally=_parse_rally(root.get("rallyPoints"), path=path),
        origin=origin,
    )


def _located(error: MissionFileError, *, path: str, line, where: str) -> MissionFileError:
    located = error.located(path=path, line=line)
    if error.field is not None and not error.field.startswith(("mission.", "geoFence", "rally")):
        located = MissionFileError(
            located.reason, path=located.path, line=located.line, field=f"{where}{error.field}"
        )
    return located


def _simple_items(json_items: list, mission, *, path: str):
    """(where, JSON simple item, line) in flying order, complex items expanded."""
    for index, json_item in enumerate(json_items):
        where = f"mission.items[{index}]."
        line = _line(json_item) or _line(mission)
        if not (isinstance(json_item, dict) and json_item.get("type") == "ComplexItem"):
            yield where, json_item, line
            continue
        kind = json_item.get("complexItemType")
        transect = json_item.get("TransectStyleComplexItem")
        if kind not in EXPANDED_COMPLEX_ITEMS or not isinstance(transect, dict):
            raise MissionFileError(
                f"complex item {kind!r} is not supported: only {', '.join(EXPANDED_COMPLEX_ITEMS)}"
                " (QGC 4.x, with the items QGC generated in TransectStyleComplexItem.Items)",
                path=path,
                line=line,
                field=f"{where}complexItemType",
            )
        inner = _require(
            transect, "Items", list, path=path, where=f"{where}TransectStyleComplexItem."
        )
        if not inner:
            raise MissionFileError(
                f"the {kind} holds no generated items (TransectStyleComplexItem.Items is empty)",
                path=path,
                line=line,
                field=f"{where}TransectStyleComplexItem.Items",
            )
        for k, json_inner in enumerate(inner):
            yield (
                f"{where}TransectStyleComplexItem.Items[{k}].",
                json_inner,
                _line(json_inner) or line,
            )


def _point(value, n: int, *, what: str, path: str, line) -> tuple[float, ...]:
    if not (
        isinstance(value, list)
        and len(value) >= n
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value[:n])
    ):
        raise MissionFileError(
            f"{what} must be [{', '.join(('lat', 'lon', 'alt')[:n])}], got {value!r}",
            path=path,
            line=line,
            field=what,
        )
    return tuple(float(v) for v in value[:n])


def _parse_fence(fence, *, path: str) -> tuple[FenceZone, ...]:
    if fence is None:
        return ()
    line = _line(fence)
    zones = []
    try:
        for i, polygon in enumerate(
            _require(fence, "polygons", list, path=path, where="geoFence.")
        ):
            where = f"geoFence.polygons[{i}]"
            vertices = _require(polygon, "polygon", list, path=path, where=f"{where}.")
            zones.append(
                FenceZone(
                    inclusion=_require(polygon, "inclusion", bool, path=path, where=f"{where}."),
                    vertices=tuple(
                        _point(v, 2, what=f"{where}.polygon", path=path, line=_line(polygon))
                        for v in vertices
                    ),
                )
            )
        for i, circle in enumerate(_require(fence, "circles", list, path=path, where="geoFence.")):
            where = f"geoFence.circles[{i}]"
            shape = _require(circle, "circle", dict, path=path, where=f"{where}.")
            center = _require(shape, "center", list, path=path, where=f"{where}.circle.")
            zones.append(
                FenceZone(
                    inclusion=_require(circle, "inclusion", bool, path=path, where=f"{where}."),
                    center=_point(center, 2, what=f"{where}.circle.center", path=path, line=line),
                    radius_m=float(
                        _require(shape, "radius", float, path=path, where=f"{where}.circle.")
                    ),
                )
            )
    except MissionFileError as error:
        raise error.located(path=path, line=error.line or line) from None
    return tuple(zones)


def _parse_rally(rally, *, path: str) -> tuple[RallyPoint, ...]:
    if rally is None:
        return ()
    points = _require(rally, "points", list, path=path, where="rallyPoints.")
    out = []
    for i, point in enumerate(points):
        lat_deg, lon_deg, alt_m = _point(
            point, 3, what=f"rallyPoints.points[{i}]", path=path, line=_line(rally)
        )
        try:
            out.append(RallyPoint(lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m))
        except MissionFileError as error:
            raise error.located(path=path, line=_line(rally)) from None
    return tuple(out)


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
            f'unsupported item type {item_type!r}: only "SimpleItem" and "ComplexItem" '
            "(survey, CorridorScan)",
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
        "geoFence": {
            "circles": [
                {
                    "circle": {"center": list(z.center), "radius": z.radius_m},
                    "inclusion": z.inclusion,
                    "version": 1,
                }
                for z in mission.fence
                if z.kind == "circle"
            ],
            "polygons": [
                {"inclusion": z.inclusion, "polygon": [list(v) for v in z.vertices], "version": 1}
                for z in mission.fence
                if z.kind == "polygon"
            ],
            "version": 2,
        },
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
        "rallyPoints": {
            "points": [[p.lat_deg, p.lon_deg, p.alt_m] for p in mission.rally],
            "version": 2,
        },
        "version": 1,
    }
    return json.dumps(document, indent=4, sort_keys=True, allow_nan=False) + "\n"
