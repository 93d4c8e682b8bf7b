"""Non-blocking MAVLink 2 UDP endpoints for the ground-station server.

`udpin:HOST:PORT` binds HOST:PORT and answers whoever talks to it: every peer address
heard within `peer_timeout_s` gets the broadcast messages. `udpout:HOST:PORT` sends to a
ground station that listens there (as PX4 does to 14550 and 14540), from an ephemeral
local port, and reads what comes back.

Each UDP datagram is parsed as whole MAVLink frames (one parser per peer address); bytes
left over at the end of a datagram are a truncated frame and are dropped, so a bad
datagram never corrupts the next one. Malformed frames (bad CRC, bad prefix,
truncation), frames of messages this dialect does not know, and gaps in a sender's
sequence numbers are counted in `stats`.

Signing (`core.signing`, docs/SIGNING.md): a link given a `LinkSigning` signs what
it sends and shares that state with every peer's parser, so a frame replayed from
another address is still a replay; frames refused by the signature check are counted
in `stats["signing_rejected"]` (by reason in the `LinkSigning`), not as malformed.
"""

from __future__ import annotations

import socket
from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from core.signing import LinkSigning, attach

KINDS = ("udpin", "udpout")
MAX_DATAGRAM = 65535


@dataclass(frozen=True, kw_only=True)
class Endpoint:
    kind: str  # "udpin" or "udpout"
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_endpoint(text: str) -> Endpoint:
    """`udpin:HOST:PORT` or `udpout:HOST:PORT` (`udp:` means udpin, as in mavutil)."""
    parts = text.split(":") if isinstance(text, str) else []
    if len(parts) != 3:
        raise ValueError(f"endpoint must be udpin:HOST:PORT or udpout:HOST:PORT, got {text!r}")
    kind, host, port_text = parts
    kind = "udpin" if kind == "udp" else kind
    if kind not in KINDS or not host:
        raise ValueError(f"endpoint must be udpin:HOST:PORT or udpout:HOST:PORT, got {text!r}")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"endpoint port must be a number, got {text!r}") from None
    if not (0 <= port <= 65535) or (kind == "udpout" and port == 0):
        raise ValueError(f"endpoint port out of range in {text!r}")
    return Endpoint(kind=kind, host=host, port=port)


class _Parser:
    """One sender address: its frame parser and the last sequence number per source."""

    def __init__(self, signing: LinkSigning | None = None) -> None:
        self.mav = _new_parser(signing)
        self.last_seq: dict[tuple[int, int], int] = {}


def _new_parser(signing: LinkSigning | None = None) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True  # bad frames come back as MAVLink_bad_data, not exceptions
    if signing is not None:
        attach(mav, signing)
    return mav


class UdpLink:
    """One endpoint: a non-blocking socket, its peers, its own outgoing sequence numbers."""

    def __init__(
        self,
        endpoint: Endpoint,
        *,
        system_id: int,
        component_id: int,
        stats: Counter,
        peer_timeout_s: float = 10.0,
        max_peers: int = 64,  # at least 16 ground stations each hear everything (issue 17)
        max_datagrams_per_read: int = 1000,
        signing: LinkSigning | None = None,
    ) -> None:
        self.endpoint = endpoint
        self.stats = stats
        self.peer_timeout_s = peer_timeout_s
        self.max_peers = max_peers
        self.max_datagrams_per_read = max_datagrams_per_read
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.signing = signing
        if signing is not None:
            attach(self.mav, signing)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self.sock.setblocking(False)
            address = _resolve(endpoint.host, endpoint.port)
            if endpoint.kind == "udpin":
                self.sock.bind(address)
                self.destination = None
            else:
                self.sock.bind(("0.0.0.0", 0))
                self.destination = address
        except OSError:
            self.sock.close()
            raise
        self.peers: dict[tuple[str, int], float] = {}  # address -> wall time last heard
        self._parsers: dict[tuple[str, int], _Parser] = {}
        # Optional observer of every frame: tap(direction "rx"/"tx", frame bytes, message).
        # The companion uses it to put the ground-station traffic into the flight log.
        self.tap = None

    @property
    def local_address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()

    # -- receiving -----------------------------------------------------------------
    def read(self, now_wall_s: float) -> list[tuple[mavlink.MAVLink_message, tuple[str, int]]]:
        """Every message waiting on the socket, with the address it came from."""
        out: list[tuple[mavlink.MAVLink_message, tuple[str, int]]] = []
        for _ in range(self.max_datagrams_per_read):
            try:
                data, address = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError:
                self.stats["rx_errors"] += 1
                break
            self.stats["rx_datagrams"] += 1
            out.extend((msg, address) for msg in self._parse(data, address, now_wall_s))
        return out

    def _parse(self, data: bytes, address: tuple[str, int], now_wall_s: float) -> list:
        parser = self._parsers.get(address)
        if parser is None:
            parser = _Parser(self.signing)
        try:
            msgs = parser.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises assorted errors on garbage
            self.stats["malformed"] += 1
            parser.mav = _new_parser(self.signing)
            return []
        if parser.mav.buf_len() > 0:  # a frame cut short at the end of the datagram
            self.stats["malformed"] += 1
            parser.mav = _new_parser(self.signing)
        good = []
        valid = False
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                rejected = self.signing is not None and msg.reason == "Invalid signature"
                self.stats["signing_rejected" if rejected else "malformed"] += 1
                # A sound frame with a wrong signature still names a ground station: it
                # gets the (signed) telemetry, so it can tell its key is not ours.
                valid = valid or rejected
                continue
            valid = True
            if self.tap is not None:
                self.tap("rx", msg.get_msgbuf(), msg)
            self._count_sequence(parser, msg)
            if isinstance(msg, mavlink.MAVLink_unknown):  # a sound frame we cannot decode
                self.stats["unknown_messages"] += 1
                continue
            good.append(msg)
        if valid:  # only a peer that sent a valid frame is remembered and answered
            self._remember(address, parser, now_wall_s)
        return good

    def _count_sequence(self, parser: _Parser, msg: mavlink.MAVLink_message) -> None:
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        last = parser.last_seq.get(source)
        if last is not None and seq != (last + 1) % 256:
            self.stats["seq_gaps"] += 1
        parser.last_seq[source] = seq

    def _remember(self, address: tuple[str, int], parser: _Parser, now_wall_s: float) -> None:
        if address not in self.peers and len(self.peers) >= self.max_peers:
            oldest = min(self.peers, key=self.peers.__getitem__)
            del self.peers[oldest]
            self._parsers.pop(oldest, None)
            self.stats["peers_dropped"] += 1
        self.peers[address] = now_wall_s
        self._parsers[address] = parser

    # -- sending -------------------------------------------------------------------
    def recipients(self, now_wall_s: float) -> list[tuple[str, int]]:
        """Where a broadcast goes: the udpout destination, or the recent udpin peers."""
        if self.destination is not None:
            return [self.destination]
        for address, heard in list(self.peers.items()):
            if now_wall_s - heard > self.peer_timeout_s:
                del self.peers[address]
                self._parsers.pop(address, None)
        return list(self.peers)

    def send(
        self,
        msg: mavlink.MAVLink_message,
        now_wall_s: float,
        to: tuple[str, int] | None = None,
    ) -> None:
        """Send to one address (a reply) or, with `to=None`, to every recipient."""
        addresses = self.recipients(now_wall_s) if to is None else [self._reply_address(to)]
        if not addresses:
            return
        data = msg.pack(self.mav)
        if self.tap is not None:
            self.tap("tx", data, msg)
        for address in addresses:
            try:
                self.sock.sendto(data, address)
                self.stats["tx_messages"] += 1
            except BlockingIOError:
                self.stats["tx_dropped"] += 1
            except OSError:
                self.stats["tx_errors"] += 1

    def _reply_address(self, to: tuple[str, int]) -> tuple[str, int]:
        # A udpout ground station listens at its destination whatever port it sent from.
        return self.destination if self.destination is not None else to


def _resolve(host: str, port: int) -> tuple[str, int]:
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise ValueError(f"cannot resolve endpoint host {host!r}: {exc}") from exc
    return infos[0][4][:2]
