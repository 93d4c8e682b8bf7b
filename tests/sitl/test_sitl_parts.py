"""The SITL harness's parts without the stack: fault specs, the UDP relay, the garbage
injector, the default mission, the command line's refusals."""

from __future__ import annotations

import math
import random
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from core.mission.files import read_mission, write_mission
from core.mission.model import NAV_RETURN_TO_LAUNCH, NAV_TAKEOFF, NAV_WAYPOINT
from core.mission.summary import summarize
from gcs.relay import RelayConfig, UdpRelay
from sitl.faults import parse_faults
from sitl.garbage import KINDS, _valid_frames, garbage_frame
from sitl.missions import default_mission


# -- fault specs -------------------------------------------------------------------------
def test_fault_specs_are_split_between_simulator_relay_and_harness():
    plan = parse_faults(
        [
            "gps-loss:30:40",
            "gps-glitch:50:55",
            "sensor-freeze:1:2",
            "gust:3:4.5",
            "hil-drop:7:8",
            "gcs-loss:60",
            "gcs-loss:10:20",
            "gcs-drop:20%",
            "gcs-garbage:1000",
            "companion-kill:45.5",
        ]
    )
    assert plan.sim_args == (
        "--gps-loss", "30:40", "--gps-glitch", "50:55", "--sensor-freeze", "1:2",
        "--gust", "3:4.5", "--link-drop", "7:8",
    )  # fmt: skip
    assert plan.gcs_blackouts_s == ((60.0, math.inf), (10.0, 20.0))
    assert plan.gcs_drop_probability == pytest.approx(0.2)
    assert plan.garbage_rate_hz == 1000.0
    assert plan.companion_kill_s == 45.5
    assert plan.needs_relay


@pytest.mark.parametrize(
    "spec",
    ["gps-loss:40:30", "gps-loss:30", "gcs-drop:1.5", "gcs-drop:", "wobble:1:2",
     "companion-kill:x", "gcs-garbage:0", "gust:-1:3"],
)  # fmt: skip
def test_a_bad_fault_spec_is_refused_with_the_spec_in_the_message(spec):
    with pytest.raises(ValueError, match=spec.split(":")[0]):
        parse_faults([spec])


def test_no_fault_needs_no_relay():
    assert not parse_faults([]).needs_relay
    assert not parse_faults(["gps-loss:1:2"]).needs_relay


# -- relay -------------------------------------------------------------------------------
class _Echo:
    """A vehicle stand-in: answers every datagram with b"re:" + the datagram."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.received: list[bytes] = []

    def serve(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, peer = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            self.received.append(data)
            self.sock.sendto(b"re:" + data, peer)


def _exchange(relay: UdpRelay, echo: _Echo, count: int) -> list[bytes]:
    """Send `count` datagrams through the relay; the echo answers; the replies heard."""
    import threading

    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.settimeout(0.5)
    server = threading.Thread(target=echo.serve, args=(1.0 + count * 0.002,))
    server.start()
    replies = []
    try:
        for i in range(count):
            client.sendto(f"m{i}".encode(), ("127.0.0.1", relay.port))
            time.sleep(0.001)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            try:
                replies.append(client.recv(2048))
            except TimeoutError:
                break
    finally:
        server.join()
        client.close()
    return replies


def test_the_relay_passes_every_datagram_both_ways_without_faults():
    echo = _Echo()
    relay = UdpRelay(vehicle_port=echo.port, config=RelayConfig()).start()
    try:
        replies = _exchange(relay, echo, 50)
    finally:
        relay.close()
        echo.sock.close()
    assert sorted(replies) == sorted(f"re:m{i}".encode() for i in range(50))
    assert relay.stats["up"] == 50 and relay.stats["down"] == 50


def test_the_relay_drops_everything_inside_a_blackout_window():
    echo = _Echo()
    relay = UdpRelay(
        vehicle_port=echo.port,
        config=RelayConfig(blackouts_s=((10.0, math.inf),)),
        clock=lambda: 12.0,
    ).start()
    try:
        replies = _exchange(relay, echo, 20)
    finally:
        relay.close()
        echo.sock.close()
    assert replies == [] and echo.received == []
    assert relay.stats["blackout_up"] == 20


def test_the_relay_drops_about_the_given_fraction_with_a_seeded_generator():
    echo = _Echo()
    relay = UdpRelay(
        vehicle_port=echo.port, config=RelayConfig(drop_probability=0.2, seed=3)
    ).start()
    try:
        replies = _exchange(relay, echo, 400)
    finally:
        relay.close()
        echo.sock.close()
    up = relay.stats["up"]
    # binomial(400, 0.8): mean 320, sd 8; both ways: 0.64 of 400 = 256, sd about 10
    assert 280 <= up <= 360
    assert 200 <= len(replies) <= 310
    assert relay.stats["dropped_up"] + up == 400


def test_the_relay_refuses_a_bad_drop_probability():
    with pytest.raises(ValueError, match="1.0"):
        RelayConfig(drop_probability=1.0)


# -- garbage -----------------------------------------------------------------------------
def test_no_garbage_frame_decodes_as_a_known_mavlink_message():
    rng = random.Random(7)
    valid = _valid_frames(rng)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    kinds = set()
    decoded = []
    for _ in range(20_000):
        kind, frame = garbage_frame(rng, valid)
        kinds.add(kind)
        parser = mavlink.MAVLink(None)  # a fresh parser per datagram, as the companion's
        parser.robust_parsing = True
        for msg in parser.parse_buffer(frame) or []:
            name = msg.get_type()  # UNKNOWN_<id>: an id no dialect knows, by design
            if name != "BAD_DATA" and not name.startswith("UNKNOWN_"):
                decoded.append((kind, name))
    assert kinds == set(KINDS)
    assert decoded == []


# -- the default mission -----------------------------------------------------------------
def test_the_default_mission_is_a_short_survey_near_ucc_ending_with_return(tmp_path):
    mission = default_mission()
    path = tmp_path / "default.waypoints"
    write_mission(mission, path)
    again = read_mission(path)
    assert again == mission
    commands = [item.command for item in mission.items]
    assert commands[0] == NAV_TAKEOFF and commands[-1] == NAV_RETURN_TO_LAUNCH
    assert commands.count(NAV_WAYPOINT) >= 3
    assert all(item.alt_m == 20.0 for item in mission.items if item.command != 20)
    summary = summarize(mission, speed_m_s=5.0)
    horizontal_m = sum(math.hypot(leg.distance_m, 0) for leg in summary.legs)
    assert 200.0 <= horizontal_m <= 600.0
    for item in mission.items:
        if item.command == NAV_WAYPOINT:
            assert abs(item.lat_deg - 51.8935) < 0.002 and abs(item.lon_deg + 8.4920) < 0.003


# -- the command line --------------------------------------------------------------------
def test_quad_sitl_refuses_a_bad_fault_spec_in_one_line_with_exit_2(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "sitl.cli", "run", "--fault", "gps-loss:9", "--out",
         str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "gps-loss:9" in result.stderr


def test_quad_sitl_refuses_a_missing_mission_file_with_exit_2(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "sitl.cli", "run", "--mission", str(tmp_path / "none.txt"),
         "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 2
    assert "none.txt" in result.stderr
