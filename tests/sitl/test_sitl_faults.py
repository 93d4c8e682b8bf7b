"""Faults injected into whole-stack flights of the short test mission (``sitl_helpers``).

Faults in the flight itself use ``--autostart 10``: the companion starts the mission at
10 s of simulated time, so the timeline is the same in every run: take-off to 10 m until
about 17 s, the east leg until about 30 s, the north leg until 43 s, the west leg until
56 s, then return and land. Faults of the ground-station link fly with ``quad-gcs fly``,
and so do the GPS losses that show what ``fly`` does when a failsafe takes the vehicle
out of AUTO: those run in real time x2 (``--speed 2``), where ``fly``'s wall-clock steps
put the mission start at about 25 s of simulated time (35 s under heavy load) and the
loss at 40 s falls on a leg of the mission.
Each test names the arguments of its flight with ``@pytest.mark.sitl_run(*ARGS)``; the
flights are flown two at a time, ahead of the tests that read them (``RunPool``).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import Proc
from sitl_helpers import (
    TEST_IMU_HZ,
    RunPool,
    assert_waypoints_reached,
    describe,
    events,
    flight_log,
    gps_north_error_m,
    short_mission,
    truth_between,
)

AUTOSTART = ("--autostart", "10")
WIND_CROSS_TRACK_MAX_M = 5.0  # the stated bound with 5 m/s of wind and gusts
HOME_LANDING_RADIUS_M = 3.0  # "lands at home": within this of the take-off point


@pytest.fixture(scope="module")
def pool(request, tmp_path_factory):
    """The flights of the selected tests, flown two at a time; all stopped at the end."""
    procs = []

    def spawn(args):
        procs.append(Proc(args))
        return procs[-1]

    root = tmp_path_factory.mktemp("faults")
    mission = str(short_mission(root))
    # each selected test's flight, by its node id, in the order the tests run
    runs = {item.nodeid: ("--mission", mission, "--imu-hz", TEST_IMU_HZ, *marker.args)
            for item in request.session.items
            if item.module is request.module
            and (marker := item.get_closest_marker("sitl_run")) is not None}  # fmt: skip
    yield RunPool(spawn=spawn, root=root, runs=runs, order=list(runs))
    for proc in procs:
        proc.stop()


@pytest.fixture
def flight(pool, request):
    """(summary, run directory) of this test's flight: the quad-sitl run arguments of its
    ``sitl_run`` marker, besides the mission and the IMU rate."""
    return pool.take(request.node.nodeid)


@pytest.mark.sitl_run(*AUTOSTART, "--fault", "gps-loss:20:30")
def test_a_10_s_gps_loss_mid_leg_holds_on_dead_reckoning_then_resumes(flight):
    summary, _ = flight
    detail = describe(summary)
    assert summary["completed"] is True, detail
    assert "gps" in summary["failsafes"] and "position" not in summary["failsafes"], detail
    log = flight_log(summary)
    texts = [(t, x) for t, source, x in events(log) if source == "companion"]
    assert any(20 <= t < 30 and x.startswith("FAILSAFE gps") for t, x in texts), texts
    assert any(t >= 30 and x.startswith("GPS regained: resuming mission") for t, x in texts)
    held = truth_between(log, 25.0, 30.0)[:, :2]
    # It held still, to dead-reckoning accuracy: 0.6 deg of tilt error is 0.1 m/s^2, about
    # 3 m in the 5 to 8 s of the window (measured 3.2 m with cf1 and the modern sensors).
    assert np.max(np.linalg.norm(held - held[0], axis=1)) < 5.0, detail
    assert_waypoints_reached(summary)


@pytest.mark.sitl_run(*AUTOSTART, "--fault", "gps-loss:20:1000", "--max-sim-time", "400")
def test_a_gps_loss_beyond_the_validity_limit_lands_the_vehicle(flight):
    summary, _ = flight
    detail = describe(summary)
    assert "position" in summary["failsafes"], detail
    assert summary["completed"] is False, detail
    assert summary["landed_disarmed"] is True, detail
    log = flight_log(summary)
    landing = [t for t, s, x in events(log) if s == "companion" and "-> land" in x]
    assert landing and landing[0] > 20.0, detail


@pytest.mark.sitl_run("--speed", "2", "--fault", "gps-loss:40:50")
def test_fly_follows_the_vehicle_through_a_gps_hold_and_on_when_the_mission_resumes(flight):
    summary, run_dir = flight
    detail = describe(summary)
    fly_lines = (run_dir / "run" / "gcs.log").read_text().splitlines()
    assert "gps" in summary["failsafes"], detail
    assert summary["gcs_exit_code"] == 0, fly_lines[-10:]  # fly itself saw it through
    assert summary["completed"] is True and summary["landed_disarmed"] is True, detail
    left = [i for i, x in enumerate(fly_lines) if x.startswith("the vehicle left AUTO for LOITER")]
    resumed = [i for i, x in enumerate(fly_lines) if x.startswith("mission resumed in AUTO")]
    assert left and resumed and left[0] < resumed[0], fly_lines
    assert fly_lines[-1].startswith("mission complete, landed and disarmed"), fly_lines[-5:]
    assert_waypoints_reached(summary)


@pytest.mark.sitl_run("--speed", "2", "--fault", "gps-loss:40:1000", "--max-sim-time", "300")
def test_fly_reports_a_failsafe_landing_before_the_mission_ended_and_exits_1(flight):
    summary, run_dir = flight
    detail = describe(summary)
    fly_lines = (run_dir / "run" / "gcs.log").read_text().splitlines()
    assert "position" in summary["failsafes"], detail
    assert summary["completed"] is False and summary["landed_disarmed"] is True, detail
    assert summary["gcs_exit_code"] == 1, fly_lines[-10:]
    assert any(x.startswith("the vehicle left AUTO for LOITER") for x in fly_lines), fly_lines
    assert any(x.startswith("the vehicle went from LOITER to LAND") for x in fly_lines)
    assert "landed in LAND and disarmed at item" in summary["gcs_error"], detail


@pytest.mark.sitl_run(*AUTOSTART, "--fault", "gps-glitch:20:25")
def test_a_50_m_gps_glitch_is_rejected_and_the_path_does_not_jump(flight):
    summary, _ = flight
    detail = describe(summary)
    assert summary["completed"] is True, detail
    log = flight_log(summary)
    assert np.median(gps_north_error_m(log, 20.0, 25.0)) > 40.0  # the fixes did jump
    # the east leg (until about 30 s): a glitch followed would pull the true path 50 m
    # south of its line
    north_m = truth_between(log, 20.0, 29.0)[:, 0]
    assert np.max(np.abs(north_m - north_m[0])) <= 2.0, detail
    position = log.topic("estimate/position")
    t = position.time_us / 1e6
    estimate_north_m = np.asarray(position["pos_ned_m"], dtype=float)[(t >= 20) & (t <= 25), 0]
    assert np.max(np.abs(estimate_north_m - north_m[0])) < 25.0, detail  # not followed


# the companion's failsafe counts wall seconds; 2 s (of 1 Hz heartbeats) is about
# 20 simulated seconds here, so that it fires on the north or west leg
@pytest.mark.sitl_run(*AUTOSTART, "--fault", "gcs-loss:20", "--param", "FS_GCS_TIMEOUT=2")
def test_losing_the_ground_station_link_returns_and_lands_at_home(flight):
    summary, _ = flight
    detail = describe(summary)
    assert "gcs" in summary["failsafes"], detail
    log = flight_log(summary)
    fired = [t for t, s, x in events(log) if s == "companion" and x.startswith("FAILSAFE gcs")]
    returned = [t for t, s, x in events(log) if s == "companion" and "-> return" in x]
    assert fired and fired[0] > 20.0, detail  # not before the link was cut
    assert returned and returned[0] >= fired[0], detail
    assert summary["completed"] is False, detail  # the return cut the mission short
    assert summary["landed_disarmed"] is True, detail
    assert summary["final_home_distance_m"] <= HOME_LANDING_RADIUS_M, detail


# fly's retries wait in wall seconds while lockstep runs at 10x and more: at 20 % loss
# the upload, arming and take-off took 183 s of simulated time in one CI run, past
# the default limit (planned from t = 0), so this flight gets room of its own
@pytest.mark.sitl_run("--fault", "gcs-drop:0.2", "--max-sim-time", "600")
def test_20_percent_packet_loss_on_the_ground_station_link_still_flies_the_mission(flight):
    summary, _ = flight
    detail = describe(summary)
    assert summary["completed"] is True, detail
    assert summary["landed_disarmed"] is True, detail
    assert summary["harness"]["relay"]["dropped_up"] > 0, summary["harness"]


@pytest.mark.sitl_run("--fault", "gcs-garbage:1000")
def test_garbage_at_1000_frames_a_second_on_the_ground_station_port_does_not_stop_the_mission(
    flight,
):
    summary, _ = flight
    detail = describe(summary)
    assert summary["completed"] is True, detail
    assert summary["landed_disarmed"] is True, detail
    rate_hz = summary["harness"]["garbage_sent"] / summary["wall_time_s"]
    assert rate_hz > 800, summary["harness"]


@pytest.mark.sitl_run(*AUTOSTART, "--fault", "companion-kill:35")
def test_killing_the_companion_mid_flight_leaves_a_readable_log_and_the_sim_holds(flight):
    summary, run_dir = flight
    detail = describe(summary)
    assert summary["reason"].startswith("companion killed at t="), detail
    killed_s = summary["companion_killed_at_s"]
    assert 35.0 <= killed_s < 37.0, detail
    assert summary["sim_reported_silence"] is True, detail
    sim_output = (run_dir / "run" / "sim.log").read_text()
    assert "no actuator answer" in sim_output and "holding the last command" in sim_output
    log = flight_log(summary)
    assert log.complete, log.stopped_at
    last_estimate_s = log.topic("estimate/attitude").time_us[-1] / 1e6
    assert killed_s - 1.0 <= last_estimate_s <= killed_s + 0.5, (last_estimate_s, killed_s)
    assert log.topic("truth").time_us[-1] / 1e6 > killed_s + 1.0  # the simulator ran on


@pytest.mark.sitl_run(*AUTOSTART, "--wind", "0,5:1.5", "--fault", "gust:30:40")
def test_5_m_s_of_wind_with_gusts_keeps_the_cross_track_within_the_bound(flight):
    summary, _ = flight
    detail = describe(summary)
    assert summary["completed"] is True, detail
    assert summary["landed_disarmed"] is True, detail
    assert summary["cross_track_max_m"] <= WIND_CROSS_TRACK_MAX_M, detail
    assert_waypoints_reached(summary)
