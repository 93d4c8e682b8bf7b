"""Flight control of the report's quad-rotor (chapter 7, 18.3, 23.3): one facade.

    from companion.control import FlightController, Mission, Waypoint, PositionSetpoint

    fc = FlightController(model=VehicleModel(), ts_s=0.02)     # gains designed here, once
    setpoint = Mission(waypoints=(Waypoint(north_m=100, east_m=0, alt_m=10),))
    every ts_s:
        pulse_ms = fc.update(estimate, pos_ned_m, vel_ned_mps, setpoint)   # ndarray (4,)
        fc.status        # ControlStatus: waypoint index, done, references, saturation,
                         # commanded thrust and torques (the static Kalman filter's input)
    fc.reset(on_ground=True)                                    # before a new flight

`estimate` is anything with roll_rad, pitch_rad, yaw_rad (rad) and rates_rad_s (body
rates, rad/s), such as companion.attitude's AttitudeEstimate. `pos_ned_m`, `vel_ned_mps`
are the GPS filter's NED position and velocity (m, m/s from the home origin);
-pos_ned_m[2] is the altitude (sonar, barometer or filter), NaN when there is no new
altitude measurement this period. `pulse_ms` are the four motors' pulse widths in
0.9..2.0 ms, motors numbered as docs/ARCHITECTURE.md (1 front, 2 left, 3 back, 4 right).

Set-points (`companion.control.setpoints`):
- `AttitudeSetpoint(roll_rad, pitch_rad, yaw_rad, alt_m)`: attitude steps, altitude hold;
- `PositionSetpoint(north_m, east_m, alt_m, yaw_rad=None, yaw_mode="hold",
  speed_mps=5, acceptance_m=1)`: go along the straight line to the point and hold there;
  a PositionSetpoint at the current position is position hold; alt_m=0 lands;
- `Mission(waypoints=(Waypoint(north_m, east_m, alt_m, speed_mps=5, acceptance_m=1), ...),
  yaw_mode="travel")`: fly the legs in order, hold at the last.
A set-point equal to the previous one continues; a different one starts from where the
vehicle is. yaw_mode "travel" faces the direction of each leg, "hold" keeps yaw_rad (or
the heading at the start). A target altitude <= 0 lands: the descent slows to 0.4 m/s
below 2 m and, once down, the thrust backs off (status.landed turns true); the companion
then disarms. Below 0.3 m of altitude the integrators hold still (the vehicle may be on
the ground, where it cannot follow its set-points).

Inside, per period (all gains computed at construction from `companion.model`):
guidance (`guidance`: path point, altitude and yaw references with their rate limits:
climb 2 m/s, descent 1 m/s, 0.4 m/s below 2 m, yaw 60 deg/s) -> `xy` (DLQR with integral
on 23.3/23.4 -> horizontal acceleration -> roll/pitch by inverting 3.10/3.11, tilt
limit 30 deg) -> `attitude` (DLQR with integral on roll, pitch, yaw, altitude (18.3),
Bryson weights, observer with Butterworth poles for the rotor speeds and the climb rate,
thrust / (cos roll cos pitch), anti-windup) -> `mixer` (thrust and torques -> rotor
speeds -> pulses; when saturated roll/pitch first, then thrust, then yaw).
"""

from companion.control.attitude import HoverController, HoverWeights
from companion.control.flight import ControlStatus, FlightController
from companion.control.guidance import PathLimits, VerticalLimits
from companion.control.mixer import Mixer, MixResult
from companion.control.setpoints import AttitudeSetpoint, Mission, PositionSetpoint, Waypoint
from companion.control.xy import XyController, XyWeights, tilt_from_accel

__all__ = [
    "AttitudeSetpoint",
    "ControlStatus",
    "FlightController",
    "HoverController",
    "HoverWeights",
    "Mission",
    "Mixer",
    "MixResult",
    "PathLimits",
    "PositionSetpoint",
    "VerticalLimits",
    "Waypoint",
    "XyController",
    "XyWeights",
    "tilt_from_accel",
]
