"""Named, bounded, persistent float parameters: what the ground station tunes.

The autopilot registers each parameter (name, default, bounds, description, optional
on-change callback); the ground-station server (`companion/param_protocol.py`) exposes
them over MAVLink's parameter protocol as REAL32 values, in registration order (the
PARAM_VALUE index). Values set at run time are saved to a JSON file (atomic write with
`os.replace`) and loaded at the next start, when the parameter is registered again.

Names follow MAVLink: 1 to 16 printable ASCII characters, no spaces.

Bounds are checked in float32, the wire's precision, so that a ground station that sets
the maximum (float32(0.3) is a little above 0.3) is not refused; the stored value is
clamped into [min, max].
"""

from __future__ import annotations

import json
import math
import os
import struct
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

MAX_NAME_LEN = 16  # MAVLink param_id is char[16]
FILE_VERSION = 2  # 2: the autopilot's ArduCopter names and units (issue 19); 1 is upgraded

ChangeCallback = Callable[[str, float], None]
Upgrade = Callable[[dict[str, float]], dict[str, float]]  # version-1 values -> version 2


class ParamError(ValueError):
    """A parameter that cannot be registered, read or set; the message says why."""


def float32(value: float) -> float:
    """The value as the wire carries it (IEEE single precision)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def check_name(name: object) -> str:
    if not isinstance(name, str) or not 1 <= len(name) <= MAX_NAME_LEN:
        raise ParamError(f"parameter name must be 1 to {MAX_NAME_LEN} characters, got {name!r}")
    if not all(33 <= ord(c) <= 126 for c in name):
        raise ParamError(f"parameter name must be printable ASCII without spaces, got {name!r}")
    return name


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    name: str
    default: float
    min: float
    max: float
    description: str
    integer: bool = False  # whole numbers only (an index, a count, a choice)
    units: str = ""
    allowed: tuple[float, ...] = ()  # when not empty, the only values accepted (a choice)

    def __post_init__(self) -> None:
        check_name(self.name)
        for field_name in ("default", "min", "max"):
            value = getattr(self, field_name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParamError(f"{self.name}: {field_name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParamError(f"{self.name}: {field_name} must be finite, got {value!r}")
        if self.min > self.max:
            raise ParamError(f"{self.name}: min {self.min!r} is above max {self.max!r}")
        if not self.min <= self.default <= self.max:
            raise ParamError(
                f"{self.name}: default {self.default!r} is outside [{self.min!r}, {self.max!r}]"
            )
        if self.integer and any(v != int(v) for v in (self.default, self.min, self.max)):
            raise ParamError(f"{self.name}: an integer parameter needs whole default and bounds")
        if self.allowed and self.default not in self.allowed:
            raise ParamError(f"{self.name}: default {self.default!r} is not one of {self.allowed}")

    def checked(self, value: float) -> float:
        """`value` made acceptable (clamped by float32 rounding only), or ParamError."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamError(f"{self.name}: value must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ParamError(f"{self.name}: value must be finite, got {value!r}")
        if not float32(self.min) <= float32(value) <= float32(self.max):
            unit = f" {self.units}" if self.units else ""
            raise ParamError(
                f"{self.name}: {value:g}{unit} is outside [{self.min:g}, {self.max:g}]{unit}"
            )
        value = min(max(float(value), self.min), self.max)
        if self.integer:
            if value != round(value):
                raise ParamError(f"{self.name}: {value:g} is not a whole number")
            value = float(round(value))
        if self.allowed and value not in self.allowed:
            accepted = ", ".join(f"{v:g}" for v in self.allowed)
            raise ParamError(f"{self.name}: {value:g} is not accepted (accepted: {accepted})")
        return value


class ParamStore:
    """The vehicle's parameters. Not thread-safe: one owner loop calls it.

    `path`: the JSON file values are loaded from (now) and saved to (on every change);
    None keeps values in memory only. A file that cannot be read raises ParamError;
    saved values that are unknown at the time are kept in the file, and saved values
    that no longer fit their parameter's bounds are ignored with a note in `warnings`.
    A version-1 file is read through `upgrade` (the owner's renames and unit changes;
    none: taken as it is) and written back as version 2 at the next change.
    """

    def __init__(self, *, path: str | Path | None = None, upgrade: Upgrade | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self._specs: dict[str, ParamSpec] = {}
        self._values: dict[str, float] = {}
        self._order: list[str] = []
        self._callbacks: dict[str, list[ChangeCallback]] = {}
        self.warnings: list[str] = []
        version, saved = _load(self.path) if self.path is not None else (FILE_VERSION, {})
        if version == 1 and upgrade is not None:
            upgraded = upgrade(saved)
            if upgraded != saved:
                self.warnings.append(f"{self.path}: version 1 file upgraded to version 2 names")
            saved = upgraded
        self._saved: dict[str, float] = saved

    # -- registration --------------------------------------------------------------
    def register(
        self,
        name: str,
        *,
        default: float,
        min: float,
        max: float,
        description: str,
        integer: bool = False,
        units: str = "",
        on_change: ChangeCallback | None = None,
    ) -> float:
        """Add a parameter; returns its value (the saved one if valid, else the default)."""
        spec = ParamSpec(
            name=name,
            default=default,
            min=min,
            max=max,
            description=description,
            integer=integer,
            units=units,
        )
        return self.add(spec, on_change=on_change)

    def add(self, spec: ParamSpec, *, on_change: ChangeCallback | None = None) -> float:
        if spec.name in self._specs:
            raise ParamError(f"parameter {spec.name!r} is already registered")
        value = float(spec.default)
        if spec.name in self._saved:
            try:
                value = spec.checked(self._saved[spec.name])
            except ParamError as exc:
                self.warnings.append(f"saved value ignored: {exc}")
        self._specs[spec.name] = spec
        self._values[spec.name] = value
        self._order.append(spec.name)
        self._callbacks[spec.name] = [on_change] if on_change is not None else []
        return value

    def subscribe(self, name: str, callback: ChangeCallback) -> None:
        """Call `callback(name, value)` after every change of `name`."""
        self._callbacks[self._known(name)].append(callback)

    # -- reading -------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._order)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __getitem__(self, name: str) -> float:
        return self._values[self._known(name)]

    def get(self, name: str) -> float:
        return self[name]

    def names(self) -> list[str]:
        return list(self._order)

    def spec(self, name: str) -> ParamSpec:
        return self._specs[self._known(name)]

    def index_of(self, name: str) -> int:
        return self._order.index(self._known(name))

    def name_at(self, index: int) -> str:
        if not 0 <= index < len(self._order):
            raise ParamError(f"parameter index {index} is outside 0..{len(self._order) - 1}")
        return self._order[index]

    # -- writing -------------------------------------------------------------------
    def set(self, name: str, value: float) -> float:
        """Set and save a parameter; returns the stored value. ParamError if refused.

        An on-change callback may refuse the value by raising ValueError; the old value
        is then restored (and the other callbacks told) and ParamError raised.
        """
        spec = self._specs[self._known(name)]
        new = spec.checked(value)
        old = self._values[name]
        if new == old:
            return old
        self._values[name] = new
        try:
            self._notify(name, new)
        except ValueError as exc:
            self._values[name] = old
            self._notify(name, old)
            raise ParamError(f"{name}: {new:g} refused: {exc}") from exc
        self.save()
        return new

    def save(self) -> None:
        """Write all values (and saved values of parameters not registered) atomically."""
        if self.path is None:
            return
        values = {**self._saved, **self._values}
        text = json.dumps({"version": FILE_VERSION, "params": values}, indent=1, sort_keys=True)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=self.path.name + ".", dir=self.path.parent)
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text + "\n")
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        self._saved = values

    # -- internals -----------------------------------------------------------------
    def _known(self, name: str) -> str:
        if name not in self._specs:
            raise ParamError(f"unknown parameter {name!r}")
        return name

    def _notify(self, name: str, value: float) -> None:
        for callback in self._callbacks[name]:
            callback(name, value)


def _load(path: Path) -> tuple[int, dict[str, float]]:
    """The file's version and its saved values by name; nothing when it does not exist."""
    if not path.exists():
        return FILE_VERSION, {}
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParamError(f"{path}: cannot read parameters: {exc}") from exc
    params = data.get("params") if isinstance(data, dict) else None
    if not isinstance(params, dict) or data.get("version") not in (1, FILE_VERSION):
        raise ParamError(
            f"{path}: not a version 1 or {FILE_VERSION} parameter file "
            f'({{"version": {FILE_VERSION}, "params": {{NAME: value}}}})'
        )
    saved: dict[str, float] = {}
    for name, value in params.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamError(f"{path}: {name!r} has a non-numeric value {value!r}")
        saved[str(name)] = float(value)
    return data["version"], saved
