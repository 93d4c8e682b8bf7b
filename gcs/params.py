"""Vehicle parameters over a `Link` (mavlink.io, services/parameter), and parameter files.

List: PARAM_REQUEST_LIST, then every PARAM_VALUE (param_index of param_count); indices
still missing after a quiet `param_timeout_s` are asked for one by one with
PARAM_REQUEST_READ, at most `param_tries` rounds. Get: PARAM_REQUEST_READ by name,
`param_tries` tries. Set: PARAM_SET with the parameter's own type, confirmed by the
PARAM_VALUE the vehicle sends back, `param_tries` tries; a vehicle that answers with
another value has refused. Values travel as floats with ArduPilot's encoding (an integer
parameter's value is the float of the integer), which the companion uses.

Files: one `NAME VALUE` a line (MAVProxy's format; `NAME,VALUE` as Mission Planner
writes is read too), `#` comments.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkTimeout, VehicleRefused
from core.mission.formats.numbers import format_number
from gcs.link import Link

_INTEGER_TYPES = frozenset(
    {
        mavlink2.MAV_PARAM_TYPE_UINT8,
        mavlink2.MAV_PARAM_TYPE_INT8,
        mavlink2.MAV_PARAM_TYPE_UINT16,
        mavlink2.MAV_PARAM_TYPE_INT16,
        mavlink2.MAV_PARAM_TYPE_UINT32,
        mavlink2.MAV_PARAM_TYPE_INT32,
    }
)


@dataclass(frozen=True, kw_only=True)
class ParamValue:
    name: str
    value: float
    param_type: int

    @property
    def text(self) -> str:
        if self.param_type in _INTEGER_TYPES and float(self.value).is_integer():
            return str(int(self.value))
        return format_number(self.value)


def check_name(name: str) -> str:
    if not (
        isinstance(name, str)
        and 1 <= len(name) <= 16
        and name.isascii()
        and name.isprintable()
        and " " not in name
    ):
        raise ValueError(f"parameter name {name!r} must be 1 to 16 printable ASCII characters")
    return name


def _as_float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _param_value(msg) -> ParamValue:
    return ParamValue(name=msg.param_id, value=float(msg.param_value), param_type=msg.param_type)


def param_list(link: Link) -> dict[str, ParamValue]:
    sysid, compid = link.target
    timing = link.timing
    values: dict[int, ParamValue] = {}
    count: int | None = None
    for _ in range(timing.param_tries):
        if count is None:
            link.mav.param_request_list_send(sysid, compid)
        else:
            for index in sorted(set(range(count)) - set(values)):
                link.mav.param_request_read_send(sysid, compid, b"", index)
        while True:
            msg = link.wait_for({"PARAM_VALUE"}, timing.param_timeout_s)
            if msg is None:
                break
            count = msg.param_count
            if 0 <= msg.param_index < count:
                values[msg.param_index] = _param_value(msg)
            if len(values) == count:
                return {p.name: p for p in sorted(values.values(), key=lambda p: p.name)}
    if count is None:
        raise LinkTimeout(
            f"no PARAM_VALUE after {timing.param_tries} parameter list requests of "
            f"{timing.param_timeout_s:g} s"
        )
    raise LinkTimeout(
        f"parameter list incomplete: {len(values)} of {count} after {timing.param_tries} rounds"
    )


def param_get(link: Link, name: str) -> ParamValue:
    check_name(name)
    sysid, compid = link.target
    timing = link.timing
    for _ in range(timing.param_tries):
        link.mav.param_request_read_send(sysid, compid, name.encode("ascii"), -1)
        msg = link.wait_for({"PARAM_VALUE"}, timing.param_timeout_s, lambda m: m.param_id == name)
        if msg is not None:
            return _param_value(msg)
    raise VehicleRefused(
        f"no parameter {name!r}: no PARAM_VALUE after {timing.param_tries} requests of "
        f"{timing.param_timeout_s:g} s"
    )


def param_set(
    link: Link, name: str, value: float, *, current: ParamValue | None = None
) -> ParamValue:
    """Set `name` to `value` and return the value the vehicle confirmed."""
    check_name(name)
    if not math.isfinite(value):
        raise ValueError(f"parameter value must be finite, got {value!r}")
    current = current if current is not None else param_get(link, name)
    if current.param_type in _INTEGER_TYPES and not float(value).is_integer():
        raise ValueError(f"{name} is an integer parameter; {value!r} is not an integer")
    sysid, compid = link.target
    timing = link.timing
    wanted = _as_float32(value)
    for _ in range(timing.param_tries):
        link.mav.param_set_send(sysid, compid, name.encode("ascii"), value, current.param_type)
        msg = link.wait_for({"PARAM_VALUE"}, timing.param_timeout_s, lambda m: m.param_id == name)
        if msg is None:
            continue
        confirmed = _param_value(msg)
        if _as_float32(confirmed.value) != wanted:
            raise VehicleRefused(
                f"{name}: asked for {format_number(value)}, the vehicle kept {confirmed.text}"
            )
        return confirmed
    raise LinkTimeout(
        f"{name}: no PARAM_VALUE confirming the new value after {timing.param_tries} tries of "
        f"{timing.param_timeout_s:g} s"
    )


def format_param_file(params: dict[str, ParamValue]) -> str:
    return "".join(f"{p.name} {p.text}\n" for p in sorted(params.values(), key=lambda p: p.name))


def read_param_file(path: str | Path) -> dict[str, float]:
    """NAME VALUE (or NAME,VALUE) lines; ValueError naming the file and line."""
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot read the parameter file: {error}") from None
    values: dict[str, float] = {}
    for line_number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cells = line.replace(",", " ").split()
        if len(cells) != 2:
            raise ValueError(f"{path}:{line_number}: expected NAME VALUE, got {raw!r}")
        name, value_text = cells
        try:
            check_name(name)
            value = float(value_text)
        except ValueError as error:
            raise ValueError(f"{path}:{line_number}: {error}") from None
        if not math.isfinite(value):
            raise ValueError(f"{path}:{line_number}: value {value_text!r} is not finite")
        values[name] = value
    return values


def load_params(link: Link, values: dict[str, float], *, progress=None) -> int:
    """Set every parameter of `values` that differs on the vehicle; returns how many changed.

    All names are checked against the vehicle's list before anything is set.
    """
    on_vehicle = param_list(link)
    unknown = sorted(set(values) - set(on_vehicle))
    if unknown:
        raise VehicleRefused(f"the vehicle has no parameter {', '.join(unknown)}")
    changed = 0
    for name, value in values.items():
        current = on_vehicle[name]
        if _as_float32(current.value) == _as_float32(value):
            continue
        param_set(link, name, value, current=current)
        changed += 1
        if progress is not None:
            progress(name, value)
    return changed
