"""``quad-gcs`` with no command on a terminal is the shell: driven through a real
pseudo-terminal against a real ``quad-sitl up`` stack, it uploads a QGC survey with its
geofence and rally point (the later flight stays inside that fence), uploads a mission by
Tab completion, arms, takes off, sits idle longer than the vehicle's GCS failsafe timeout, flies the
mission, lands, and the vehicle never says FAILSAFE (in the shell nor in its log)."""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

from sitl_helpers import TEST_IMU_HZ

from core.geodesy import ned2geodetic
from core.mission.files import write_mission
from core.mission.model import (
    FRAME_GLOBAL_RELATIVE_ALT,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Mission,
    MissionItem,
)
from logs.reader import read_log
from logs.review import review_flight
from sitl.missions import HOME_UCC

SURVEY = Path(__file__).parent.parent / "data" / "missions" / "qgc4_survey.plan"
IDLE_S = 8.0  # longer than the companion's FS_GCS_TIMEOUT (5 s of wall time)


class Terminal:
    """A child process on a pseudo-terminal: send lines, wait for output."""

    def __init__(self, argv: list[str], env: dict[str, str], cwd) -> None:
        master, slave = os.openpty()
        self.proc = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave, env=env,
                                     cwd=cwd, start_new_session=True, close_fds=True)  # fmt: skip
        os.close(slave)
        self.master = master
        self.text = ""
        self.pos = 0  # expect() searches from here

    def _read(self, timeout_s: float) -> None:
        ready, _, _ = select.select([self.master], [], [], timeout_s)
        if ready:
            try:
                self.text += os.read(self.master, 65536).decode(errors="replace")
            except OSError:  # the child closed the terminal
                time.sleep(timeout_s)

    def expect(self, pattern: str, timeout_s: float = 30.0) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            m = rx.search(self.text, self.pos)
            if m:
                self.pos = m.end()
                return m
            if time.monotonic() > deadline:
                raise AssertionError(f"no {pattern!r} in {timeout_s} s:\n{self.text[-3000:]}")
            self._read(0.2)

    def send(self, text: str) -> None:
        os.write(self.master, text.encode())

    def idle(self, duration_s: float) -> None:
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self._read(0.2)

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            self.proc.wait(10)
        os.close(self.master)


def _mission(tmp_path):
    """Take off to 10 m, two waypoints 30 m apart; no land (the shell lands it)."""
    items = [MissionItem(seq=1, frame=FRAME_GLOBAL_RELATIVE_ALT, command=NAV_TAKEOFF, alt_m=10.0)]
    for north_m, east_m in ((0.0, 30.0), (30.0, 30.0)):
        lat, lon, _ = ned2geodetic(north_m, east_m, 0.0, HOME_UCC.lat_deg, HOME_UCC.lon_deg,
                                   HOME_UCC.alt_m)  # fmt: skip
        items.append(MissionItem(seq=len(items) + 1, frame=FRAME_GLOBAL_RELATIVE_ALT,
                                 command=NAV_WAYPOINT, param2=2.0, lat_deg=round(float(lat), 7),
                                 lon_deg=round(float(lon), 7), alt_m=10.0))  # fmt: skip
    path = tmp_path / "shellmission.waypoints"
    write_mission(Mission(items=tuple(items), home=HOME_UCC), path)
    return path


def _arm(term: Terminal, timeout_s: float = 90.0) -> None:
    """Arm, again while the vehicle refuses (its estimator converging), as a user would."""
    deadline = time.monotonic() + timeout_s
    while True:
        term.send("arm\n")
        m = term.expect(r"\n(armed|quad-gcs: vehicle refused: .*)")
        if m[1] == "armed":
            return
        assert time.monotonic() < deadline, term.text[-3000:]
        term.idle(2.0)


def test_the_shell_flies_a_mission_with_no_gcs_failsafe(spawn, tmp_path):
    _mission(tmp_path)
    stack = spawn([sys.executable, "-m", "sitl.cli", "up", "--speed", "3", "--imu-hz",
                   TEST_IMU_HZ, "--gcs", "udpout:127.0.0.1:9",
                   "--out", str(tmp_path / "up")])  # fmt: skip
    port = stack.wait_for(r"udpin:127\.0\.0\.1:(\d+) \(send first", timeout_s=90)[1]
    env = {**os.environ, "HOME": str(tmp_path), "TERM": "dumb", "PYTHONUNBUFFERED": "1",
           "QUAD_GCS_CONNECT": f"udpout:127.0.0.1:{port}"}  # fmt: skip
    term = Terminal([sys.executable, "-m", "gcs.cli"], env, tmp_path)  # no command: the shell
    try:
        term.expect(r"quad-gcs shell: vehicle 1 on udpout:127\.0\.0\.1:" + port, 60)
        term.expect(r"quad-gcs \w+> ")
        term.send(f"mission upload {SURVEY}\n")  # camera items, DO_JUMP, fence and rally
        term.expect(r"uploaded 13 items \(14 on the wire\), a geofence of 2 zones and 1 rally")
        term.send("mission up\t")  # Tab completes the action...
        term.expect(r"mission upload")
        term.send(" shellm\t")  # ...and the file name
        term.expect(r"shellmission\.waypoints")
        term.send("\n")
        term.expect(r"uploaded 3 items")
        _arm(term)
        term.send("takeoff 10\n")
        term.expect(r"taking off to 10 m")
        term.idle(IDLE_S)  # the keeper's heartbeat holds the failsafe off
        term.send("status\n")
        alt_m = float(term.expect(r"(-?\d+\.\d) m above home")[1])
        assert alt_m > 5.0, term.text[-2000:]
        term.send("start\n")
        term.expect(r"mission started")
        term.expect(r"vehicle: reached item 3", 180)  # the last: the mission is done
        term.send("land\n")
        term.expect(r"landing")
        term.expect(r"vehicle: disarmed", 120)
        term.send("exit\n")
        assert term.proc.wait(30) == 0, term.text[-3000:]
        term.idle(0.5)
    finally:
        term.close()
    assert "FAILSAFE" not in term.text, term.text
    assert "takeoff 10" in (tmp_path / ".quad_gcs_history").read_text()  # readline history
    stack.popen.send_signal(signal.SIGTERM)
    assert stack.popen.wait(60) == 0, stack.output
    log = read_log(stack.wait_for(r"log (\S+\.mcap)", timeout_s=5)[1])
    texts = [e.text for e in review_flight(log).events]
    assert "reached item 3" in texts, texts
    assert not [t for t in texts if t.startswith("FAILSAFE")], texts
