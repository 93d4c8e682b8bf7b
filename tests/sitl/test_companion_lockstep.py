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


def start_flight(spawn, tmp_path: Path, seed: int, *companion_args: str):
    """quad-sim and quad-companion flying the square in lockstep: (sim, companion)."""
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
    return sim, comp


def finish_flight(sim, comp) -> tuple[str, str, str]:
    """(the simulator's final true position line, companion output, simulator output)."""
    final = sim.wait_for(r"final true position NED (\S+) (\S+) (\S+) m", timeout_s=240)
    comp.wait_for(r"quad-companion: stopped", timeout_s=30)
    sim.wait_for(r"quad-sim: stopped", timeout_s=30)
    return final.group(0), comp.output, sim.output


def test_lockstep_runs_are_identical_for_the_same_seed_and_mission(spawn, tmp_path):
    # The three flights at once (each a ping-pong that keeps about one core busy): in
    # lockstep the load of the others changes how long each takes, never what it flies.
    flights = [start_flight(spawn, tmp_path, 5), start_flight(spawn, tmp_path, 5),
               start_flight(spawn, tmp_path, 5, "--lockstep-per-sample")]  # fmt: skip
    (first, out1, sim1), (second, _, _), (per_sample, _, sim3) = (
        finish_flight(*flight) for flight in flights
    )
    assert first == second  # every digit of the final position: identical runs
    assert "answers every 20 ms of sensor time" in sim1  # batched: the default
    # The per-sample lockstep (the simulator waits at every step) flies the same flight.
    assert per_sample == first
    assert "answers every" not in sim3
    n, e, d = (float(v) for v in re.findall(r"(-?\d[\d.e+-]*)", first.split("NED")[1])[:3])
    assert abs(n) < 3.0 and abs(e) < 3.0 and abs(d) < 0.05, "the mission ends landed at home"
    assert "rejected none" in out1
