"""FlightController: set-point, attitude estimate and position in; four pulse widths out.

One `update` per controller period ts_s (see companion/control/__init__.py for the
whole picture). It runs the reference generators (guidance), the xy controller, the
attitude and altitude controller with its observer, and the mixer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from companion.control.attitude import HoverController, HoverWeights
from companion.control.guidance import (
    AltitudeReference,
    PathLimits,
    PathReference,
    VerticalLimits,
    YawReference,
)
from companion.control.setpoints import AttitudeSetpoint, Mission, PositionSetpoint, Setpoint
from companion.control.xy import XyController, XyWeights, tilt_from_accel
from companion.model import VehicleModel

TRAVEL_YAW_MIN_LEG_M = 2.0  # shorter legs keep the heading they have ("travel" mode)
# Below this altitude the vehicle may be standing on the ground, where it cannot follow
# its set-points: the integrators hold still (no windup before take-off or after landing).
INTEGRATE_ABOVE_M = 0.3


class AttitudeLike(Protocol):
    """What `update` reads from an attitude estimate (companion.attitude's
    AttitudeEstimate has these)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rad_s: tuple[float, float, float]  # body rates, bias removed


@dataclass(frozen=True, slots=True)
class ControlStatus:
    """What the last update did."""

    mode: str  # "attitude", "position" or "mission"
    waypoint_index: int  # waypoint being flown to (0 in "attitude" mode)
    done: bool  # holding at the last waypoint / the position set-point
    landed: bool  # landing (target altitude <= 0), down, and the thrust backed off
    position_lost: bool  # horizontal position was NaN: flew level, held altitude
    saturated: bool  # the mixer had to give something up
    tilt_limited: bool  # the xy controller asked for more than 30 degrees
    euler_ref_rad: tuple[float, float, float]
    alt_ref_m: float
    climb_ref_mps: float
    pos_ref_ne_m: tuple[float, float]
    cross_track_m: float
    along_track_m: float
    thrust_cmd_n: float  # commanded, before the mixer
    torque_cmd_nm: tuple[float, float, float]  # commanded body torques, before the mixer
    thrust_n: float  # what the mixer could give (steady state)
    torque_nm: tuple[float, float, float]


class FlightController:
    def __init__(
        self,
        *,
        model: VehicleModel | None = None,
        ts_s: float = 0.02,
        hover_weights: HoverWeights | None = None,
        xy_weights: XyWeights | None = None,
        path_limits: PathLimits | None = None,
        vertical_limits: VerticalLimits | None = None,
        yaw_rate_max_rad_s: float = math.radians(60.0),
    ) -> None:
        if not (isinstance(ts_s, int | float) and math.isfinite(ts_s) and 0 < ts_s <= 0.1):
            raise ValueError(f"ts_s must be in (0, 0.1] s, got {ts_s!r}")
        self.model = model = model or VehicleModel()
        self.ts_s = ts_s
        self.hover = HoverController(model=model, ts_s=ts_s, weights=hover_weights)
        self.xy = XyController(model=model, ts_s=ts_s, weights=xy_weights)
        self.path_limits = path_limits or PathLimits()
        self.altitude_ref = AltitudeReference(ts_s=ts_s, limits=vertical_limits)
        self.yaw_ref = YawReference(ts_s=ts_s, rate_max_rad_s=yaw_rate_max_rad_s)
        self.status: ControlStatus | None = None
        self.reset()

    def reset(self, *, on_ground: bool = True) -> None:
        """Forget the flight: integrators, observer, references and the set-point.
        on_ground: the rotors are stopped (the observer starts from there)."""
        self.hover.reset(rotors_stopped=on_ground)
        self.xy.reset()
        self.altitude_ref.reset()
        self.yaw_ref.reset()
        self._setpoint: Setpoint | None = None
        self._path: PathReference | None = None
        self._yaw_target = 0.0
        self.status = None

    def _start(self, setpoint: Setpoint, pos_ne: tuple[float, float], yaw: float) -> None:
        self._setpoint = setpoint
        self.xy.reset()
        self._path = None
        if isinstance(setpoint, Mission):
            waypoints = setpoint.waypoints
            yaw_hold = setpoint.yaw_rad
        elif isinstance(setpoint, PositionSetpoint):
            waypoints = (setpoint.as_waypoint(),)
            yaw_hold = setpoint.yaw_rad
        elif isinstance(setpoint, AttitudeSetpoint):
            return
        else:
            raise ValueError(f"unknown set-point {setpoint!r}")
        self._yaw_target = yaw if yaw_hold is None else yaw_hold
        if all(math.isfinite(v) for v in pos_ne):
            self._path = PathReference(
                waypoints=waypoints, start_ne_m=pos_ne, ts_s=self.ts_s, limits=self.path_limits
            )

    def update(
        self,
        attitude: AttitudeLike,
        pos_ned_m: Sequence[float],
        vel_ned_mps: Sequence[float],
        setpoint: Setpoint,
    ) -> np.ndarray:
        """One control period. pos_ned_m / vel_ned_mps: position (m from the origin) and
        velocity (m/s) in NED; pos_ned_m[2] is -altitude, NaN when no altitude
        measurement this period (the observer predicts). A NaN horizontal position in the
        position modes flies level and holds altitude. Returns pulse_ms (4,)."""
        roll, pitch, yaw = attitude.roll_rad, attitude.pitch_rad, attitude.yaw_rad
        rates = tuple(attitude.rates_rad_s)
        if len(pos_ned_m) != 3 or len(vel_ned_mps) != 3:
            raise ValueError(f"pos_ned_m and vel_ned_mps must have 3 elements: "
                             f"{pos_ned_m!r}, {vel_ned_mps!r}")  # fmt: skip
        if not all(math.isfinite(v) for v in (roll, pitch, yaw, *rates)):
            raise ValueError(f"attitude must be finite: {(roll, pitch, yaw, rates)!r}")
        pos_ne = (float(pos_ned_m[0]), float(pos_ned_m[1]))
        vel_ne = (float(vel_ned_mps[0]), float(vel_ned_mps[1]))
        alt_measured = -float(pos_ned_m[2])
        # Between altitude measurements the guidance uses the observer's altitude (which
        # starts at 0: the vehicle starts on the ground).
        alt = alt_measured if math.isfinite(alt_measured) else self.hover.altitude_estimate_m
        integrate = alt > INTEGRATE_ABOVE_M
        if setpoint != self._setpoint:
            self._start(setpoint, pos_ne, yaw)
        if self._path is None and not isinstance(setpoint, AttitudeSetpoint):
            self._start(setpoint, pos_ne, yaw)  # waiting for a first position
        index, done, lost, limited = 0, False, False, False
        pos_ref, cross, along = (math.nan, math.nan), math.nan, math.nan
        if isinstance(setpoint, AttitudeSetpoint):
            euler_ref = (setpoint.roll_rad, setpoint.pitch_rad, setpoint.yaw_rad)
            yaw_rate_ref = 0.0
            alt_target = setpoint.alt_m
        else:
            nav_ok = self._path is not None and all(math.isfinite(v) for v in (*pos_ne, *vel_ne))
            if nav_ok:
                pp = self._path.update(pos_ne, alt)
                a_n, a_e = self.xy.update(
                    pos_ne,
                    vel_ne,
                    pp.pos_ne_m,
                    pp.vel_ne_mps,
                    pp.accel_ne_mps2,
                    integrate=integrate,
                )
                limited = self.xy.limited
                roll_ref, pitch_ref = tilt_from_accel(a_n, a_e, yaw)  # (3.10), (3.11)
                index, done, alt_target = pp.index, pp.done, pp.alt_m
                pos_ref, cross, along = pp.pos_ne_m, pp.cross_track_m, pp.along_track_m
                if (
                    setpoint.yaw_mode == "travel"
                    and not pp.done
                    and self._path._length > TRAVEL_YAW_MIN_LEG_M
                ):
                    self._yaw_target = pp.course_rad
            else:
                roll_ref = pitch_ref = 0.0
                lost = True
                alt_target = (
                    self.altitude_ref.alt_ref_m if self.altitude_ref.alt_ref_m is not None
                    else alt
                )  # fmt: skip
            yaw_ref, yaw_rate_ref = self.yaw_ref.update(self._yaw_target, yaw)
            euler_ref = (roll_ref, pitch_ref, yaw_ref)
        alt_ref, climb_ref = self.altitude_ref.update(alt_target, alt)
        mix = self.hover.update(
            euler_rad=(roll, pitch, yaw),
            rates_rad_s=rates,
            alt_m=alt_measured,
            euler_ref_rad=euler_ref,
            alt_ref_m=alt_ref,
            climb_ref_mps=climb_ref,
            yaw_rate_ref_rad_s=yaw_rate_ref,
            integrate=integrate,
        )
        self.status = ControlStatus(
            mode=(
                "attitude"
                if isinstance(setpoint, AttitudeSetpoint)
                else "mission"
                if isinstance(setpoint, Mission)
                else "position"
            ),  # fmt: skip
            waypoint_index=index,
            done=done,
            landed=alt_target <= 0.0
            and alt < 0.15
            and self.hover.thrust_cmd_n < 0.7 * self.model.weight_n,
            position_lost=lost,
            saturated=mix.saturated,
            tilt_limited=limited,
            euler_ref_rad=euler_ref,
            alt_ref_m=alt_ref,
            climb_ref_mps=climb_ref,
            pos_ref_ne_m=pos_ref,
            cross_track_m=cross,
            along_track_m=along,
            thrust_cmd_n=self.hover.thrust_cmd_n,
            torque_cmd_nm=self.hover.torque_cmd_nm,
            thrust_n=mix.thrust_n,
            torque_nm=mix.torque_nm,
        )
        return np.array(mix.pulse_ms)
