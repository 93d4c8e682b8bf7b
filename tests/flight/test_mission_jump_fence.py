"""Issue 19 on the vehicle, flown in process (sitl/closed_loop.py): DO_JUMP executed with
its repeat count, a mission that ends on a waypoint says it is complete, the uploaded
geofence enforced as FENCE_ACTION says, and a return going to the nearest rally point.
The MAVLink side of fence and rally upload is tested over UDP in tests/sitl."""

from __future__ import annotations

import dataclasses
import math

import pytest

from core.geodesy import ned2geodetic
from core.mission.fence import FENCE_TYPE, RALLY_TYPE, fence_items, rally_items
from core.mission.model import FenceZone, MissionItem, RallyPoint
from sitl.closed_loop import PipelineFlight

START, GOTO = 300, 192


@pytest.fixture(scope="module")
def hovering() -> PipelineFlight:
    f = PipelineFlight()
    f.heartbeats = True
    f.take_off(10.0)
    f.run(2.0)
    return f


def _latlon(f, north_m, east_m):
    lat, lon, _ = ned2geodetic(north_m, east_m, 0.0, *f.autopilot.home)
    return float(lat), float(lon)


def _mission(f, *rest) -> list[MissionItem]:
    """Home as item 0, then `rest`: (north, east) waypoints at 10 m, or MissionItems."""
    home = f.autopilot.home
    items = [MissionItem(seq=0, frame=0, command=16, lat_deg=home[0], lon_deg=home[1],
                         alt_m=home[2])]  # fmt: skip
    for thing in rest:
        seq = len(items)
        if isinstance(thing, MissionItem):
            items.append(dataclasses.replace(thing, seq=seq))
            continue
        lat, lon = _latlon(f, *thing)
        items.append(MissionItem(seq=seq, frame=3, command=16, param2=2.0, lat_deg=lat,
                                 lon_deg=lon, alt_m=10.0))  # fmt: skip
    return items


def _fly(f, seconds, until):
    """Run, collecting every event; returns (reached seqs, current seqs, texts)."""
    reached, current, texts = [], [], []

    def done(g):
        for e in g.autopilot.drain_events():
            {"reached": reached, "current": current}.get(e.kind, []).append(e.seq)
            if e.kind == "text":
                texts.append(e.text)
        return until(g)

    assert f.run(seconds, until=done), texts[-10:]
    return reached, current, texts


def test_a_do_jump_repeated_twice_flies_the_loop_three_times_then_completes(hovering):
    f = hovering.copy()
    jump = MissionItem(seq=0, frame=2, command=177, param1=1, param2=2)  # to item 1, twice
    camera = MissionItem(seq=0, frame=2, command=206, param1=15.0)
    items = _mission(f, (15.0, 0.0), camera, (15.0, 15.0), jump, (0.0, 15.0))
    assert f.autopilot.replace_mission(items) == (0, "")
    assert f.autopilot.command(START, ()).accepted
    reached, current, texts = _fly(f, 240.0, lambda g: g.autopilot.mission_complete)
    laps = [s for s in reached if s in (1, 3)]
    assert laps == [1, 3] * 3, reached  # the first pass and two jumps back
    assert reached[-2:] == [4, 5]  # the DO_JUMP passed once its jumps are done, then item 5
    assert current.count(1) == 3  # MISSION_CURRENT: item 1 at the start and at each jump
    assert [t for t in texts if "jump" in t] == [
        "item 4: jump to item 1 (1 of 2)",
        "item 4: jump to item 1 (2 of 2)",
    ]
    assert texts.count("item 2 DO_SET_CAM_TRIGG_DIST: trigger every 15 m (logged: no camera "
                       "on board)") == 3  # fmt: skip
    assert "mission complete: holding at the last item" in texts  # issue 19: it was never said
    f.run(5.0)
    n, e, _ = f.vehicle.truth.pos_ned_m
    assert math.hypot(n - 0.0, e - 15.0) < 2.0 and f.autopilot.mode == "mission"


def test_a_mission_ending_on_a_waypoint_says_complete_and_holds_there(hovering):
    f = hovering.copy()
    assert f.autopilot.replace_mission(_mission(f, (20.0, 0.0))) == (0, "")
    assert f.autopilot.command(START, ()).accepted
    reached, _, texts = _fly(f, 60.0, lambda g: g.autopilot.mission_complete)
    assert reached == [1] and texts.count("mission complete: holding at the last item") == 1
    f.run(8.0)
    n, e, _ = f.vehicle.truth.pos_ned_m
    assert math.hypot(n - 20.0, e) < 1.5
    assert "mission complete: holding at the last item" not in f.texts()  # said once


def _square_fence(f, half_m: float) -> list:
    corners = ((-half_m, -half_m), (half_m, -half_m), (half_m, half_m), (-half_m, half_m))
    vertices = tuple(_latlon(f, n, e) for n, e in corners)
    return fence_items([FenceZone(inclusion=True, vertices=vertices)])


@pytest.mark.parametrize(("action", "mode"), [(0, "mission"), (2, "land"), (4, "hold")])
def test_a_mission_beyond_an_inclusion_fence_does_what_fence_action_says(hovering, action, mode):
    f = hovering.copy()
    f.autopilot.p["FENCE_ACTION"] = action
    assert f.autopilot.replace_geo(FENCE_TYPE, _square_fence(f, 30.0)) == (0, "")
    assert f.autopilot.replace_mission(_mission(f, (60.0, 0.0))) == (0, "")  # 30 m beyond
    assert f.autopilot.command(START, ()).accepted
    _, _, texts = _fly(f, 30.0, lambda g: "geofence" in g.autopilot.failsafes)
    north_m = f.vehicle.truth.pos_ned_m[0]
    assert 29.0 < north_m < 33.0  # caught at the edge, within a step or two of flight
    word = {0: "reported only", 2: "landing", 4: "braking"}[action]
    assert f"FAILSAFE geofence: outside inclusion polygon 1: {word}" in texts
    f.run(3.0)
    assert f.autopilot.mode == mode


def test_a_breach_with_fence_action_1_returns_to_the_nearer_rally_point_and_lands(hovering):
    f = hovering.copy()
    assert f.autopilot.p["FENCE_ACTION"] == 1  # ArduCopter's default: RTL or land
    lat, lon = _latlon(f, 20.0, 20.0)
    rally = rally_items([RallyPoint(lat_deg=lat, lon_deg=lon, alt_m=12.0)])
    assert f.autopilot.replace_geo(RALLY_TYPE, rally) == (0, "")
    assert f.autopilot.replace_geo(FENCE_TYPE, _square_fence(f, 30.0)) == (0, "")
    assert f.autopilot.replace_mission(_mission(f, (60.0, 0.0))) == (0, "")
    assert f.autopilot.command(START, ()).accepted
    _, _, texts = _fly(f, 30.0, lambda g: g.autopilot.mode == "return")
    assert "FAILSAFE geofence: outside inclusion polygon 1: returning" in texts
    _, _, texts = _fly(f, 90.0, lambda g: not g.autopilot.armed)
    assert "rally point 1 reached: landing" in texts
    n, e, _ = f.vehicle.truth.pos_ned_m
    assert math.hypot(n - 20.0, e - 20.0) < 2.0 and f.vehicle.on_ground


def test_a_go_to_beyond_the_uploaded_fence_is_refused(hovering):
    f = hovering.copy()
    assert f.autopilot.replace_geo(FENCE_TYPE, _square_fence(f, 30.0)) == (0, "")
    lat, lon = _latlon(f, 50.0, 0.0)
    r = f.autopilot.command(GOTO, (0, 0, 0, 0, lat, lon, 10.0), frame=6)
    assert not r.accepted and "outside inclusion polygon 1" in r.reason
    lat, lon = _latlon(f, 20.0, 0.0)
    assert f.autopilot.command(GOTO, (0, 0, 0, 0, lat, lon, 10.0), frame=6).accepted


def test_arming_inside_an_exclusion_zone_is_refused_until_the_fence_is_cleared():
    f = PipelineFlight()
    assert f.run(30.0, until=lambda g: g.autopilot.ready_to_fly() == "")
    around_home = FenceZone(inclusion=False, center=_latlon(f, 0.0, 0.0), radius_m=10.0)
    assert f.autopilot.replace_geo(FENCE_TYPE, fence_items([around_home])) == (0, "")
    r = f.autopilot.command(400, (1.0,))
    assert not r.accepted and r.reason == "arming refused: geofence: inside exclusion circle 1"
    assert f.autopilot.replace_geo(FENCE_TYPE, []) == (0, "")
    assert f.autopilot.command(400, (1.0,)).accepted
