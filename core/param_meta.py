"""The vehicle's parameter metadata (range, units, meaning), for the ground station.

ArduPilot publishes the metadata of its parameters as files (apm.pdef.xml, .json) that
ground stations (QGC, MAVProxy, Mission Planner) read; the vehicle sends only names and
values. quad-companion does the same: `param_meta.json` beside this module is written from
the companion's own table (`python -m companion.autopilot.param_meta`), and a unit test
(tests/unit/test_param_files.py) fails when the two differ. Names not in the file (another
vehicle's) simply have no metadata.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

PATH = Path(__file__).with_name("param_meta.json")
FILE_VERSION = 1


@dataclass(frozen=True, kw_only=True)
class ParamMeta:
    name: str
    default: float
    min: float
    max: float
    units: str
    integer: bool
    description: str
    allowed: tuple[float, ...] = ()  # when not empty, the only values accepted

    def range_text(self) -> str:
        """'50 .. 1500 cm/s', or the values accepted: '0, 1, 2, 4' (the units once)."""
        unit = f" {self.units}" if self.units else ""
        if self.allowed:
            return ", ".join(f"{v:g}" for v in self.allowed) + unit
        return f"{self.min:g} .. {self.max:g}{unit}"

    def text(self) -> str:
        """One line: range, kind, default and meaning."""
        kind = "integer" if self.integer else "real"
        return f"{self.range_text()}, {kind}, default {self.default:g}: {self.description}"


@cache
def metadata(path: Path = PATH) -> dict[str, ParamMeta]:
    """Every parameter's metadata by name (upper case, as the vehicle names them)."""
    data = json.loads(path.read_text(encoding="utf-8"))
    if data.get("version") != FILE_VERSION:
        raise ValueError(f"{path}: not a version {FILE_VERSION} parameter metadata file")
    return {
        name: ParamMeta(name=name, **{**fields, "allowed": tuple(fields.get("allowed", ()))})
        for name, fields in data["params"].items()
    }


def lookup(name: str) -> ParamMeta | None:
    return metadata().get(name.upper())
