"""Zenoh for fleets: sessions listen on loopback only unless told otherwise, and two
processes on different "machines" reach each other through a router only."""

from __future__ import annotations

import ipaddress
import os
import re
import signal
import socket
import sys
import time
from pathlib import Path

import pytest
from conftest import python_module

from core import bus
from logs.router import open_router

PROBE = str(Path(__file__).resolve().parents[1] / "zenoh_probe.py")


# -------------------------------------------------------------------- listeners
def _socket_inodes() -> set[int]:
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if m := re.fullmatch(r"socket:\[(\d+)\]", target):
            inodes.add(int(m.group(1)))
    return inodes


def _address(hex_address: str) -> tuple[str, int]:
    host_hex, port_hex = hex_address.split(":")
    raw = bytes.fromhex(host_hex)
    if len(raw) == 4:
        host = socket.inet_ntop(socket.AF_INET, raw[::-1])
    else:  # four little-endian 32-bit words
        words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
        host = socket.inet_ntop(socket.AF_INET6, words)
    return host, int(port_hex, 16)


def listeners() -> set[tuple[str, str, int]]:
    """This process's listening TCP sockets and bound UDP sockets: (proto, host, port)."""
    mine = _socket_inodes()
    found = set()
    for proto, wanted_state in (("tcp", "0A"), ("tcp6", "0A"), ("udp", "07"), ("udp6", "07")):
        with open(f"/proc/self/net/{proto}") as table:
            next(table)
            for line in table:
                fields = line.split()
                local, state, inode = fields[1], fields[3], int(fields[9])
                if inode in mine and state == wanted_state:
                    found.add((proto, *_address(local)))
    return found


def _is_loopback(host: str) -> bool:
    address = ipaddress.ip_address(host)
    mapped = getattr(address, "ipv4_mapped", None)
    return (mapped or address).is_loopback


def _opened_by(open_it) -> set[tuple[str, str, int]]:
    before = listeners()
    session = open_it()
    try:
        time.sleep(0.3)  # zenoh opens its listeners on its own threads
        return listeners() - before
    finally:
        session.close()


def _free_tcp_endpoint() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


def test_a_default_session_opens_no_listener_at_all():
    assert _opened_by(bus.open_session) == set()


def test_the_companion_and_simulator_telemetry_by_default_open_no_listener():
    from companion.telemetry import make_telemetry
    from sim.telemetry import SimTelemetry

    assert _opened_by(lambda: make_telemetry("1", connect=[], listen=[]).session) == set()
    sim = lambda: SimTelemetry("1", connect=[], listen=[], truth_every=5, seed=0).session  # noqa: E731
    assert _opened_by(sim) == set()


@pytest.mark.parametrize("mode", ["peer", "client"])
def test_a_session_that_connects_listens_on_loopback_only(mode):
    endpoint = _free_tcp_endpoint()
    if mode == "client":
        hub = open_router(listen=[endpoint])
    else:
        hub = bus.open_session(listen=[endpoint])
    try:
        opened = _opened_by(lambda: bus.open_session(connect=[endpoint], mode=mode))
    finally:
        hub.close()
    assert all(_is_loopback(host) for _, host, _ in opened), opened
    if mode == "peer":
        assert opened  # the loopback listener other peers met at the hub connect to
    else:
        assert opened == set()  # a client never listens


def test_a_non_loopback_listener_is_opened_only_when_asked_for():
    opened = _opened_by(lambda: bus.open_session(listen=["tcp/0.0.0.0:0"]))
    assert opened and not all(_is_loopback(host) for _, host, _ in opened)


def test_the_router_listens_where_it_is_told():
    endpoint = _free_tcp_endpoint()
    opened = _opened_by(lambda: open_router(listen=[endpoint]))
    assert opened == {("tcp", "127.0.0.1", int(endpoint.rsplit(":", 1)[1]))}


# ------------------------------------------------------------------------ router
def _counts(proc) -> tuple[int, int, int]:
    for line in reversed(list(proc.lines)):
        if m := re.fullmatch(r"got (\d+) peers (\d+) routers (\d+)", line):
            return int(m.group(1)), int(m.group(2)), int(m.group(3))
    return 0, 0, 0


def _wait(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


def test_two_clients_exchange_data_only_while_the_router_is_up(spawn):
    endpoint = _free_tcp_endpoint()

    def start_router():
        router = spawn(python_module("logs.cli", "router", "--listen", endpoint))
        router.wait_for(rf"router \w+ listening on {re.escape(endpoint)}", timeout_s=60)
        return router

    router = start_router()
    sub = spawn([sys.executable, PROBE, "sub", endpoint])
    pub = spawn([sys.executable, PROBE, "pub", endpoint])
    sub.wait_for("sub open", timeout_s=60)
    pub.wait_for("pub open", timeout_s=60)
    assert _wait(lambda: _counts(sub)[0] >= 5, 20), "no data through the router"
    assert _counts(sub)[1:] == (0, 1)  # no peer: the publisher is met through the router only

    router.stop()
    assert _wait(lambda: _counts(sub)[2] == 0, 20), "the router is still seen"
    down = _counts(sub)[0]
    time.sleep(2.0)  # 40 samples are published meanwhile
    assert _counts(sub)[0] == down, "data arrived with the router down"

    start_router()
    assert _wait(lambda: _counts(sub)[0] >= down + 5, 30), "no data once the router is back"
    assert _counts(sub)[1] == 0


def test_the_recorder_in_client_mode_records_through_the_router(spawn, tmp_path):
    endpoint = _free_tcp_endpoint()
    refused = spawn(python_module("logs.cli", "record", "--mode", "client", "--connect",
                                  endpoint, "--out", str(tmp_path)))  # fmt: skip
    assert refused.popen.wait(timeout=60) == 2
    assert "cannot open the Zenoh session" in refused.output
    router = spawn(python_module("logs.cli", "router", "--listen", endpoint))
    router.wait_for("listening on", timeout_s=60)
    recorder = spawn(python_module("logs.cli", "record", "--mode", "client", "--connect",
                                   endpoint, "--out", str(tmp_path)))  # fmt: skip
    recorder.wait_for("recording quad/", timeout_s=60)
    pub = spawn([sys.executable, PROBE, "pub", endpoint])
    pub.wait_for("pub open", timeout_s=60)
    time.sleep(1.0)
    pub.stop()
    recorder.stop(signal.SIGINT)
    wrote = recorder.wait_for(r"wrote (\S+probe_\S+\.mcap) \((\d+) messages\)", timeout_s=30)
    assert int(wrote.group(2)) >= 5


def test_the_simulator_in_client_mode_publishes_through_the_router(spawn, tmp_path):
    from sim.hil_client import HilClient

    endpoint = _free_tcp_endpoint()
    sim_args = ("sim.cli", "--link", "udpin:127.0.0.1:0", "--imu-hz", "50", "--vehicle-id", "s7",
                "--zenoh-mode", "client", "--zenoh-connect", endpoint)  # fmt: skip
    refused = spawn(python_module(*sim_args))
    assert refused.popen.wait(timeout=60) == 2
    assert re.search(r"^quad-sim: error: .+$", refused.output, re.M), refused.output
    router = spawn(python_module("logs.cli", "router", "--listen", endpoint))
    router.wait_for("listening on", timeout_s=60)
    recorder = spawn(python_module("logs.cli", "record", "--mode", "client", "--connect",
                                   endpoint, "--out", str(tmp_path)))  # fmt: skip
    recorder.wait_for("recording quad/", timeout_s=60)
    sim = spawn(python_module(*sim_args, "--duration", "4"))
    port = int(sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)", timeout_s=60).group(1))
    client = HilClient(("127.0.0.1", port))
    try:
        client.hello()
        client.lockstep(200, [1.0] * 4)  # 4 s of sensor steps at 50 Hz, motors idle
    finally:
        client.close()
    assert sim.popen.wait(timeout=30) == 0
    recorder.stop(signal.SIGINT)
    wrote = recorder.wait_for(r"wrote (\S+/s7_\S+\.mcap) \((\d+) messages\)", timeout_s=30)
    assert int(wrote.group(2)) >= 150  # the IMU samples, at least, came through the router
