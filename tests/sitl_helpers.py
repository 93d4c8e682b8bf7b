"""Running ``quad-sitl run`` from the SITL tests: a real process, its summary JSON, the log.

The tests fly short missions (a take-off to 10 m and three waypoints 50 m apart, then
return and land: about 80 s of simulated flight) with the IMU at the report's 50 Hz in
lockstep, which the whole stack runs at about 10x real time on the 2-core CI machine;
only the README command flies the default survey at the default 250 Hz.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from core.geodesy import geodetic2ned
from core.mission.files import write_mission
from logs.flight_log import FlightLog, interp
from logs.reader import read_log
from sitl import api
from sitl.missions import mission_from_ne

TEST_IMU_HZ = "50"
SHORT_POINTS_NE_M = ((0.0, 50.0), (50.0, 50.0), (50.0, 0.0))  # east, north, west legs
SHORT_ALT_M = 10.0
SHORT_RADIUS_M = 2.0
RUN_TIMEOUT_S = 240.0  # wall seconds for one run, start to summary
NAV_ALLOWANCE_M = 3.0  # true arrival error allowed beyond a waypoint's acceptance radius


def short_mission(tmp_path: Path, points_ne_m=SHORT_POINTS_NE_M) -> Path:
    path = tmp_path / "short.waypoints"
    mission = mission_from_ne(points_ne_m, alt_m=SHORT_ALT_M, radius_m=SHORT_RADIUS_M)
    write_mission(mission, path)
    return path


def start_sitl(spawn, run_dir: Path, *args: str, report: bool = False):
    """Start ``quad-sitl run ARGS`` writing into ``run_dir``: (Proc, summary path).
    Without ``report`` the HTML report (about 3 s of figures) is skipped."""
    run_dir.mkdir(parents=True, exist_ok=True)
    argv, summary_path = api.run_command(run_dir, *args, report=report)
    return spawn(argv), summary_path


def finish_sitl(proc, summary_path: Path, timeout_s: float = RUN_TIMEOUT_S) -> dict:
    """The summary of vehicle 1 once the run has ended."""
    code = proc.popen.wait(timeout_s)
    proc.wait_for(r"report ", timeout_s=10)  # the output thread has caught up
    assert summary_path.exists(), f"exit {code}, no summary; output:\n{proc.output[-4000:]}"
    return api.read_summary(summary_path)


def run_sitl(spawn, tmp_path: Path, *args: str, report: bool = False):
    """(summary, Proc) of one ``quad-sitl run ARGS`` in ``tmp_path``."""
    proc, summary_path = start_sitl(spawn, tmp_path, *args, report=report)
    return finish_sitl(proc, summary_path), proc


def run_sitl_together(spawn, tmp_path: Path, runs: list[tuple[str, ...]]) -> list[dict]:
    """The summaries of several runs flown at the same time (each stack is a lockstep
    ping-pong that keeps about one core busy; the CI machine has two)."""
    started = [start_sitl(spawn, tmp_path / f"run{i}", *args) for i, args in enumerate(runs)]
    return [finish_sitl(proc, path) for proc, path in started]


class RunPool:
    """Runs flown ahead, ``width`` at a time, in the order of the tests that want them.

    ``take(name)`` starts the run ``name`` if it has not started, tops the pool up with
    the next runs in ``order``, waits for ``name`` and returns (summary, its directory).
    Two lockstep stacks keep the two CI cores busy where one leaves one idle.
    """

    def __init__(self, *, spawn, root: Path, runs: dict, order: list[str], width: int = 2):
        self.spawn = spawn
        self.root = root
        self.runs = runs  # name -> quad-sitl run arguments
        self.order = order
        self.width = width
        self.started: dict[str, tuple] = {}

    def _start(self, name: str) -> None:
        self.started[name] = start_sitl(self.spawn, self.root / name, *self.runs[name])

    def take(self, name: str) -> tuple[dict, Path]:
        if name not in self.started:
            self._start(name)
        running = sum(1 for proc, _ in self.started.values() if proc.popen.poll() is None)
        for other in self.order:
            if running >= self.width:
                break
            if other not in self.started:
                self._start(other)
                running += 1
        proc, summary_path = self.started[name]
        return finish_sitl(proc, summary_path), self.root / name


def describe(summary: dict) -> str:
    """What a failed assertion should show: the outcome and the figures."""
    keys = (
        "completed", "reason", "gcs_error", "failsafes", "failsafe_times_s",
        "waypoints_reached", "waypoint_errors_m", "waypoint_radii_m", "kf_h_rmse_m",
        "gps_h_rmse_m", "cross_track_max_m", "attitude_rmse_deg", "landed_disarmed",
        "final_mode", "final_home_distance_m", "mission_time_s", "speedup", "log_path",
    )  # fmt: skip
    return json.dumps({k: summary.get(k) for k in keys}, indent=1)


def flight_log(summary: dict) -> FlightLog:
    topics = ["truth", "estimate/attitude", "estimate/position", "sensors/gps", "mode", "event"]
    return read_log(summary["log_path"], topics=topics, partial=True)


def events(log: FlightLog) -> list[tuple[float, str, str]]:
    """(time_us / 1e6, source, text) of every event: sim seconds, as the fault windows."""
    ev = log.topic("event")
    return [(t / 1e6, str(s), str(x)) for t, s, x in zip(ev.time_us, ev["source"], ev["text"],
                                                        strict=True)]  # fmt: skip


def truth_between(log: FlightLog, start_s: float, end_s: float) -> np.ndarray:
    """The simulator's true NED positions (about the take-off point) in [start_s, end_s]."""
    truth = log.topic("truth")
    t = truth.time_us / 1e6
    return np.asarray(truth["pos_ned_m"], dtype=float)[(t >= start_s) & (t <= end_s)]


def gps_north_error_m(log: FlightLog, start_s: float, end_s: float) -> np.ndarray:
    """North offset of the raw GPS fixes from truth, metres, for fixes in [start_s, end_s]."""
    truth, gps = log.topic("truth"), log.topic("sensors/gps")
    t = gps.time_us / 1e6
    keep = (t >= start_s) & (t <= end_s)
    at = [interp(gps.t_s[keep], truth.t_s, truth[name]) for name in
          ("lat_deg", "lon_deg", "alt_msl_m")]  # fmt: skip
    north_m, _, _ = geodetic2ned(
        gps["lat_deg"][keep], gps["lon_deg"][keep], gps["alt_msl_m"][keep], *at
    )
    return np.asarray(north_m, dtype=float)


def waypoint_problems(summary: dict) -> list[str]:
    """Why the waypoints were not all reached, and truly near when they were ([]: fine).

    The vehicle moves on when its *estimate* is within the acceptance radius, so at that
    moment the true distance is the radius plus the estimate's error along the line of
    sight. The bound is the radius plus NAV_ALLOWANCE_M: 3 sigma of a 1 m horizontal
    error, which the filter reaches with the modern receiver (and, averaging, nearly
    with the seed one).
    """
    problems = []
    missing = set(summary["waypoint_seqs"]) - set(summary["waypoints_reached"])
    if missing:
        problems.append(f"waypoints never reported reached: {sorted(missing)}")
    for seq, error, radius in zip(summary["waypoint_seqs"], summary["waypoint_errors_m"],
                                  summary["waypoint_radii_m"], strict=True):  # fmt: skip
        if error is not None and error > radius + NAV_ALLOWANCE_M:
            problems.append(
                f"waypoint {seq}: {error:.2f} m from truth when reached, more than its "
                f"{radius:g} m radius + {NAV_ALLOWANCE_M:g} m"
            )
    return problems


def mission_problems(summary: dict) -> list[str]:
    """Why a nominal flight was not one ([]: completed, landed, no failsafe, waypoints)."""
    problems = []
    if summary["completed"] is not True:
        problems.append(f"not completed: {summary['reason']}")
    if summary["landed_disarmed"] is not True:
        problems.append(f"not landed and disarmed at the end: {summary['final_mode']}")
    if summary["failsafes"]:
        problems.append(f"failsafes fired: {summary['failsafes']}")
    return problems + waypoint_problems(summary)


def assert_waypoints_reached(summary: dict) -> None:
    problems = waypoint_problems(summary)
    assert not problems, "\n".join(problems) + "\n" + describe(summary)
