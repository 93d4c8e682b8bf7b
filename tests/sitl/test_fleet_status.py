"""`quad-gcs status --all`: every vehicle that sends to one ground-station port, or
that publishes on the Zenoh bus (through a router)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from gcs_fake_vehicle import FakeVehicle

QUAD_GCS = Path(sys.executable).with_name("quad-gcs")
HOME = (47.3977419, 8.5455938, 488.0)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def fleet():
    started: list[FakeVehicle] = []

    def make(port: int, sysids: list[int]) -> list[FakeVehicle]:
        for sysid in sysids:
            home = (HOME[0] + 0.001 * sysid, HOME[1], HOME[2])
            vehicle = FakeVehicle(device=f"udpout:127.0.0.1:{port}", sysid=sysid, home=home)
            started.append(vehicle.start())
        return started

    yield make
    for vehicle in started:
        vehicle.stop()


def test_status_all_lists_every_vehicle_by_system_id(fleet):
    port = _free_udp_port()
    fleet(port, [3, 1, 2])
    result = subprocess.run(
        [str(QUAD_GCS), "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "5"]
        + ["status", "--all", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    vehicles = json.loads(result.stdout)["vehicles"]
    assert [v["sysid"] for v in vehicles] == [1, 2, 3]
    latitudes = [v["position"]["lat_deg"] for v in vehicles]
    assert latitudes == pytest.approx([HOME[0] + 0.001 * s for s in (1, 2, 3)], abs=1e-6)


def test_status_all_table_has_a_line_per_vehicle_and_sysid_picks_one(fleet):
    port = _free_udp_port()
    fleet(port, [1, 2])
    base = [str(QUAD_GCS), "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "5"]
    table = subprocess.run(base + ["status", "--all"], capture_output=True, text=True, timeout=60)
    assert table.returncode == 0, table.stderr
    rows = table.stdout.strip().splitlines()
    assert rows[0].split()[0] == "sysid" and [r.split()[0] for r in rows[1:]] == ["1", "2"]
    one = subprocess.run(
        base[:1] + ["--sysid", "2"] + base[1:] + ["status", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert one.returncode == 0, one.stderr
    assert json.loads(one.stdout)["sysid"] == 2


def test_status_all_with_no_vehicle_exits_3():
    port = _free_udp_port()
    result = subprocess.run(
        [str(QUAD_GCS), "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "1"]
        + ["status", "--all"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 3 and "no vehicle heartbeat" in result.stderr


def test_status_all_from_the_zenoh_bus_through_a_router_lists_every_vehicle():
    from core import bus
    from logs.router import open_router

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{probe.getsockname()[1]}"
    router = open_router(listen=[endpoint])
    session = bus.open_session(connect=[endpoint], mode="client")
    stop = threading.Event()

    def publish() -> None:
        pubs = {vid: bus.TelemetryPublisher(session, vid) for vid in ("1", "2", "10")}
        t_us = 0
        while not stop.wait(0.05):
            t_us += 50_000
            for vid, pub in pubs.items():
                pub.publish("mode", {"mode": f"m{vid}", "armed": vid == "2", "landed": vid != "2"},
                            time_us=t_us)  # fmt: skip
                pub.publish("estimate/position", {"lat_deg": 51.0 + int(vid), "lon_deg": -8.0,
                            "alt_m": 20.0, "position_valid": True}, time_us=t_us)  # fmt: skip
        for pub in pubs.values():
            pub.close()

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        result = subprocess.run(
            [str(QUAD_GCS), "status", "--all", "--zenoh", endpoint, "--json"],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        stop.set()
        thread.join(5)
        session.close()
        router.close()
    assert result.returncode == 0, result.stderr
    vehicles = json.loads(result.stdout)["vehicles"]
    assert [v["vehicle_id"] for v in vehicles] == ["1", "2", "10"]
    assert [v["mode"] for v in vehicles] == ["m1", "m2", "m10"]
    assert [v["armed"] for v in vehicles] == [False, True, False]
    assert [v["lat_deg"] for v in vehicles] == [52.0, 53.0, 61.0]


def test_status_all_from_the_zenoh_bus_with_no_router_exits_3():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{probe.getsockname()[1]}"
    result = subprocess.run(
        [str(QUAD_GCS), "status", "--all", "--zenoh", endpoint],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 3 and "cannot reach the Zenoh bus" in result.stderr
