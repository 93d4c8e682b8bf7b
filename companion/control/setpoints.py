"""What the companion asks the flight controller for (one of three set-points).

- `AttitudeSetpoint`: roll, pitch, yaw and altitude directly (manual flight, tests).
- `PositionSetpoint`: go to a point along the straight line from where the vehicle is,
  and hold there (position hold is a PositionSetpoint at the current position).
- `Mission`: a list of `Waypoint`s flown leg by leg along the straight lines between
  them, holding at the last.

Positions are NED metres from the controller's origin (the companion's home), altitude
is up (alt_m = -down). Set-points are frozen dataclasses: passing an equal one again
continues the flight; passing a different one starts it anew from where the vehicle is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

YAW_MODES = ("hold", "travel")


def _finite(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _positive(name: str, value: float) -> None:
    _finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class AttitudeSetpoint:
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("roll_rad", "pitch_rad", "yaw_rad", "alt_m"):
            _finite(name, getattr(self, name))


@dataclass(frozen=True, kw_only=True)
class Waypoint:
    north_m: float
    east_m: float
    alt_m: float
    speed_mps: float = 5.0  # speed limit on the leg that ends here
    acceptance_m: float = 1.0  # reached when this close (horizontally)

    def __post_init__(self) -> None:
        for name in ("north_m", "east_m", "alt_m"):
            _finite(name, getattr(self, name))
        _positive("speed_mps", self.speed_mps)
        _positive("acceptance_m", self.acceptance_m)


@dataclass(frozen=True, kw_only=True)
class PositionSetpoint:
    north_m: float
    east_m: float
    alt_m: float
    yaw_rad: float | None = None  # "hold" mode: this heading (None: the current one)
    yaw_mode: str = "hold"  # or "travel": face the direction of travel
    speed_mps: float = 5.0
    acceptance_m: float = 1.0

    def __post_init__(self) -> None:
        Waypoint(
            north_m=self.north_m,
            east_m=self.east_m,
            alt_m=self.alt_m,
            speed_mps=self.speed_mps,
            acceptance_m=self.acceptance_m,
        )
        if self.yaw_rad is not None:
            _finite("yaw_rad", self.yaw_rad)
        if self.yaw_mode not in YAW_MODES:
            raise ValueError(f"yaw_mode must be one of {YAW_MODES}, got {self.yaw_mode!r}")

    def as_waypoint(self) -> Waypoint:
        return Waypoint(
            north_m=self.north_m,
            east_m=self.east_m,
            alt_m=self.alt_m,
            speed_mps=self.speed_mps,
            acceptance_m=self.acceptance_m,
        )


@dataclass(frozen=True, kw_only=True)
class Mission:
    waypoints: tuple[Waypoint, ...]
    yaw_mode: str = "travel"  # or "hold": keep the heading the mission started with
    yaw_rad: float | None = None  # heading for "hold" (None: the current one)

    def __post_init__(self) -> None:
        wps = tuple(self.waypoints)
        if not wps or not all(isinstance(w, Waypoint) for w in wps):
            raise ValueError(f"a mission needs one or more Waypoints, got {self.waypoints!r}")
        object.__setattr__(self, "waypoints", wps)
        if self.yaw_mode not in YAW_MODES:
            raise ValueError(f"yaw_mode must be one of {YAW_MODES}, got {self.yaw_mode!r}")
        if self.yaw_rad is not None:
            _finite("yaw_rad", self.yaw_rad)


Setpoint = AttitudeSetpoint | PositionSetpoint | Mission
