"""The recorder dying does not stop a flight (issue 17): before, a recorder killed in
flight made `quad-sitl up` stop the companion and the simulator in mid-air. The harness
says so, restarts it into a new file on the same endpoint, and the summary lists the
gap and both files."""

from __future__ import annotations

import os
import signal

from sitl_helpers import TEST_IMU_HZ, finish_sitl, short_mission, start_sitl
from test_sitl_lifecycle import _gone, _pids


def test_a_recorder_killed_in_flight_is_restarted_and_the_mission_completes(spawn, tmp_path):
    proc, summary_path = start_sitl(spawn, tmp_path, "--mission", str(short_mission(tmp_path)),
                                    "--imu-hz", TEST_IMU_HZ)  # fmt: skip
    pids = _pids(proc.wait_for(r"processes (.*)$", timeout_s=120)[1])
    proc.wait_for(r"^gcs: armed", timeout_s=120)
    os.kill(pids["recorder"], signal.SIGKILL)
    assert _gone({"recorder": pids["recorder"]}) == []
    proc.wait_for(r"harness: the recorder exited \(-9\) at t=.*the flight goes on", 30)
    proc.wait_for(r"harness: recorder_2 recording again", 60)
    summary = finish_sitl(proc, summary_path)
    assert proc.popen.returncode == 0, proc.output[-3000:]
    assert summary["completed"], summary["reason"]
    gaps = summary["harness"]["recorder_gaps"]
    assert len(gaps) == 1 and gaps[0]["to_sim_s"] > gaps[0]["from_sim_s"]
    parts = summary["harness"]["log_parts"]
    assert len(parts) == 2 and all(os.path.exists(p) for p in parts)
    assert "recorder gap: recorder exited (-9)" in proc.output
