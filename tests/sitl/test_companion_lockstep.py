"""The simulator and the companion as processes, in lockstep over UDP on 127.0.0.1."""

from __future__ import annotations

import re
from pathlib import Path

from conftest import python_module

MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t51.8935\t-8.4920\t20\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t8\t1
2\t0\t3\t16\t0\t0\t0\t0\t51.89368\t-8.4920\t8\t1
3\t0\t3\t16\t0\t0\t0\t0\t51.89368\t-8.49172\t8\t1
4\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


def fly_once(spawn, tmp_path: Path, seed: int, *companion_args: str) -> tuple[str, str, str]:
    mission = tmp_path / "square.waypoints"
    mission.write_text(MISSION)
    sim = spawn(python_module("sim.cli", "--link", "udpin:127.0.0.1:0", "--seed", str(seed),
                              "--gps-profile", "modern", "--sensor-profile", "modern",
                              "--duration", "75", "--no-zenoh"))  # fmt: skip
    port = sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)").group(1)
    comp = spawn(python_module("companion.cli", "--sim", f"udpout:127.0.0.1:{port}",
                               "--gcs", "udpin:127.0.0.1:0", "--gps-profile", "modern",
                               "--no-zenoh", "--mission", str(mission), "--autostart", "8",
                               "--duration", "74.9", *companion_args))  # fmt: skip
    final = sim.wait_for(r"final true position NED (\S+) (\S+) (\S+) m", timeout_s=240)
    comp.wait_for(r"quad-companion: stopped", timeout_s=30)
    sim.wait_for(r"quad-sim: stopped", timeout_s=30)
    return final.group(0), comp.output, sim.output


def test_lockstep_runs_are_identical_for_the_same_seed_and_mission(spawn, tmp_path):
    first, out1, sim1 = fly_once(spawn, tmp_path, 5)
    second, _, _ = fly_once(spawn, tmp_path, 5)
    assert first == second  # every digit of the final position: identical runs
    assert "answers every 20 ms of sensor time" in sim1  # batched: the default
    # The per-sample lockstep (the simulator waits at every step) flies the same flight.
    per_sample, _, sim3 = fly_once(spawn, tmp_path, 5, "--lockstep-per-sample")
    assert per_sample == first
    assert "answers every" not in sim3
    n, e, d = (float(v) for v in re.findall(r"(-?\d[\d.e+-]*)", first.split("NED")[1])[:3])
    assert abs(n) < 3.0 and abs(e) < 3.0 and abs(d) < 0.05, "the mission ends landed at home"
    assert "rejected none" in out1
