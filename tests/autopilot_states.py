"""FlightAutopilot in chosen states, without the pipeline: for tests of its commands.

`ready()` is on the ground, disarmed, with a converged estimate, a GPS fix and home set
(what arming needs); `armed_on_ground()` and `flying()` follow from it by the autopilot's
own commands and a few control steps, never by writing its state directly, except
`flying()`'s landing detector, which is told the vehicle is 10 m up.
"""

from __future__ import annotations

from companion.autopilot import FlightAutopilot, NavState

HOME = (47.397742, 8.545594, 488.0)


def nav(time_s: float = 10.0, *, down_m: float = 0.0, landed: bool = True, **changes) -> NavState:
    base = dict(time_s=time_s, pos_ned_m=(0.0, 0.0, down_m), vel_ned_mps=(0.0, 0.0, 0.0),
                position_valid=True, gps_ok=True, estimator_ok=True, landed=landed)  # fmt: skip
    base.update(changes)
    return NavState(**base)


def ready(**params) -> FlightAutopilot:
    ap = FlightAutopilot(params=params or None)
    ap.home = HOME
    ap.step(nav(), wall_time_s=10.0, yaw_rad=0.0)
    return ap


def armed_on_ground(**params) -> FlightAutopilot:
    ap = ready(**params)
    assert ap.command(400, (1.0,)).accepted
    ap.step(nav(10.02), wall_time_s=10.02, yaw_rad=0.0)
    return ap


def flying(**params) -> FlightAutopilot:
    ap = armed_on_ground(**params)
    assert ap.command(22, (0, 0, 0, 0, 0, 0, 10.0)).accepted
    ap.step(nav(10.04, down_m=-10.0, landed=False), wall_time_s=10.04, yaw_rad=0.0)
    ap.step(nav(10.06, down_m=-10.0, landed=False), wall_time_s=10.06, yaw_rad=0.0)
    assert ap.s.landed_state == 2 and ap.s.mode == "guided"
    return ap


STATES = {"ready": ready, "armed_on_ground": armed_on_ground, "flying": flying}
