"""Mission files: read, check and write QGC WPL 110, QGroundControl .plan and CSV.

The model (`Mission`, `MissionItem`, `Home`) and the item-0 convention are described in
`core.mission.model`: seq 0 is home, kept apart in `Mission.home`; the items flown are
numbered 1..n. Formats are "wpl" (`.waypoints`, `.txt`), "plan" (`.plan`) and "csv"
(`.csv`). Reading detects the format from the content ("QGC WPL" header, a JSON object,
otherwise the extension, else CSV) unless `fmt` forces one; writing picks it from the
extension unless forced. Our writers are deterministic: parse(write(m)) == m, and
write(parse(write(m))) is byte-identical to write(m).

    mission = read_mission("survey.waypoints")          # parses and checks the limits
    write_mission(mission, "survey.plan")
"""

from __future__ import annotations

from pathlib import Path

from core.errors import MissionFileError
from core.mission.checks import check_mission
from core.mission.formats import plain_csv, qgc_plan, qgc_wpl
from core.mission.limits import MissionLimits
from core.mission.model import (
    COMMAND_NAMES,
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_MISSION,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Home,
    Mission,
    MissionItem,
    MissionOrigin,
)

__all__ = [
    "COMMAND_NAMES",
    "DO_CHANGE_SPEED",
    "FORMATS",
    "FRAME_GLOBAL",
    "FRAME_GLOBAL_INT",
    "FRAME_GLOBAL_RELATIVE_ALT",
    "FRAME_GLOBAL_RELATIVE_ALT_INT",
    "FRAME_MISSION",
    "NAV_LAND",
    "NAV_LOITER_TIME",
    "NAV_RETURN_TO_LAUNCH",
    "NAV_TAKEOFF",
    "NAV_WAYPOINT",
    "Home",
    "Mission",
    "MissionFileError",
    "MissionItem",
    "MissionLimits",
    "MissionOrigin",
    "check_mission",
    "detect_format",
    "format_for_path",
    "format_mission",
    "parse_mission",
    "read_mission",
    "write_mission",
]

_MODULES = {"wpl": qgc_wpl, "plan": qgc_plan, "csv": plain_csv}
FORMATS = tuple(_MODULES)
_EXTENSIONS = {".waypoints": "wpl", ".txt": "wpl", ".plan": "plan", ".csv": "csv"}


def _check_fmt(fmt: str) -> str:
    if fmt not in _MODULES:
        raise ValueError(f"unknown mission format {fmt!r} (known: {', '.join(FORMATS)})")
    return fmt


def format_for_path(path: str | Path) -> str:
    """The format an output file's extension asks for."""
    suffix = Path(path).suffix.lower()
    if suffix not in _EXTENSIONS:
        known = ", ".join(_EXTENSIONS)
        raise ValueError(f"cannot tell the mission format of {str(path)!r} (extensions: {known})")
    return _EXTENSIONS[suffix]


def detect_format(text: str, path: str | Path | None = None) -> str:
    """The format of a mission text: from its first characters, else its extension, else CSV."""
    start = text.lstrip("\ufeff \t\r\n")
    if start.startswith("QGC WPL"):
        return "wpl"
    if start.startswith("{"):
        return "plan"
    if path is not None and Path(path).suffix.lower() in _EXTENSIONS:
        return _EXTENSIONS[Path(path).suffix.lower()]
    return "csv"


def parse_mission(text: str, *, fmt: str | None = None, path: str = "<text>") -> Mission:
    """Parse mission text (no limit checks: see `check_mission`)."""
    fmt = _check_fmt(fmt) if fmt is not None else detect_format(text, path)
    return _MODULES[fmt].parse(text, path=path)


def format_mission(mission: Mission, fmt: str, *, path: str | None = None) -> str:
    """The text of `mission` in format `fmt`."""
    return _MODULES[_check_fmt(fmt)].write(mission, path=path)


def read_mission(
    path: str | Path,
    *,
    fmt: str | None = None,
    limits: MissionLimits | None = None,
    home: Home | None = None,
) -> Mission:
    """Read, parse and check a mission file; MissionFileError names file, line and field.

    `home` replaces the file's home for the limit checks (not in the returned mission).
    """
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise MissionFileError(f"cannot read the file: {error.strerror}", path=name) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise MissionFileError("not UTF-8 text", path=name, line=line, field="encoding") from None
    mission = parse_mission(text, fmt=fmt, path=name)
    check_mission(mission, limits, home=home)
    return mission


def write_mission(mission: Mission, path: str | Path, *, fmt: str | None = None) -> None:
    """Write `mission` to `path` in `fmt` (default: from the extension)."""
    fmt = _check_fmt(fmt) if fmt is not None else format_for_path(path)
    text = format_mission(mission, fmt, path=str(path))
    Path(path).write_text(text, encoding="utf-8", newline="")
