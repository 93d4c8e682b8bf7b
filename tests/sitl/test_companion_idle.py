"""A companion without sensor data idles and says so (issue 17): one whose simulator had
gone kept using 10 % of a core, waking every 20 ms to build telemetry nobody needed."""

from __future__ import annotations

import os
import signal
import time

from conftest import python_module

from sitl.procs import free_port


def cpu_s(pid: int) -> float:
    """User + system CPU time of the process, s (/proc/PID/stat fields 14 and 15)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_companion_whose_simulator_has_gone_idles_below_one_percent_of_a_core(spawn):
    sim = spawn(python_module("sim.cli", "--link", "udpin:127.0.0.1:0", "--no-zenoh"))
    port = sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)", 90).group(1)
    comp = spawn(python_module("companion.cli", "--sim", f"udpout:127.0.0.1:{port}",
                               "--gcs", "udpin:127.0.0.1:0", "--zenoh-listen",
                               f"tcp/127.0.0.1:{free_port()}"))  # fmt: skip
    comp.wait_for(r"ground station udpin", 90)
    time.sleep(8.0)  # sensor data flows: the estimator and the filter are running
    sim.stop(signal.SIGKILL)
    comp.wait_for(r"no sensor data for 2 s: idling until the simulator sends again", 30)
    time.sleep(1.0)
    c0, t0 = cpu_s(comp.popen.pid), time.monotonic()
    time.sleep(8.0)
    share = (cpu_s(comp.popen.pid) - c0) / (time.monotonic() - t0)
    assert share < 0.01, f"{share:.1%} of a core"
