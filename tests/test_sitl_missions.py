"""Whole-stack missions through ``quad-sitl run``: real processes, UDP, Zenoh, MCAP.

The README command flies the default survey (331 m at 20 m, return and land) with the
defaults, through ``quad-gcs fly``. The estimator x GPS-profile combinations fly the
short test mission (``sitl_helpers``) instead, started by the companion itself
(``--autostart``): ten default surveys, each waiting on the ground station's wall-clock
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
    run_sitl,
    short_mission,
)

ESTIMATORS = ("cf1", "cf2", "ekf", "kinematic_kf", "static_kf")
GPS_PROFILES = ("modern", "seed")


def test_the_readme_command_flies_the_default_survey_to_the_ground(spawn, tmp_path):
    summary, proc = run_sitl(spawn, tmp_path)
    detail = describe(summary)
    assert proc.popen.returncode == 0, detail
    assert summary["completed"] is True, detail
    assert summary["landed_disarmed"] is True, detail
    assert summary["failsafes"] == [], detail
    assert len(summary["waypoint_seqs"]) == 4
    assert_waypoints_reached(summary)
    assert "mission completed" in proc.output
    assert Path(summary["report_path"]).is_file()
    log = flight_log(summary)
    assert log.complete and log.has("truth") and log.has("estimate/position"), detail
    for key in ("mission_time_s", "wall_time_s", "speedup", "kf_h_rmse_m", "gps_h_rmse_m",
                "cross_track_max_m", "cross_track_rmse_m"):  # fmt: skip
        assert summary[key] is not None and summary[key] > 0, (key, detail)
    assert all(summary["attitude_rmse_deg"][axis] is not None for axis in ("roll", "pitch", "yaw"))


@pytest.mark.parametrize("gps_profile", GPS_PROFILES)
@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_every_estimator_and_gps_profile_fly_the_short_mission_to_the_ground(
    spawn, tmp_path, estimator, gps_profile
):
    summary, _ = run_sitl(
        spawn, tmp_path, "--mission", str(short_mission(tmp_path)), "--imu-hz", TEST_IMU_HZ,
        "--estimator", estimator, "--gps-profile", gps_profile, "--autostart", "10",
    )  # fmt: skip
    detail = describe(summary)
    assert summary["completed"] is True, detail
    assert summary["landed_disarmed"] is True, detail
    assert summary["failsafes"] == [], detail
    assert_waypoints_reached(summary)
