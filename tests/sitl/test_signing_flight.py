"""A signed session flies a mission: quad-sim + quad-companion --key + quad-gcs --key fly,
in lockstep; an unsigned ground station and one with another key are refused before
the flight, an unsigned `disarm --force` sent once the vehicle is armed is refused and
the mission completes, the refusals are reported on Zenoh, and the key shows up in no output
and on no Zenoh key or payload."""

from __future__ import annotations

import base64
import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import python_module

from core import bus
from core.signing import new_key_file

QUAD_GCS = str(Path(sys.executable).with_name("quad-gcs"))
MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t51.8935\t-8.4920\t20\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t6\t1
2\t0\t3\t16\t40\t2\t0\t0\t51.89368\t-8.4920\t6\t1
3\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""
ARM_AFTER_S = 10.0  # simulated seconds of sensor data before the estimates settle
# MISSION holds 40 s at its waypoint: the unsigned intruder (a fresh quad-gcs, seconds
# of start-up on a loaded machine) must find the vehicle still armed; with no hold the
# lockstep flight once landed first and the intruder's disarm found it disarmed


def _free_tcp_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class BusCapture:
    """Every sample on quad/** of a Zenoh session the processes connect to."""

    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{_free_tcp_port()}"
        self.session = bus.open_session(listen=[self.endpoint])
        self.samples: list[tuple[str, bytes]] = []
        self.sim_time_s = 0.0
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber("quad/**", self._on_sample)

    def _on_sample(self, sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        with self._lock:
            self.samples.append((key, payload))
        if key.endswith("/truth"):
            self.sim_time_s = json.loads(payload)["time_us"] * 1e-6

    def events(self) -> list[str]:
        with self._lock:
            return [json.loads(p)["text"] for k, p in self.samples if k.endswith("/event")]

    def wait_sim_time(self, time_s: float, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.sim_time_s < time_s:
            if time.monotonic() > deadline:
                raise AssertionError(f"simulated time {self.sim_time_s:.1f} s < {time_s} s")
            time.sleep(0.1)

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


@pytest.fixture
def capture():
    cap = BusCapture()
    yield cap
    cap.close()


def _gcs(port: int, *args: str, key: Path | None = None) -> subprocess.CompletedProcess:
    base = [QUAD_GCS, "--connect", f"udpout:127.0.0.1:{port}", "--timeout", "5"]
    command = base + (["--key", str(key)] if key else []) + list(args)
    return subprocess.run(command, capture_output=True, text=True, timeout=400)


def _fly_with_an_intruder(spawn, port: int, mission: Path, key: Path):
    """quad-gcs --key fly (tried again, at most 3 times, while the vehicle is not ready
    to arm); once it is armed, an unsigned quad-gcs tries `disarm --force`."""
    for _ in range(3):
        fly = spawn([QUAD_GCS, "--connect", f"udpout:127.0.0.1:{port}", "--timeout", "5",
                     "--key", str(key), "fly", str(mission), "--max-time", "300"])  # fmt: skip
        try:
            fly.wait_for(r"^armed$", timeout_s=120)
        except AssertionError:  # it ended without arming
            fly.popen.wait(timeout=10)
            if "arming refused" not in fly.output:
                return fly, None
            time.sleep(3.0)
            continue
        intruder = _gcs(port, "disarm", "--force")  # unsigned
        fly.popen.wait(timeout=400)
        return fly, intruder
    return fly, None


def test_a_signed_session_flies_and_refuses_unsigned_and_wrong_key_clients(
    spawn, tmp_path, capture
):
    key_path, wrong_path = tmp_path / "k.bin", tmp_path / "wrong.bin"
    key, wrong = new_key_file(key_path), new_key_file(wrong_path)
    mission = tmp_path / "hop.waypoints"
    mission.write_text(MISSION)
    params = tmp_path / "params.json"  # lockstep: no idle auto-disarm (sim time runs ahead)
    params.write_text(json.dumps({"version": 2, "params": {"DISARM_DELAY": 0.0}}))
    sim = spawn(python_module("sim.cli", "--link", "udpin:127.0.0.1:0", "--seed", "3",
                              "--gps-profile", "modern", "--sensor-profile", "modern",
                              "--zenoh-connect", capture.endpoint))  # fmt: skip
    sim_port = sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)").group(1)
    comp = spawn(python_module("companion.cli", "--sim", f"udpout:127.0.0.1:{sim_port}",
                               "--gcs", "udpin:127.0.0.1:0", "--gps-profile", "modern",
                               "--params", str(params), "--key", str(key_path),
                               "--zenoh-connect", capture.endpoint))  # fmt: skip
    port = int(comp.wait_for(r"udpin:127\.0\.0\.1:0 \(local 127\.0\.0\.1:(\d+)\)", 60).group(1))
    comp.wait_for(rf"signing with key {key.fingerprint} on udpin:127\.0\.0\.1:0; unsigned: none")
    capture.wait_sim_time(2.0)

    unsigned = _gcs(port, "arm")
    assert unsigned.returncode == 3, unsigned.stderr
    assert "the vehicle signs its link: pass --key FILE" in unsigned.stderr
    wrong_key = _gcs(port, "arm", key=wrong_path)
    assert wrong_key.returncode == 3, wrong_key.stderr
    assert "does the vehicle sign with this key" in wrong_key.stderr

    capture.wait_sim_time(ARM_AFTER_S)
    fly, intruder = _fly_with_an_intruder(spawn, port, mission, key_path)
    assert fly.popen.returncode == 0, fly.output
    fly.wait_for("mission complete, landed and disarmed", timeout_s=10)
    assert "reached item 2/3" in fly.output
    assert intruder is not None and intruder.returncode == 3, intruder and intruder.stderr

    comp.stop()
    comp.wait_for(r"signing rejected (\d+) frames", timeout_s=30)
    assert any(e.startswith("Signing rejected") for e in capture.events())

    secrets = [key.secret, wrong.secret]
    runs = (unsigned, wrong_key, intruder)
    texts = [sim.output, comp.output, fly.output] + [r.stdout + r.stderr for r in runs]
    for secret in secrets:
        for form in (secret.hex(), secret.hex().upper(), base64.b64encode(secret).decode()):
            assert all(form not in text for text in texts)
    for key_expr, payload in capture.samples:
        assert all(s not in payload and s.hex().encode() not in payload for s in secrets)
        assert all(base64.b64encode(s) not in payload for s in secrets)
        if key_expr.endswith("/mavlink"):
            frame = base64.b64decode(json.loads(payload)["data_b64"])
            assert all(s not in frame for s in secrets)
    assert any(k.endswith("/mavlink") for k, _ in capture.samples)  # frames were checked
