"""The flight log's time line is simulated time: a lockstep flight (several times faster
than real time) gives an MCAP whose duration is the simulated one, in ``quad-logs info``,
the report and Foxglove (which plays by log time), and nothing is thinned by wall time."""

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from sitl_helpers import TEST_IMU_HZ, run_sitl, short_mission

REPO = Path(__file__).resolve().parents[2]


def _quad_logs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "logs.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def lockstep_flight(tmp_path_factory):
    from conftest import Proc

    tmp_path = tmp_path_factory.mktemp("lockstep")
    procs = []

    def spawn(argv, **kw):
        proc = Proc(argv, **kw)
        procs.append(proc)
        return proc

    started_ns = time.time_ns()
    try:
        summary, _ = run_sitl(
            spawn, tmp_path, "--mission", str(short_mission(tmp_path)), "--imu-hz", TEST_IMU_HZ
        )
    finally:
        for proc in procs:
            proc.stop()
    return summary, Path(summary["log_path"]), (started_ns, time.time_ns())


def test_the_mcap_spans_the_simulated_flight_not_the_recorders_wall_clock(lockstep_flight):
    summary, path, (started_ns, ended_ns) = lockstep_flight
    assert summary["completed"], summary["reason"]
    # the oracle: the span of the simulator's own sample times, read from the payloads
    imu_us, wall_ns = [], []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/sensors/imu"):
                time_us = json.loads(message.data)["time_us"]
                imu_us.append(time_us)
                assert message.log_time == time_us * 1000
                wall_ns.append(message.publish_time)
    sim_s = (max(imu_us) - min(imu_us)) / 1e6
    assert started_ns < min(wall_ns) <= max(wall_ns) < ended_ns  # publish time: the wall clock
    # lockstep runs at whatever speed the machine allows (about 10x on an idle one, the
    # speed-up in the summary): the file's duration must be the simulated span all the same
    info = json.loads(_quad_logs("info", str(path), "--json").stdout)
    assert info["duration_s"] == pytest.approx(sim_s, rel=0.01)
    report = _quad_logs("report", str(path), "--out", str(path.parent / "rep"), "--json")
    assert report.returncode == 0, report.stderr
    metrics = json.loads((path.parent / "rep" / "metrics.json").read_text())
    assert metrics["duration_s"] == pytest.approx(info["duration_s"], rel=0.01)
    # one waypoint error: the report (mission from the log's MAVLink frames) and the run's
    # summary (mission from the file) give the same numbers, and the autopilot's own test
    # passed at every waypoint of the completed mission
    report_errors = {a["seq"]: a["error_m"] for a in metrics["waypoint_arrivals"]}
    assert [report_errors[seq] for seq in summary["waypoint_seqs"]] == pytest.approx(
        summary["waypoint_errors_m"], abs=1e-9
    )
    assert summary["waypoint_within"] == [True] * len(summary["waypoint_seqs"])


def test_every_gps_fix_is_in_the_foxglove_gps_channel_at_its_own_time(lockstep_flight):
    _, path, _ = lockstep_flight
    fixes_ns, foxglove_ns, latitudes = [], [], {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/sensors/gps"):
                gps = json.loads(message.data)
                if gps["fix_type"] >= 2:
                    fixes_ns.append(gps["time_us"] * 1000)
                    latitudes.setdefault(gps["time_us"], gps["lat_deg"])
            elif channel.topic == "foxglove/gps":
                foxglove_ns.append(message.log_time)
    assert len(fixes_ns) > 100
    assert sorted(foxglove_ns) == sorted(fixes_ns)
    # the protobuf channel reads back through the review's reader (quad-logs export)
    out = path.parent / "fixes.csv"
    done = _quad_logs("export", str(path), "--topic", "foxglove/gps", "--csv", str(out))
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(out.open()))
    assert [int(r["time_us"]) * 1000 for r in rows] == sorted(fixes_ns)
    assert [float(r["latitude"]) for r in rows] == [latitudes[t] for t in sorted(latitudes)]
