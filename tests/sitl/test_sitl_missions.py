"""Whole-stack missions through ``quad-sitl run``: real processes, UDP, Zenoh, MCAP.

The README command flies the default survey (331 m at 20 m, return and land) with the
defaults, through ``quad-gcs fly``. The estimator x GPS-profile combinations fly a
shorter mission instead (take-off to 10 m, 50 m east, 40 m north, return and land),
started by the companion itself (``--autostart``), the two GPS profiles of an estimator
at the same time: ten default surveys, each waiting on the ground station's wall-clock
steps while the simulated clock runs ten times faster, would take most of the CI budget.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from sitl_helpers import (
    TEST_IMU_HZ,
    assert_waypoints_reached,
    describe,
    flight_log,
    mission_problems,
    run_sitl,
    run_sitl_together,
    short_mission,
)

from sim.sensors import IMU_PROFILES

ESTIMATORS = ("cf1", "cf2", "ekf", "kinematic_kf", "static_kf")
GPS_PROFILES = ("modern", "seed")
COMBINATION_POINTS_NE_M = ((0.0, 50.0), (40.0, 50.0))  # two legs, then the return
YAW_RMSE_CALIBRATED_DEG = 2.5  # the default survey; uncalibrated it is 4.4 deg


def test_the_readme_command_flies_the_default_survey_to_the_ground(spawn, tmp_path):
    summary, proc = run_sitl(spawn, tmp_path, report=True)
    detail = describe(summary)
    assert proc.popen.returncode == 0, detail
    assert summary["completed"] is True, detail
    assert summary["landed_disarmed"] is True, detail
    assert summary["failsafes"] == [], detail
    assert len(summary["waypoint_seqs"]) == 4
    assert_waypoints_reached(summary)
    assert "mission completed" in proc.output
    assert summary["report_error"] is None, summary["report_error"]
    assert Path(summary["report_path"]).name == "report.html"
    assert Path(summary["report_path"]).is_file()
    log = flight_log(summary)
    assert log.complete and log.has("truth") and log.has("estimate/position"), detail
    for key in ("mission_time_s", "wall_time_s", "speedup", "kf_h_rmse_m", "gps_h_rmse_m",
                "cross_track_max_m", "cross_track_rmse_m"):  # fmt: skip
        assert summary[key] is not None and summary[key] > 0, (key, detail)
    assert all(summary["attitude_rmse_deg"][axis] is not None for axis in ("roll", "pitch", "yaw"))
    # The compass was calibrated before flight, as on a real vehicle: the fit found the
    # simulator's hard-iron offset, and the heading no longer carries it (measured: yaw
    # RMSE 1.4 deg calibrated, 4.4 deg with --no-mag-calibration).
    hard_iron = IMU_PROFILES["modern"].mag_hard_iron_gauss
    assert summary["compass_offset_gauss"] == pytest.approx(hard_iron, abs=0.002), detail
    assert summary["attitude_rmse_deg"]["yaw"] < YAW_RMSE_CALIBRATED_DEG, detail


def test_a_speed_the_machine_cannot_hold_still_flies_the_mission_and_says_so(spawn, tmp_path):
    # The stack runs the 50 Hz test mission at about 10x in lockstep here: x30 is beyond
    # it. The simulator waits for the companion rather than fly on stale commands (which
    # crashed --speed 4 under load), falls behind real time, and the summary says so.
    mission = str(short_mission(tmp_path, COMBINATION_POINTS_NE_M))
    summary, proc = run_sitl(spawn, tmp_path, "--mission", mission, "--imu-hz", TEST_IMU_HZ,
                             "--speed", "30")  # fmt: skip
    problems = mission_problems(summary)
    assert not problems, "\n".join([*problems, describe(summary)])
    assert summary["hard_landings_s"] == [], describe(summary)
    assert summary["speedup"] < 0.9 * 30, describe(summary)
    assert summary["sim_behind_real_time_s"] > 1.0, summary["sim_behind_real_time_s"]
    assert "WARNING: real time x30 not held on this machine" in proc.output
    assert "behind real time x30" in proc.output  # said during the flight, not only after


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_each_estimator_flies_the_short_mission_to_the_ground_with_both_gps_profiles(
    spawn, tmp_path, estimator
):
    mission = str(short_mission(tmp_path, COMBINATION_POINTS_NE_M))
    runs = [
        ("--mission", mission, "--imu-hz", TEST_IMU_HZ, "--estimator", estimator,
         "--gps-profile", profile, "--autostart", "10")
        for profile in GPS_PROFILES
    ]  # fmt: skip
    summaries = run_sitl_together(spawn, tmp_path, runs)
    report = []
    for profile, summary in zip(GPS_PROFILES, summaries, strict=True):
        problems = mission_problems(summary)
        if problems:
            report += [f"{estimator} with {profile} GPS:", *problems, describe(summary)]
    assert not report, "\n".join(report)
