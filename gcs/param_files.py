"""Parameter files, both ways: QGroundControl's `.params` and MAVProxy's `NAME VALUE` lines.

- QGC ("Tools > Save to file"): `#` comment lines, then one parameter a line, five
  tab-separated fields: vehicle id, component id, name, value, MAV_PARAM_TYPE (9 REAL32,
  6 INT32, ...); QGC writes a real value with 18 decimals and an integer as an integer.
- MAVProxy (`param save`): `NAME VALUE` a line, `#` comments; Mission Planner's
  `NAME,VALUE` is read too.

On save the extension decides (`.params` is QGC's, anything else MAVProxy's); on load the
content does (a line of five tab-separated fields is QGC's). A bad file is refused
before anything is sent, with one ValueError naming the file and the line.
"""

from __future__ import annotations

import math
from pathlib import Path

from core.mavlink import PARAM_INTEGER_TYPES
from gcs.params import ParamValue, check_name

QGC = "qgc"
MAVPROXY = "mavproxy"
FORMATS = (QGC, MAVPROXY)
QGC_SUFFIX = ".params"
MAV_PARAM_TYPES = range(1, 11)  # UINT8 .. REAL64


def format_for(path: str | Path) -> str:
    """The format a file is saved in: from its extension."""
    return QGC if Path(path).suffix.lower() == QGC_SUFFIX else MAVPROXY


def format_mavproxy(params: dict[str, ParamValue]) -> str:
    return "".join(f"{p.name} {p.text}\n" for p in _sorted(params))


def format_qgc(params: dict[str, ParamValue], *, sysid: int, compid: int) -> str:
    lines = [
        f"# Onboard parameters for Vehicle {sysid}",
        "#",
        "# Vehicle-Id Component-Id Name Value Type",
    ]
    for p in _sorted(params):
        integer = p.param_type in PARAM_INTEGER_TYPES and float(p.value).is_integer()
        value = str(int(p.value)) if integer else f"{p.value:.18f}"
        lines.append(f"{sysid}\t{compid}\t{p.name}\t{value}\t{p.param_type}")
    return "\n".join(lines) + "\n"


def write_param_file(
    path: str | Path, params: dict[str, ParamValue], *, sysid: int = 1, compid: int = 1
) -> str:
    """Write `params` in the format the extension names; returns that format."""
    fmt = format_for(path)
    text = format_qgc(params, sysid=sysid, compid=compid) if fmt == QGC else format_mavproxy(params)
    Path(path).write_text(text, encoding="utf-8")
    return fmt


def read_param_file(path: str | Path) -> dict[str, float]:
    """NAME -> value from a QGC or MAVProxy file; ValueError naming the file and line."""
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot read the parameter file: {error}") from None
    rows = [
        (number, line)
        for number, raw in enumerate(text.splitlines(), start=1)
        if (line := raw.split("#", 1)[0].strip())
    ]
    qgc = any(len(line.split("\t")) == 5 for _, line in rows)
    values: dict[str, float] = {}
    for number, line in rows:
        where = f"{path}:{number}"
        name, value = _qgc_row(line, where) if qgc else _mavproxy_row(line, where)
        if name in values:
            raise ValueError(f"{where}: {name} is listed twice")
        values[name] = value
    return values


def _mavproxy_row(line: str, where: str) -> tuple[str, float]:
    cells = line.replace(",", " ").split()
    if len(cells) != 2:
        raise ValueError(f"{where}: expected NAME VALUE, got {line!r}")
    return _checked_name(cells[0], where), _number(cells[1], where)


def _qgc_row(line: str, where: str) -> tuple[str, float]:
    cells = [c.strip() for c in line.split("\t")]
    if len(cells) != 5:
        raise ValueError(
            f"{where}: expected vehicle-id, component-id, name, value and type separated "
            f"by tabs (QGC .params), got {line!r}"
        )
    ids, name_text, value_text, type_text = cells[:2], cells[2], cells[3], cells[4]
    if not all(c.isdigit() and 0 <= int(c) <= 255 for c in ids):
        raise ValueError(f"{where}: vehicle and component ids must be 0..255, got {ids}")
    name, value = _checked_name(name_text, where), _number(value_text, where)
    if not (type_text.isdigit() and int(type_text) in MAV_PARAM_TYPES):
        raise ValueError(f"{where}: {name}: type {type_text!r} is not a MAV_PARAM_TYPE (1..10)")
    if int(type_text) in PARAM_INTEGER_TYPES and not value.is_integer():
        raise ValueError(f"{where}: {name} is an integer (type {type_text}), got {value_text}")
    return name, value


def _checked_name(text: str, where: str) -> str:
    try:
        return check_name(text)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: value {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: value {text!r} is not finite")
    return value


def _sorted(params: dict[str, ParamValue]) -> list[ParamValue]:
    return sorted(params.values(), key=lambda p: p.name)
