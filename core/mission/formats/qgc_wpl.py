"""QGC WPL 110, the plain-text mission format of QGroundControl, ArduPilot and MAVProxy.

    QGC WPL 110
    <seq> <current> <frame> <command> <p1> <p2> <p3> <p4> <lat> <lon> <alt> <autocontinue>

The documented separator is a tab; reading accepts any run of spaces or tabs. Lines are
numbered seq 0, 1, 2... in order. By ArduPilot convention the seq-0 line is the home
position, not an item to fly (see `core.mission.model`): its latitude, longitude and
altitude (above mean sea level) become `Mission.home`, or None when both latitude and
longitude are 0 (ArduPilot writes zeros for an unknown home). Writing produces tabs, "\\n"
line ends, and the home line `0 1 0 16 0 0 0 0 lat lon alt 1`.
"""

from __future__ import annotations

from core.errors import MissionFileError
from core.mission.formats.numbers import format_number, parse_flag, parse_float, parse_int
from core.mission.model import FRAME_GLOBAL, NAV_WAYPOINT, Home, Mission, MissionItem, MissionOrigin

HEADER = "QGC WPL 110"
COLUMNS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "autocontinue",
)


def parse(text: str, *, path: str) -> Mission:
    lines = text.splitlines()
    header = lines[0].lstrip("\ufeff").strip() if lines else ""
    if header != HEADER:
        raise MissionFileError(
            f"expected the header {HEADER!r}, got {header[:40]!r}",
            path=path,
            line=1,
            field="header",
        )
    home: Home | None = None
    home_line: int | None = None
    items: list[MissionItem] = []
    item_lines: list[int] = []
    expected_seq = 0
    for line_number, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        try:
            values = _parse_line(raw, expected_seq)
            if expected_seq == 0:
                home_line = line_number
                if values["lat_deg"] != 0 or values["lon_deg"] != 0:
                    home = Home(
                        lat_deg=values["lat_deg"],
                        lon_deg=values["lon_deg"],
                        alt_m=values["alt_m"],
                    )
            else:
                items.append(MissionItem(**values))
                item_lines.append(line_number)
        except MissionFileError as error:
            raise error.located(path=path, line=line_number) from None
        expected_seq += 1
    if expected_seq == 0:
        raise MissionFileError(
            "no seq-0 (home) line after the header", path=path, line=1, field="seq"
        )
    origin = MissionOrigin(path=path, home_line=home_line, item_lines=tuple(item_lines))
    return Mission(items=tuple(items), home=home, origin=origin)


def _parse_line(raw: str, expected_seq: int) -> dict:
    cells = raw.split()
    if len(cells) != len(COLUMNS):
        raise MissionFileError(
            f"expected {len(COLUMNS)} columns ({' '.join(COLUMNS)}), got {len(cells)}",
            field="columns",
        )
    seq = parse_int(cells[0], field="seq")
    if seq != expected_seq:
        raise MissionFileError(f"seq {seq} out of order: expected {expected_seq}", field="seq")
    values: dict = {"seq": seq}
    values["current"] = parse_flag(cells[1], field="current")
    values["frame"] = parse_int(cells[2], field="frame")
    values["command"] = parse_int(cells[3], field="command")
    for index, name in enumerate(COLUMNS[4:11], start=4):
        values[name] = parse_float(cells[index], field=name)
    values["autocontinue"] = parse_flag(cells[11], field="autocontinue")
    return values


def write(mission: Mission, *, path: str | None = None) -> str:
    home = mission.home
    home_values = (home.lat_deg, home.lon_deg, home.alt_m) if home else (0.0, 0.0, 0.0)
    rows = [HEADER]
    rows.append(
        "\t".join(
            ["0", "1", str(FRAME_GLOBAL), str(NAV_WAYPOINT), "0", "0", "0", "0"]
            + [format_number(v) for v in home_values]
            + ["1"]
        )
    )
    for item in mission.items:
        cells = [str(item.seq), str(int(item.current)), str(item.frame), str(item.command)]
        cells += [
            format_number(v)
            for v in (
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.lat_deg,
                item.lon_deg,
                item.alt_m,
            )
        ]
        cells.append(str(int(item.autocontinue)))
        rows.append("\t".join(cells))
    return "\n".join(rows) + "\n"
