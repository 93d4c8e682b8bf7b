"""The autopilot's commands, modes and failsafes, on the real pipeline flying the real
simulated vehicle in process (the MAVLink side is tested over UDP elsewhere)."""

from __future__ import annotations

import math

import pytest

from companion.autopilot import DENIED, UNSUPPORTED
from core.geodesy import ned2geodetic
from core.mission.plan import MissionItem
from sim.vehicle import Faults, VehicleConfig, Window
from sitl.closed_loop import PipelineFlight

ARM, TAKEOFF, LAND, RTL, START, SET_MODE, GOTO = 400, 22, 21, 20, 300, 176, 192


@pytest.fixture(scope="module")
def hovering() -> PipelineFlight:
    f = PipelineFlight()
    f.heartbeats = True
    f.take_off(10.0)
    f.run(3.0)
    return f


def waypoint(seq, north, east, alt, home, frame=3):
    lat, lon, _ = ned2geodetic(north, east, 0.0, *home)
    return MissionItem(seq=seq, frame=frame, command=16, lat_deg=float(lat),
                       lon_deg=float(lon), alt_m=alt)  # fmt: skip


def test_arming_is_refused_with_a_reason_until_the_vehicle_is_ready():
    f = PipelineFlight()
    r = f.autopilot.command(ARM, (1.0,))
    assert r.result == DENIED and "no sensor data" in r.reason
    f.run(3.0)  # calibrating the gyro, estimator not yet converged
    r = f.autopilot.command(ARM, (1.0,))
    assert r.result == DENIED and "estimator" in r.reason
    assert f.arm_when_ready().accepted
    assert f.autopilot.s.armed


def test_commands_that_need_flight_are_refused_on_the_ground():
    f = PipelineFlight()
    f.run(1.0)
    for cmd in (LAND, RTL):
        r = f.autopilot.command(cmd, ())
        assert r.result == DENIED and "not flying" in r.reason
    assert f.autopilot.command(TAKEOFF, (0, 0, 0, 0, 0, 0, 10)).result == DENIED  # not armed
    assert f.autopilot.command(START, ()).result == DENIED  # no mission
    assert f.autopilot.command(31337, ()).result == UNSUPPORTED


def test_take_off_reaches_the_altitude_and_holds(hovering):
    f = hovering.copy()
    f.run(5.0)
    assert -f.vehicle.truth.pos_ned_m[2] == pytest.approx(10.0, abs=0.6)
    assert f.distance_from_home_m() < 3.0
    assert f.autopilot.s.landed_state == 2


def test_disarm_in_flight_is_refused_unless_forced(hovering):
    f = hovering.copy()
    r = f.autopilot.command(ARM, (0.0,))
    assert r.result == DENIED and "not landed" in r.reason
    assert f.autopilot.s.armed
    assert f.autopilot.command(ARM, (0.0, 21196.0)).accepted
    assert not f.autopilot.s.armed


def test_goto_flies_to_the_point_and_land_lands_and_disarms(hovering):
    f = hovering.copy()
    home = f.autopilot.home
    lat, lon, _ = ned2geodetic(30.0, -20.0, 0.0, *home)
    assert f.autopilot.command(GOTO, (0, 0, 0, 0, float(lat), float(lon), 12.0), frame=6).accepted
    f.run(25.0)
    n, e, d = f.vehicle.truth.pos_ned_m
    assert math.hypot(n - 30.0, e + 20.0) < 2.0 and -d == pytest.approx(12.0, abs=0.8)
    assert f.autopilot.command(LAND, ()).accepted
    assert f.run(40.0, until=lambda g: not g.autopilot.s.armed)
    assert f.vehicle.on_ground and not f.vehicle.hard_landings
    assert "landed" in f.texts()


def test_goto_outside_the_geofence_is_refused(hovering):
    f = hovering.copy()
    lat, lon, _ = ned2geodetic(5000.0, 0.0, 0.0, *f.autopilot.home)
    r = f.autopilot.command(GOTO, (0, 0, 0, 0, float(lat), float(lon), 10.0), frame=6)
    assert r.result == DENIED and "geofence" in r.reason


def test_mission_flies_its_waypoints_and_returns_home(hovering):
    f = hovering.copy()
    home = f.autopilot.home
    items = [MissionItem(seq=0, frame=0, command=16, lat_deg=home[0], lon_deg=home[1],
                         alt_m=home[2]),
             waypoint(1, 25.0, 0.0, 10.0, home), waypoint(2, 25.0, 25.0, 12.0, home),
             MissionItem(seq=3, frame=2, command=20)]  # fmt: skip
    assert f.autopilot.replace_mission(items) == (0, "")
    assert f.autopilot.command(START, ()).accepted
    reached = []

    def done(g):
        reached.extend(e.seq for e in g.autopilot.drain_events() if e.kind == "reached")
        return not g.autopilot.s.armed

    assert f.run(120.0, until=done)
    assert reached == [1, 2, 3]
    assert f.distance_from_home_m() < 3.0 and f.vehicle.on_ground


def test_bad_mission_is_refused_and_the_old_one_kept(hovering):
    f = hovering.copy()
    home = f.autopilot.home
    good = [waypoint(0, 10.0, 0.0, 10.0, home)]
    assert f.autopilot.replace_mission(good)[0] == 0
    too_high = [waypoint(0, 10.0, 0.0, 500.0, home)]
    result, reason = f.autopilot.replace_mission(too_high)
    assert result == 12 and "ceiling" in reason  # MAV_MISSION_INVALID_PARAM7
    too_far = [waypoint(0, 9000.0, 0.0, 10.0, home)]
    result, reason = f.autopilot.replace_mission(too_far)
    assert result == 10 and "geofence" in reason  # MAV_MISSION_INVALID_PARAM5_X
    assert f.autopilot.mission_items() == good


def test_ground_station_silence_fires_return_and_the_vehicle_lands_home(hovering):
    f = hovering.copy()
    lat, lon, _ = ned2geodetic(30.0, 0.0, 0.0, *f.autopilot.home)
    f.autopilot.command(GOTO, (0, 0, 0, 0, float(lat), float(lon), 10.0), frame=6)
    f.run(10.0)
    f.heartbeats = False
    assert f.run(8.0, until=lambda g: g.autopilot.s.mode == "return")
    assert any("FAILSAFE gcs" in t for t in f.texts())
    assert f.run(90.0, until=lambda g: not g.autopilot.s.armed)
    assert f.distance_from_home_m() < 3.0


def test_gps_loss_holds_on_dead_reckoning_and_resumes(hovering):
    f = hovering.copy()
    t0 = f.t
    f.vehicle.config = VehicleConfig(
        **{**f.vehicle.config.__dict__, "faults": Faults(gps_loss=(Window(t0 + 1, t0 + 9),))}
    )
    lat, lon, _ = ned2geodetic(40.0, 0.0, 0.0, *f.autopilot.home)
    f.autopilot.command(GOTO, (0, 0, 0, 0, float(lat), float(lon), 10.0), frame=6)
    assert f.run(6.0, until=lambda g: g.autopilot.s.mode == "hold")
    assert f.autopilot.s.armed
    assert f.run(10.0, until=lambda g: g.autopilot.s.mode == "guided")
    f.run(20.0)
    n, _, _ = f.vehicle.truth.pos_ned_m
    assert n == pytest.approx(40.0, abs=3.0)


def test_position_lost_for_too_long_lands(hovering):
    f = hovering.copy()
    t0 = f.t
    f.vehicle.config = VehicleConfig(
        **{**f.vehicle.config.__dict__, "faults": Faults(gps_loss=(Window(t0, t0 + 300),))}
    )
    assert f.run(120.0, until=lambda g: g.autopilot.s.mode == "land")
    assert any("FAILSAFE position" in t for t in f.texts())
    assert f.run(60.0, until=lambda g: not g.autopilot.s.armed)


def test_low_battery_returns_and_critical_battery_lands(hovering):
    f = hovering.copy()
    f.autopilot.battery.remaining = 0.19
    f.run(1.0)
    assert f.autopilot.s.mode == "return"
    f.autopilot.battery.remaining = 0.09
    f.run(1.0)
    assert f.autopilot.s.mode == "land"
    texts = f.texts()
    assert any("battery-low" in t for t in texts) and any("battery-critical" in t for t in texts)


def test_leaving_the_geofence_returns_home_and_inside_again_clears_it(hovering):
    f = hovering.copy()
    lat, lon, _ = ned2geodetic(40.0, 0.0, 0.0, *f.autopilot.home)
    f.autopilot.command(GOTO, (0, 0, 0, 0, float(lat), float(lon), 10.0), frame=6)
    f.run(20.0)
    f.autopilot.p["FENCE_RADIUS"] = 25.0  # the ground station shrinks the fence
    assert f.run(3.0, until=lambda g: g.autopilot.s.mode == "return")
    assert any("FAILSAFE geofence" in t for t in f.texts())
    assert f.run(30.0, until=lambda g: "geofence" not in g.autopilot.s.failsafes)
    assert f.distance_from_home_m() < 26.0
