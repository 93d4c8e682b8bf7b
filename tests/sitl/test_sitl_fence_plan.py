"""A QGroundControl 4.x survey .plan (tests/data/missions/qgc4_survey.plan) against the
real stack (``quad-sitl up``, real processes, MAVLink over UDP): ``quad-gcs mission
upload`` sends its geofence and rally point with the FENCE and RALLY mission types,
``mission download`` gives them back unchanged, and ``quad-gcs fly`` flies the survey:
its DO_JUMP once, its camera items logged, inside the fence, down and disarmed; then
``mission clear --all`` clears the mission, the fence and the rally points."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

from sitl_helpers import TEST_IMU_HZ

from core.mission.files import read_mission
from logs.reader import read_log
from logs.review import review_flight

SURVEY = Path(__file__).parent.parent / "data" / "missions" / "qgc4_survey.plan"


def _gcs(url: str, *args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs.cli", "--connect", url, *args],
                          capture_output=True, text=True, timeout=timeout_s)  # fmt: skip


def test_a_qgc_survey_plan_with_fence_and_rally_round_trips_and_flies(spawn, tmp_path):
    stack = spawn([sys.executable, "-m", "sitl.cli", "up", "--speed", "3", "--imu-hz",
                   TEST_IMU_HZ, "--gcs", "udpout:127.0.0.1:9",
                   "--out", str(tmp_path / "up")])  # fmt: skip
    port = stack.wait_for(r"udpin:127\.0\.0\.1:(\d+) \(send first", timeout_s=90)[1]
    url = f"udpout:127.0.0.1:{port}"
    plan = read_mission(SURVEY)
    assert len(plan.fence) == 2 and len(plan.rally) == 1

    up = _gcs(url, "mission", "upload", str(SURVEY), "--json")
    assert up.returncode == 0, up.stderr
    answer = json.loads(up.stdout)
    assert (answer["fence_zones"], answer["rally_points"]) == (2, 1), answer
    assert answer["items"] == len(plan.items)  # DO_JUMP and camera items accepted too

    back_path = tmp_path / "back.plan"
    down = _gcs(url, "mission", "download", str(back_path))
    assert down.returncode == 0, down.stderr
    back = read_mission(back_path)
    assert back.fence == plan.fence and back.rally == plan.rally  # exact: 1e-7 deg round trip
    assert [i.command for i in back.items] == [i.command for i in plan.items]

    flown = _gcs(url, "fly", str(SURVEY), timeout_s=400.0)
    assert flown.returncode == 0, flown.stdout[-2000:] + flown.stderr
    assert flown.stdout.splitlines()[-1].startswith("mission complete, landed and disarmed")

    cleared = _gcs(url, "mission", "clear", "--all")
    assert cleared.returncode == 0, cleared.stderr
    assert _gcs(url, "mission", "download", str(back_path)).returncode == 0
    empty = read_mission(back_path)
    assert (empty.items, empty.fence, empty.rally) == ((), (), ())

    stack.popen.send_signal(signal.SIGTERM)
    assert stack.popen.wait(60) == 0, stack.output
    log = read_log(stack.wait_for(r"log (\S+\.mcap)", timeout_s=5)[1])
    texts = [e.text for e in review_flight(log).events]
    assert texts.count("fence of 2 zones accepted (1 inclusion, 1 exclusion)") == 2, texts
    assert texts.count("1 rally points accepted") == 2  # the upload, then fly's
    assert "item 12: jump to item 2 (1 of 1)" in texts  # the survey, flown twice
    assert texts.count("reached item 10") == 2
    cameras = [t for t in texts if t.startswith("item 3 DO_SET_CAM_TRIGG_DIST")]
    assert cameras == ["item 3 DO_SET_CAM_TRIGG_DIST: trigger every 15 m (logged: no camera "
                       "on board)"] * 2  # fmt: skip
    assert "mission complete: returning" in texts
    assert not [t for t in texts if t.startswith("FAILSAFE")], texts
