"""Plain CSV waypoints: `lat,lon,alt[,hold_s,radius_m]`, one waypoint a row.

Each row is a NAV_WAYPOINT (16) in frame GLOBAL_RELATIVE_ALT (3): altitude in metres
above home, hold time (param1, default 0 s) and acceptance radius (param2, default 0 =
the vehicle's own). An optional header row names the columns (any order, `lat`, `lon`
and `alt` required); without one the columns are positional. Blank lines and lines
starting with `#` are skipped. CSV has no home: `Mission.home` is None on reading and a
home is not written. Writing refuses items CSV cannot hold (other commands or frames,
nonzero param3/param4, autocontinue off, current set).
"""

from __future__ import annotations

from core.errors import MissionFileError
from core.mission.formats.numbers import format_number, parse_float
from core.mission.model import (
    FRAME_GLOBAL_RELATIVE_ALT,
    NAV_WAYPOINT,
    Mission,
    MissionItem,
    MissionOrigin,
)

COLUMNS = ("lat", "lon", "alt", "hold_s", "radius_m")
_FIELD_OF_COLUMN = {
    "lat": "lat_deg",
    "lon": "lon_deg",
    "alt": "alt_m",
    "hold_s": "param1",
    "radius_m": "param2",
}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse(text: str, *, path: str) -> Mission:
    columns: tuple[str, ...] | None = None
    items: list[MissionItem] = []
    lines: list[int] = []
    for line_number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.lstrip("\ufeff").strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = [cell.strip() for cell in stripped.split(",")]
        if columns is None and not items and not _is_number(cells[0]):
            columns = _parse_header(cells, path=path, line=line_number)
            continue
        try:
            items.append(_parse_row(cells, columns, seq=len(items) + 1))
        except MissionFileError as error:
            raise error.located(path=path, line=line_number) from None
        lines.append(line_number)
    if not items:
        raise MissionFileError("no waypoint rows", path=path, line=1, field="rows")
    origin = MissionOrigin(path=path, home_line=None, item_lines=tuple(lines))
    return Mission(items=tuple(items), home=None, origin=origin)


def _parse_header(cells: list[str], *, path: str, line: int) -> tuple[str, ...]:
    names = tuple(cell.lower() for cell in cells)
    for name in names:
        if name not in COLUMNS:
            raise MissionFileError(
                f"unknown column {name!r} (known: {', '.join(COLUMNS)})",
                path=path,
                line=line,
                field="header",
            )
    if len(set(names)) != len(names):
        raise MissionFileError(
            f"repeated column in {cells!r}", path=path, line=line, field="header"
        )
    for required in ("lat", "lon", "alt"):
        if required not in names:
            raise MissionFileError(
                f"the header lacks the column {required!r}", path=path, line=line, field="header"
            )
    return names


def _parse_row(cells: list[str], columns: tuple[str, ...] | None, *, seq: int) -> MissionItem:
    if columns is None:
        if not 3 <= len(cells) <= len(COLUMNS):
            raise MissionFileError(
                f"expected 3 to 5 columns (lat,lon,alt[,hold_s,radius_m]), got {len(cells)}",
                field="columns",
            )
        columns = COLUMNS[: len(cells)]
    elif len(cells) != len(columns):
        raise MissionFileError(
            f"expected {len(columns)} columns ({','.join(columns)}), got {len(cells)}",
            field="columns",
        )
    values = {"param1": 0.0, "param2": 0.0}
    for name, cell in zip(columns, cells, strict=True):
        field = _FIELD_OF_COLUMN[name]
        values[field] = parse_float(cell, field=field)
    return MissionItem(seq=seq, frame=FRAME_GLOBAL_RELATIVE_ALT, command=NAV_WAYPOINT, **values)


def write(mission: Mission, *, path: str | None = None) -> str:
    rows = [",".join(COLUMNS)]
    for item in mission.items:
        _check_writable(item, path=path)
        rows.append(
            ",".join(
                format_number(v)
                for v in (item.lat_deg, item.lon_deg, item.alt_m, item.param1, item.param2)
            )
        )
    return "\n".join(rows) + "\n"


def _check_writable(item: MissionItem, *, path: str | None) -> None:
    problems = []
    if item.command != NAV_WAYPOINT:
        problems.append(("command", f"command {item.command_name}"))
    if item.frame != FRAME_GLOBAL_RELATIVE_ALT:
        problems.append(("frame", f"frame {item.frame}"))
    if item.param3 != 0 or item.param4 != 0:
        problems.append(("param3", "nonzero param3/param4"))
    if not item.autocontinue:
        problems.append(("autocontinue", "autocontinue off"))
    if item.current:
        problems.append(("current", "current set"))
    if problems:
        field, what = problems[0]
        raise MissionFileError(
            f"CSV holds only NAV_WAYPOINT items in frame 3; item {item.seq} has {what} "
            "(write .waypoints or .plan instead)",
            path=path,
            field=field,
        )
