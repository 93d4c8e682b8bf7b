"""Vehicle parameters over a `Link` (mavlink.io, services/parameter).

List: PARAM_REQUEST_LIST, then every PARAM_VALUE (param_index of param_count); indices still
missing after a quiet `param_timeout_s` are asked for one by one with PARAM_REQUEST_READ, at
most `param_tries` rounds. Get: PARAM_REQUEST_READ by name, `param_tries` tries (an unknown
name is refused sooner: `PROBE_ROUNDS`). Set: PARAM_SET with the parameter's own type,
confirmed by the PARAM_VALUE the vehicle sends back, `param_tries` tries; a vehicle that
answers with another value has refused. Integer parameters (MAV_PARAM_TYPE_INT*) travel in
the encoding the vehicle declares in AUTOPILOT_VERSION (asked for once per link):
ArduPilot's cast (the float of the integer, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST) or
PX4's bytewise (the integer's bytes, ..._PARAM_ENCODE_BYTEWISE); a vehicle that declares
neither, or does not answer, is taken to cast (ArduPilot's rule, and this companion's
default).

Files (QGC `.params`, MAVProxy's `NAME VALUE`): `gcs/param_files.py`. Metadata (range,
units, meaning) of the companion's parameters: `core/param_meta.py`, added to refusals.
"""

from __future__ import annotations

import difflib
import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkTimeout, VehicleRefused
from core.mavlink import (
    PARAM_CAST,
    PARAM_INTEGER_TYPES,
    param_encoding,
    param_from_wire,
    param_to_wire,
)
from core.mission.formats.numbers import format_number
from core.param_meta import lookup, metadata
from gcs.link import Link

_INTEGER_TYPES = PARAM_INTEGER_TYPES
# An unknown name is not answered (ArduPilot's rule, and this companion's): after the first
# silence each request goes with a read of index 0; when that is answered and the name is
# not, PROBE_ROUNDS times, the name is refused at once instead of after every retry.
PROBE_ROUNDS = 2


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


def vehicle_param_encoding(link: Link) -> str:
    """ "cast" or "bytewise", from the vehicle's AUTOPILOT_VERSION (asked once per link)."""
    if link.param_encoding is None:
        sysid, compid = link.target
        link.mav.command_long_send(sysid, compid, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                   mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0,
                                   0)  # fmt: skip
        msg = link.wait_for({"AUTOPILOT_VERSION"}, link.timing.param_timeout_s)
        link.param_encoding = param_encoding(msg.capabilities) if msg else PARAM_CAST
    return link.param_encoding


def _param_value(msg, encoding: str) -> ParamValue:
    value = param_from_wire(float(msg.param_value), msg.param_type, encoding)
    return ParamValue(name=msg.param_id, value=value, param_type=msg.param_type)


def param_list(link: Link) -> dict[str, ParamValue]:
    encoding = vehicle_param_encoding(link)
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
                values[msg.param_index] = _param_value(msg, encoding)
            if len(values) == count:
                return {p.name: p for p in sorted(values.values(), key=lambda p: p.name)}
    if count is None:
        raise link.unanswered(
            LinkTimeout(
                f"no PARAM_VALUE after {timing.param_tries} parameter list requests of "
                f"{timing.param_timeout_s:g} s"
            )
        )
    raise LinkTimeout(
        f"parameter list incomplete: {len(values)} of {count} after {timing.param_tries} rounds"
    )


def param_get(link: Link, name: str) -> ParamValue:
    check_name(name)
    encoding = vehicle_param_encoding(link)
    sysid, compid = link.target
    timing = link.timing
    answered = 0  # rounds in which the vehicle answered the probe but not the name
    for attempt in range(timing.param_tries):
        link.mav.param_request_read_send(sysid, compid, name.encode("ascii"), -1)
        if attempt:  # after one silence: does the vehicle answer parameter reads at all?
            link.mav.param_request_read_send(sysid, compid, b"", 0)
        probing = attempt > 0
        msg = link.wait_for(
            {"PARAM_VALUE"},
            timing.param_timeout_s,
            lambda m, probing=probing: m.param_id == name or (probing and m.param_index == 0),
        )
        if msg is not None and msg.param_id == name:
            return _param_value(msg, encoding)
        if msg is not None:  # the probe's answer came, after the name's place in line
            answered += 1
            if answered == PROBE_ROUNDS:
                raise VehicleRefused(
                    f"no parameter {name!r}: the vehicle answers parameter reads but not "
                    f"this name ({attempt + 1} requests){_did_you_mean(name)}"
                )
    raise link.unanswered(
        VehicleRefused(
            f"no parameter {name!r}: no PARAM_VALUE after {timing.param_tries} requests of "
            f"{timing.param_timeout_s:g} s{_did_you_mean(name)}"
        )
    )


def _did_you_mean(name: str) -> str:
    close = difflib.get_close_matches(name.upper(), list(metadata()), n=3, cutoff=0.7)
    return f" (did you mean {' or '.join(close)}?)" if close else ""


def range_hint(name: str) -> str:
    """' (range 50 .. 1500 cm/s)' for a parameter with metadata, else ''."""
    meta = lookup(name)
    return f" (range {meta.range_text()})" if meta is not None else ""


def param_set(
    link: Link, name: str, value: float, *, current: ParamValue | None = None
) -> ParamValue:
    """Set `name` to `value` and return the value the vehicle confirmed."""
    check_name(name)
    if not math.isfinite(value):
        raise ValueError(f"parameter value must be finite, got {value!r}")
    current = current if current is not None else param_get(link, name)
    if current.param_type in _INTEGER_TYPES and not float(value).is_integer():
        raise ValueError(
            f"{name} is an integer parameter; {value!r} is not an integer{range_hint(name)}"
        )
    encoding = vehicle_param_encoding(link)
    sysid, compid = link.target
    timing = link.timing
    wanted = _as_float32(value)
    raw = param_to_wire(value, current.param_type, encoding)
    for _ in range(timing.param_tries):
        link.mav.param_set_send(sysid, compid, name.encode("ascii"), raw, current.param_type)
        msg = link.wait_for({"PARAM_VALUE"}, timing.param_timeout_s, lambda m: m.param_id == name)
        if msg is None:
            continue
        confirmed = _param_value(msg, encoding)
        if _as_float32(confirmed.value) != wanted:
            raise VehicleRefused(
                f"{name}: asked for {format_number(value)}, the vehicle kept {confirmed.text}"
                + range_hint(name)
            )
        return confirmed
    raise LinkTimeout(
        f"{name}: no PARAM_VALUE confirming the new value after {timing.param_tries} tries of "
        f"{timing.param_timeout_s:g} s"
    )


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
