"""``quad-sitl`` leaves nothing behind: ``up`` serves until SIGTERM, ``run`` stops on
Ctrl-C, and in both every process it started is gone and the log is closed."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

from sitl_helpers import TEST_IMU_HZ, short_mission

from logs.reader import read_log


def _pids(line: str) -> dict[str, int]:
    return {name: int(pid) for name, pid in re.findall(r"(\w+) (\d+)", line)}


def _gone(pids: dict[str, int], timeout_s: float = 10.0) -> list[str]:
    """The names of the processes still alive after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        alive = [n for n in alive if os.path.exists(f"/proc/{pids[n]}")
                 and "Z" not in _state(pids[n])]  # fmt: skip
        time.sleep(0.1)
    return alive


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def test_up_serves_a_ground_station_until_sigterm_then_stops_everything(spawn, tmp_path):
    proc = spawn([sys.executable, "-m", "sitl.cli", "up", "--speed", "2", "--gcs",
                  "udpout:127.0.0.1:9", "--out", str(tmp_path)])  # fmt: skip
    port = proc.wait_for(r"udpin:127\.0\.0\.1:(\d+) \(send first", timeout_s=90)[1]
    pids = _pids(proc.wait_for(r"processes (.*)$", timeout_s=10)[1])
    assert set(pids) == {"recorder", "sim", "companion"}
    status = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "--connect", f"udpout:127.0.0.1:{port}", "status",
         "--json"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert status.returncode == 0, status.stderr
    assert json.loads(status.stdout)["armed"] is False
    proc.popen.send_signal(signal.SIGTERM)
    assert proc.popen.wait(60) == 0, proc.output
    assert _gone(pids) == []
    log_path = proc.wait_for(r"log (\S+\.mcap)", timeout_s=5)[1]
    log = read_log(log_path, topics=["truth", "estimate/attitude"])
    assert log.complete and log.has("truth") and log.has("estimate/attitude")


def test_run_stops_everything_on_ctrl_c_and_still_writes_the_summary(spawn, tmp_path):
    summary_path = tmp_path / "summary.json"
    # the harness started with SIGINT ignored, as a command started with & by a
    # non-interactive shell is (a CI runner's): the ignore is inherited, and Ctrl-C must
    # still stop it (it flew on to the end in three runs of the suite started that way)
    proc = spawn([sys.executable, "-m", "sitl.cli", "run", "--mission",
                  str(short_mission(tmp_path)), "--imu-hz", TEST_IMU_HZ, "--out",
                  str(tmp_path / "run"), "--summary-json", str(summary_path)],
                 ignore_sigint=True)  # fmt: skip
    pids = _pids(proc.wait_for(r"processes (.*)$", timeout_s=90)[1])
    proc.wait_for(r"^gcs: armed", timeout_s=120)
    gcs_pids = [int(p) for p in re.findall(r"\d+", subprocess.run(
        ["pgrep", "-P", str(proc.popen.pid)], capture_output=True, text=True).stdout)]  # fmt: skip
    proc.popen.send_signal(signal.SIGINT)
    assert proc.popen.wait(60) == 130, proc.output
    assert _gone({**pids, **{f"child{p}": p for p in gcs_pids}}) == []
    summary = json.loads(summary_path.read_text())
    assert summary["completed"] is False
    assert summary["reason"].startswith("interrupted")
    assert read_log(summary["log_path"], topics=["truth"]).complete
