"""MAVProxy 1.8 (its interactive console fed on standard input) flies through quad-companion.

`wp load` a QGC WPL 110 file (seq 0 is home, as MAVProxy and ArduPilot write it; the
companion does not fly it), `wp list` reads it back, `param set` in and out of bounds,
`mode AUTO`, `arm throttle`, then MAVProxy prints "waypoint N" as MISSION_CURRENT moves,
the mission's RTL item brings the vehicle home and it lands and disarms.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import pytest
from interop_vehicle import BIN, HOME, Console, free_udp_port, start_vehicle  # noqa: E402

LAT, LON, ALT = HOME
DLAT = 25.0 / 111_200.0
DLON = 25.0 / (111_320.0 * math.cos(math.radians(LAT)))
ROWS = [  # seq, current, frame, command, p1..p4, lat, lon, alt, autocontinue
    (0, 1, 0, 16, 0, 0, 0, 0, LAT, LON, ALT, 1),  # home
    (1, 0, 3, 22, 0, 0, 0, 0, 0.0, 0.0, 10.0, 1),  # take-off where it stands
    (2, 0, 3, 16, 0, 2, 0, 0, LAT + DLAT, LON, 10.0, 1),
    (3, 0, 3, 16, 0, 2, 0, 0, LAT + DLAT, LON + DLON, 10.0, 1),
    (4, 0, 3, 20, 0, 0, 0, 0, 0.0, 0.0, 0.0, 1),  # return to launch (and land)
]


def write_wpl(path: Path) -> None:
    lines = ["QGC WPL 110"]
    for seq, cur, frame, cmd, p1, p2, p3, p4, lat, lon, alt, auto in ROWS:
        lines.append(
            "\t".join(str(v) for v in (seq, cur, frame, cmd, p1, p2, p3, p4))
            + f"\t{lat:.7f}\t{lon:.7f}\t{alt:.6f}\t{auto}"
        )
    path.write_text("\n".join(lines) + "\n")


def show_until(mp: Console, name: str, value: str, tries: int = 10) -> None:
    """`param show` until MAVProxy's copy of the parameter has `value`."""
    for _ in range(tries):
        mp.send(f"param show {name}")
        if mp.wait_for(rf"{name}\s+(-?[\d.]+)", 10.0).group(1) == value:
            return
        time.sleep(0.5)
    raise AssertionError(f"{name} never showed {value}:\n" + "\n".join(mp.lines[-20:]))


def arm_until_accepted(mp: Console, tries: int = 15) -> None:
    """The vehicle refuses to arm until its estimators have settled: ask every 2 s."""
    for _ in range(tries):
        mp.send("arm throttle")
        m = mp.wait_for(r"COMPONENT_ARM_DISARM: (\w+)", 10.0)
        if m.group(1) == "ACCEPTED":
            return
        time.sleep(2.0)
    raise AssertionError(f"arming refused {tries} times:\n" + "\n".join(mp.lines[-20:]))


def test_mavproxy_loads_a_wpl_mission_flies_it_in_auto_and_lands(spawn, tmp_path):
    port = free_udp_port()
    start_vehicle(spawn, f"udpout:127.0.0.1:{port}")
    write_wpl(tmp_path / "short.waypoints")
    mp = Console(
        [str(BIN / "mavproxy.py"), f"--master=udpin:127.0.0.1:{port}", "--no-state"], cwd=tmp_path
    )
    try:
        mp.wait_for(r"Detected vehicle 1:1", 30.0)
        mp.wait_for(r"Received (\d+) parameters", 30.0)

        mp.send("wp load short.waypoints")
        mp.wait_for(r"Sent all 5 waypoints", 20.0)
        mp.wait_for(r"MISSION_ACK: TYPE_MISSION: ACCEPTED", 10.0)
        mp.send("wp list")
        mp.wait_for(r"Requesting 5 waypoints", 10.0)
        listed = [
            mp.wait_for(r"^(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=", 10.0) for _ in ROWS
        ]
        for m, row in zip(listed, ROWS, strict=True):
            cmd, frame, lat, lon, alt = (float(v) for v in m.groups())
            assert (cmd, frame) == (row[3], row[2])
            assert (lat, lon, alt) == pytest.approx(row[8:11], abs=1e-6)

        mp.send("param set WPNAV_SPEED 400")  # cm/s, ArduCopter's unit
        show_until(mp, "WPNAV_SPEED", "400.0")
        mp.send("param set WPNAV_SPEED 9900")
        mp.wait_for(r"Param not set: WPNAV_SPEED: 9900 cm/s is outside", 10.0)
        show_until(mp, "WPNAV_SPEED", "400.0")

        mp.send("mode AUTO")
        mp.wait_for(r"DO_SET_MODE: ACCEPTED", 10.0)
        arm_until_accepted(mp)
        for n in (1, 2, 3, 4):
            mp.wait_for(rf"(^|> )waypoint {n}$", 60.0)
        mp.wait_for(r"Mode RTL", 20.0)
        mp.wait_for(r"AP: landed", 90.0)
        mp.wait_for(r"AP: disarmed", 20.0)
        mp.send("exit")
    finally:
        mp.stop()
    reached = [int(n) for n in re.findall(r"AP: reached item (\d+)", "\n".join(mp.lines))]
    assert reached == [1, 2, 3], reached  # seq 0 is home: not flown
