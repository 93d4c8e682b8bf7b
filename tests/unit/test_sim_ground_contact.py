"""The simulator's ground contact (issue 17): with its companion dead, a vehicle that
crashed skated along frictionless ground at up to 32 m/s for 745 m, logging 17 000
touch-downs. A crashed vehicle now stays where it crashed, and says so once."""

from __future__ import annotations

import math

from sim.vehicle import Vehicle, VehicleConfig


def fall_over(after_s: float) -> Vehicle:
    """From 20 m: two motors high for 0.6 s (the airframe rolls over), then all four a
    little above hover, as a controller that has gone would leave them."""
    v = Vehicle(VehicleConfig(seed=1, initial_altitude_m=20.0))
    h = v.hover_pulse_ms
    for _ in range(round(after_s * v.config.imu_hz)):
        upset = v.time_s < 0.6
        v.step((h + 0.2, h + 0.2, h - 0.2, h - 0.2) if upset else (h * 1.05,) * 4)
    return v


def test_a_crashed_vehicle_stays_where_it_crashed():
    v = fall_over(4.0)
    assert v.crashed_at_s is not None
    where = v.truth.pos_ned_m
    assert where[2] == 0.0
    for _ in range(round(20.0 * v.config.imu_hz)):
        v.step((v.hover_pulse_ms * 1.05,) * 4)
    t = v.truth
    assert math.dist(t.pos_ned_m, where) < 0.01
    assert max(abs(c) for c in t.vel_ned_mps) < 1e-9
    crashes = [e for _, e in v.events if e.startswith("CRASH")]
    touchdowns = [e for _, e in v.events if "touch-down" in e or "HARD" in e]
    assert len(crashes) == 1 and len(touchdowns) <= 2, v.events[:10]


def test_a_gentle_landing_is_not_a_crash_and_the_vehicle_flies_again():
    v = Vehicle(VehicleConfig(seed=1, initial_altitude_m=0.3, noise=False))
    for _ in range(round(2.0 * v.config.imu_hz)):
        v.step(None)  # motors off: it drops 0.3 m onto its legs
    assert v.crashed_at_s is None and v.truth.on_ground
    for _ in range(round(2.0 * v.config.imu_hz)):
        v.step((v.params.pulse_max_ms,) * 4)
    assert v.truth.pos_ned_m[2] < -1.0  # lifted off again
