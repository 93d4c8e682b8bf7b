"""A loopback UDP relay between ground stations and a vehicle, losing packets on purpose.

Ground stations send to the relay's port (``udpout:127.0.0.1:<relay.port>``); each one
gets its own upstream socket to the vehicle's port, so the vehicle sees one peer per
ground station and its answers go back to the right one. Every datagram, in either
direction, is dropped while the clock is inside a blackout window, and otherwise with
``drop_probability`` (a seeded generator: the same seed drops the same datagrams of the
same traffic). Loopback only: the relay binds 127.0.0.1 and talks to 127.0.0.1.

    relay = UdpRelay(vehicle_port=14551, config=RelayConfig(drop_probability=0.2, seed=1))
    relay.start()        # a thread; relay.port is the ground-station side
    ...
    relay.close()
"""

from __future__ import annotations

import math
import random
import select
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from gcs.link import roomy_receive_buffer

LOOPBACK = "127.0.0.1"
MAX_DATAGRAM = 65535
MAX_CLIENTS = 16


@dataclass(frozen=True, kw_only=True)
class RelayConfig:
    drop_probability: float = 0.0  # per datagram, both directions
    blackouts_s: tuple[tuple[float, float], ...] = ()  # [start, end) on the relay's clock
    seed: int = 0

    def __post_init__(self) -> None:
        p = self.drop_probability
        if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 <= p < 1.0:
            raise ValueError(f"drop_probability must be in [0, 1), got {p!r}")
        for window in self.blackouts_s:
            start, end = window
            if not (math.isfinite(start) and start >= 0 and end > start):
                raise ValueError(f"blackout window {window!r} must be 0 <= start < end")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an int, got {self.seed!r}")

    def in_blackout(self, t_s: float) -> bool:
        return any(start <= t_s < end for start, end in self.blackouts_s)


class UdpRelay:
    """Forwards between ground stations on ``port`` and the vehicle on ``vehicle_port``.

    ``clock`` gives the time the blackout windows are written in (default: seconds since
    ``start()``); the SITL harness passes the simulation time. ``stats`` counts
    ``up``/``down`` forwarded and ``dropped_up``/``dropped_down`` (random) and
    ``blackout_up``/``blackout_down`` datagrams.
    """

    def __init__(
        self,
        *,
        vehicle_port: int,
        config: RelayConfig,
        port: int = 0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if not 1 <= vehicle_port <= 65535:
            raise ValueError(f"vehicle_port must be in 1..65535, got {vehicle_port!r}")
        self.config = config
        self.vehicle = (LOOPBACK, vehicle_port)
        self._rng = random.Random(config.seed)
        self._started_s = time.monotonic()
        self._clock = clock or (lambda: time.monotonic() - self._started_s)
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        roomy_receive_buffer(self._listen)  # the relay adds no loss of its own when starved
        self._listen.bind((LOOPBACK, port))
        self._upstream: dict[tuple[str, int], socket.socket] = {}
        self._client_of: dict[socket.socket, tuple[str, int]] = {}
        self.stats: Counter = Counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self._listen.getsockname()[1]

    def start(self) -> UdpRelay:
        self._started_s = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="udp-relay", daemon=True)
        self._thread.start()
        return self

    def _passes(self, direction: str) -> bool:
        if self.config.in_blackout(self._clock()):
            self.stats[f"blackout_{direction}"] += 1
            return False
        if self.config.drop_probability and self._rng.random() < self.config.drop_probability:
            self.stats[f"dropped_{direction}"] += 1
            return False
        self.stats[direction] += 1
        return True

    def _upstream_for(self, client: tuple[str, int]) -> socket.socket | None:
        sock = self._upstream.get(client)
        if sock is None:
            if len(self._upstream) >= MAX_CLIENTS:
                self.stats["refused_clients"] += 1
                return None
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            roomy_receive_buffer(sock)
            sock.bind((LOOPBACK, 0))
            sock.connect(self.vehicle)
            self._upstream[client] = sock
            self._client_of[sock] = client
        return sock

    def _run(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self._listen, *self._client_of], [], [], 0.1)
            for sock in readable:
                try:
                    if sock is self._listen:
                        data, client = sock.recvfrom(MAX_DATAGRAM)
                        if client[0] != LOOPBACK:
                            self.stats["refused_clients"] += 1
                            continue
                        upstream = self._upstream_for(client)
                        if upstream is not None and self._passes("up"):
                            upstream.send(data)
                    else:
                        data = sock.recv(MAX_DATAGRAM)
                        if self._passes("down"):
                            self._listen.sendto(data, self._client_of[sock])
                except OSError:  # ICMP port unreachable while a peer is not up: try later
                    self.stats["socket_errors"] += 1

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        for sock in [self._listen, *self._client_of]:
            sock.close()
        self._upstream.clear()
        self._client_of.clear()
