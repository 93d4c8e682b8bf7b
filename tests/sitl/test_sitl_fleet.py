"""``quad-sitl run --vehicles 2``: two stacks fly the same mission shape, each from its own
home and on its own copy moved east, in lockstep; both complete, each vehicle's summary
is about its own mission, and the true paths never come near each other."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sitl_helpers import (
    SHORT_POINTS_NE_M,
    TEST_IMU_HZ,
    describe,
    flight_log,
    mission_problems,
    run_sitl,
    short_mission,
)

from core.geodesy import geodetic2ned
from sitl.missions import FLEET_CLEARANCE_M

# Planned, the paths are FLEET_CLEARANCE_M apart; each true path may be off its plan by
# a waypoint's radius plus the navigation allowance (2 m + 3 m, sitl_helpers).
MIN_TRUE_GAP_M = FLEET_CLEARANCE_M - 2 * (2.0 + 3.0)


def _true_path_ne_m(summary: dict, origin: tuple[float, float, float]) -> np.ndarray:
    truth = flight_log(summary).topic("truth")
    keep = slice(None, None, 10)  # 5 samples a second are plenty for a distance
    north, east, _ = geodetic2ned(np.asarray(truth["lat_deg"])[keep],
                                  np.asarray(truth["lon_deg"])[keep],
                                  np.asarray(truth["alt_msl_m"])[keep], *origin)  # fmt: skip
    return np.column_stack([north, east])


def test_two_vehicles_fly_missions_offset_east_stay_apart_and_both_complete(spawn, tmp_path):
    mission = short_mission(tmp_path)
    document, proc = run_sitl(spawn, tmp_path, "--mission", str(mission), "--vehicles", "2",
                              "--imu-hz", TEST_IMU_HZ)  # fmt: skip
    vehicles = document["vehicles"]
    detail = "\n".join(describe(v) for v in vehicles)
    assert proc.popen.returncode == 0, detail
    assert document["completed"] is True, detail
    assert [v["vehicle_id"] for v in vehicles] == ["1", "2"]
    for summary in vehicles:  # arrival errors against its own, moved, mission
        problems = mission_problems(summary)
        assert not problems, "\n".join(problems) + "\n" + describe(summary)

    widest_m = max(e for _, e in SHORT_POINTS_NE_M) - min(0.0, *(e for _, e in SHORT_POINTS_NE_M))
    spacing_m = widest_m + FLEET_CLEARANCE_M
    assert [v["home_east_offset_m"] for v in vehicles] == [0.0, spacing_m]
    assert [v["seed"] for v in vehicles] == [0, 1]  # each simulator's own
    assert f"2 vehicles, homes and missions {spacing_m:g} m apart" in proc.output
    assert [Path(v["mission"]).name for v in vehicles] == [
        "mission_1.waypoints",
        "mission_2.waypoints",
    ]

    truth = flight_log(vehicles[0]).topic("truth")
    origin = (float(truth["lat_deg"][0]), float(truth["lon_deg"][0]),
              float(truth["alt_msl_m"][0]))  # fmt: skip
    path_1, path_2 = (_true_path_ne_m(v, origin) for v in vehicles)
    assert np.allclose(path_2[0], [0.0, spacing_m], atol=0.5)  # the second home, truly
    assert np.ptp(path_1[:, 1]) > 40 and np.ptp(path_2[:, 1]) > 40  # both flew the legs
    gaps = np.linalg.norm(path_1[:, None, :] - path_2[None, :, :], axis=2)
    assert gaps.min() > MIN_TRUE_GAP_M, f"the vehicles came {gaps.min():.1f} m apart"


def test_a_moved_mission_keeps_its_shape_and_only_positions_and_home_move():
    from sitl.missions import default_mission, fleet_spacing_m, shift_mission

    mission = default_mission()
    assert fleet_spacing_m(mission) == 150.0  # waypoints 20..120 m east, home at 0, + 30 m
    moved = shift_mission(mission, north_m=-5.0, east_m=150.0)
    home = mission.home
    assert len(moved.items) == len(mission.items)
    for before, after in zip(mission.items, moved.items, strict=True):
        if not before.has_position or before.at_current_position:
            assert after == before  # take-off and return: "here", nothing to move
            continue
        offset = geodetic2ned(after.lat_deg, after.lon_deg, home.alt_m, before.lat_deg,
                              before.lon_deg, home.alt_m)  # fmt: skip
        assert np.allclose(offset, (-5.0, 150.0, 0.0), atol=0.02)
        assert (after.alt_m, after.frame, after.param2) == (before.alt_m, before.frame,
                                                           before.param2)  # fmt: skip
    home_offset = geodetic2ned(moved.home.lat_deg, moved.home.lon_deg, home.alt_m,
                               home.lat_deg, home.lon_deg, home.alt_m)  # fmt: skip
    assert np.allclose(home_offset, (-5.0, 150.0, 0.0), atol=0.02)
