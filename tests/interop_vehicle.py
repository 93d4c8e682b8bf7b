"""For the real-client tests: the simulator and quad-companion as processes on loopback.

The simulator runs in real time at `SPEED` times (the clients' timeouts are wall clock).
At 2x the simulator and the companion take about 15 % and 20 % of a core; at 3x the
clients cope too, but once, with the machine loaded (load average 5 on 2 cores), the
companion fell behind and its attitude estimate diverged, so 2x it is. The modern
sensor and GPS profiles make the short missions fly the same way each time. Every
process is started through conftest's `spawn` or a `Console`, and stopped by the test.
"""

from __future__ import annotations

import contextlib
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

BIN = Path(sys.executable).parent
SPEED = 2.0
SEED = 3
HOME = (51.8935, -8.4920, 20.0)  # quad-sim's default home (University College Cork)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_vehicle(spawn, gcs_url: str, *more_gcs_urls: str):
    """quad-sim and quad-companion, the companion's ground station at `gcs_url` (and more)."""
    sim = spawn(
        [
            str(BIN / "quad-sim"),
            "--link",
            "udpin:127.0.0.1:0",
            "--speed",
            str(SPEED),
            "--seed",
            str(SEED),
            "--gps-profile",
            "modern",
            "--sensor-profile",
            "modern",
            "--no-zenoh",
        ]
    )
    sim_port = int(sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)").group(1))
    companion = spawn(
        [
            str(BIN / "quad-companion"),
            "--sim",
            f"udpout:127.0.0.1:{sim_port}",
            "--gcs",
            gcs_url,
            *(arg for url in more_gcs_urls for arg in ("--gcs", url)),
            "--gps-profile",
            "modern",
            "--no-zenoh",
        ]
    )
    companion.wait_for(r"quad-companion: vehicle link")
    return sim, companion


class Console:
    """An interactive program fed on standard input; output lines collected by a thread."""

    def __init__(self, args: list[str], *, cwd: Path) -> None:
        self.popen = subprocess.Popen(
            args,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=cwd,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))
            self._q.put(line.rstrip("\n"))

    def send(self, command: str) -> None:
        self.popen.stdin.write(command + "\n")
        self.popen.stdin.flush()

    def wait_for(self, pattern: str, timeout_s: float = 30.0) -> re.Match:
        """The next output line matching `pattern` (lines before it are consumed)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._q.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if m := rx.search(line):
                return m
        raise AssertionError(
            f"no line matching {pattern!r} within {timeout_s} s; last lines:\n"
            + "\n".join(self.lines[-40:])
        )

    def stop(self) -> None:
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, signal.SIGTERM)
            try:
                self.popen.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)


def fly_with_mavsdk(spawn, session, timeout_s: float, *, catch=(AssertionError, TimeoutError),
                    said=lambda text: True, log: list[str] | None = None):  # fmt: skip
    """Start the vehicle, run ``session(port)`` (a MAVSDK coroutine) within timeout_s,
    MAVSDK's own log kept rather than printed, and return what it returns. A failure in
    ``catch`` becomes an AssertionError that adds the last of what MAVSDK said (the
    lines ``said`` keeps) and of the companion's output. ``log``: a list that receives
    every line MAVSDK said, for the caller's own checks."""
    import asyncio

    import mavsdk

    port = free_udp_port()
    texts: list[str] = [] if log is None else log

    def keep(level, message, file, line) -> bool:
        texts.append(message)
        return True  # kept here, not printed

    mavsdk.log_subscribe(keep)
    _sim, companion = start_vehicle(spawn, f"udpout:127.0.0.1:{port}")
    try:
        return asyncio.run(asyncio.wait_for(session(port), timeout_s))
    except catch as exc:
        kept = [t for t in texts if said(t)]
        raise AssertionError(
            f"{exc!r}\nMAVSDK said: {kept[-25:]}\ncompanion: {companion.lines[-15:]}"
        ) from exc
    finally:
        mavsdk.log_unsubscribe()
