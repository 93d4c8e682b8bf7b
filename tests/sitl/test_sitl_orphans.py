"""No orphans, ever (issue 17): a harness killed outright (SIGKILL, no clean-up at all)
or a benchmark stopped by a timeout takes its simulators, companions and recorder with
it. Before, `bench/fleet.py` stopped by a timeout left 29 processes running for most of
an hour: the children live in their own sessions, out of reach of the parent's group."""

from __future__ import annotations

import signal
import sys

from test_sitl_lifecycle import _gone, _pids


def test_a_harness_killed_outright_leaves_no_process_behind(spawn, tmp_path):
    proc = spawn([sys.executable, "-m", "sitl.cli", "up", "--speed", "2", "--gcs",
                  "udpout:127.0.0.1:9", "--no-mag-calibration",
                  "--out", str(tmp_path)])  # fmt: skip
    pids = _pids(proc.wait_for(r"processes (.*)$", timeout_s=120)[1])
    assert set(pids) == {"recorder", "sim", "companion"}
    assert _gone(pids, timeout_s=1.0) == list(pids)  # all running
    proc.popen.send_signal(signal.SIGKILL)  # to the harness alone, not its group
    proc.popen.wait(10)
    assert _gone(pids) == []
