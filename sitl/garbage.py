"""Random bytes and malformed MAVLink sent to a UDP port at a steady rate (seeded).

The frames are made to be rejected, never obeyed: random bytes; MAVLink 2 and 1 frames
with a wrong checksum; frames cut short; frames whose length byte lies; frames of
message ids no dialect knows; a lone start byte. A valid frame can only come out of the
random-byte case by chance.
"""

from __future__ import annotations

import random
import socket
import threading
import time
from collections import Counter

from pymavlink.dialects.v20 import common as mavlink

LOOPBACK = "127.0.0.1"
KINDS = ("random", "bad_crc", "truncated", "bad_length", "unknown_id", "v1_bad_crc", "lone_stx")


def _valid_frames(rng: random.Random) -> list[bytes]:
    """A few well-formed frames to spoil (a GCS-like sender, system 200), of messages that
    change nothing even if one survives the spoiling by chance."""
    mav = mavlink.MAVLink(None, srcSystem=200, srcComponent=190)
    messages = [
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
        mavlink.MAVLink_param_request_read_message(1, 1, b"WPNAV_SPEED", -1),
        mavlink.MAVLink_system_time_message(rng.getrandbits(63), rng.getrandbits(32)),
        mavlink.MAVLink_ping_message(rng.getrandbits(63), rng.getrandbits(32), 0, 0),
    ]
    return [bytes(m.pack(mav)) for m in messages]


def garbage_frame(rng: random.Random, valid: list[bytes]) -> tuple[str, bytes]:
    """One malformed datagram and its kind (one of KINDS)."""
    kind = rng.choice(KINDS)
    if kind == "random":
        return kind, rng.randbytes(rng.randint(1, 300))
    if kind == "lone_stx":
        return kind, bytes([0xFD])
    frame = bytearray(rng.choice(valid))
    if kind == "bad_crc":
        frame[-1] ^= rng.randint(1, 255)
    elif kind == "truncated":
        frame = frame[: rng.randint(1, len(frame) - 1)]
    elif kind == "bad_length":
        frame[1] = (frame[1] + rng.randint(1, 254)) % 256
    elif kind == "unknown_id":
        frame[7:10] = (0xFFFF00 + rng.randint(0, 255)).to_bytes(3, "little")
    elif kind == "v1_bad_crc":
        msg_id = rng.choice((0, 20, 2))  # HEARTBEAT, PARAM_REQUEST_READ, SYSTEM_TIME
        payload = rng.randbytes(rng.randint(0, 40))
        frame = bytearray([0xFE, len(payload), rng.randint(0, 255), 200, 190, msg_id, *payload])
        crc = mavlink.x25crc(bytes(frame[1:]))
        crc.accumulate(bytes([mavlink.mavlink_map[msg_id].crc_extra]))
        frame += (crc.crc ^ (1 << rng.randint(0, 15))).to_bytes(2, "little")  # one bit off
    return kind, bytes(frame)


class GarbageInjector:
    """Sends ``rate_hz`` malformed datagrams a second to 127.0.0.1:``port`` from a thread."""

    def __init__(self, *, port: int, rate_hz: float, seed: int = 0) -> None:
        if not 1 <= port <= 65535:
            raise ValueError(f"port must be in 1..65535, got {port!r}")
        if not 0 < rate_hz <= 100_000:
            raise ValueError(f"rate_hz must be in (0, 100000], got {rate_hz!r}")
        self.target = (LOOPBACK, port)
        self.rate_hz = rate_hz
        self._rng = random.Random(seed)
        self._valid = _valid_frames(self._rng)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((LOOPBACK, 0))
        self.stats: Counter = Counter()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> GarbageInjector:
        self._thread = threading.Thread(target=self._run, name="garbage", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        period_s = 0.01  # send in bursts of rate/100, a hundred times a second
        started_s = time.monotonic()
        sent = 0
        while not self._stop.is_set():
            due = int((time.monotonic() - started_s) * self.rate_hz)
            while sent < due:
                kind, data = garbage_frame(self._rng, self._valid)
                try:
                    self._sock.sendto(data, self.target)
                    self.stats[kind] += 1
                except OSError:  # nobody listening at the moment
                    self.stats["errors"] += 1
                sent += 1
            self._stop.wait(period_s)

    @property
    def sent(self) -> int:
        return sum(v for k, v in self.stats.items() if k != "errors")

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._sock.close()
