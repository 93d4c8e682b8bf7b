"""The vehicle side of the MAVLink parameter protocol over a `ParamStore`.

A real parameter is REAL32 on the wire, an integer one (`ParamSpec.integer`) INT32, in
the encoding the vehicle declares in AUTOPILOT_VERSION (`encoding`: ArduPilot's "cast",
the integer's float, or PX4's "bytewise", its bytes; `core.mavlink.param_to_wire`); a
PARAM_SET is decoded by its own param_type in that encoding, and an integer parameter
takes only a whole number (a bytewise 2 read as a cast float, 2.8e-45, is refused).
Parameters are indexed in registration order. PARAM_REQUEST_LIST streams every
PARAM_VALUE (with index and count) to the peer that asked, paced by a token bucket
(`rate_hz`, bursts of `burst`) so a UDP burst is not lost; a new request restarts that
peer's stream. PARAM_REQUEST_READ answers by index
(param_index >= 0) or by name (-1); an unknown one is not answered (ArduPilot's
behaviour) and is counted. PARAM_SET sets within bounds and answers the new
PARAM_VALUE to every ground station; a value out of bounds, not a whole number where
one is needed, or refused by the autopilot is answered with the unchanged PARAM_VALUE and
a STATUSTEXT saying why (ArduPilot's behaviour); an unknown name gets the STATUSTEXT only.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from companion.mission_protocol import Client
from companion.params import ParamError, ParamStore
from core.mavlink import PARAM_CAST, PARAM_ENCODINGS, param_from_wire, param_to_wire


class ParamProtocol:
    def __init__(
        self,
        store: ParamStore,
        *,
        send: Callable[[Client, mavlink.MAVLink_message], None],
        broadcast: Callable[[mavlink.MAVLink_message], None],
        say: Callable[[str, int], None],
        stats: Counter,
        rate_hz: float = 400.0,
        burst: int = 20,
        encoding: str = PARAM_CAST,
    ) -> None:
        if encoding not in PARAM_ENCODINGS:
            raise ValueError(f"param encoding must be one of {PARAM_ENCODINGS}, got {encoding!r}")
        if not rate_hz > 0 or burst < 1:
            raise ValueError(
                f"param rate_hz must be > 0 and burst >= 1, got {rate_hz!r}, {burst!r}"
            )
        self.store = store
        self.encoding = encoding
        self._send = send
        self._broadcast = broadcast
        self._say = say
        self.stats = stats
        self.rate_hz = rate_hz
        self.burst = burst
        self._streams: dict[tuple, tuple[Client, int]] = {}  # next index per peer (Client.key)
        self._tokens = float(burst)
        self._last_s: float | None = None
        self._handlers = {
            mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_request_list,
            mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_request_read,
            mavlink.MAVLINK_MSG_ID_PARAM_SET: self._on_set,
        }

    @property
    def message_ids(self) -> frozenset[int]:
        return frozenset(self._handlers)

    @property
    def streaming(self) -> bool:
        return bool(self._streams)

    def handle(self, msg: mavlink.MAVLink_message, client: Client, now_s: float) -> None:
        self._handlers[msg.get_msgId()](msg, client, now_s)

    def tick(self, now_s: float) -> None:
        """Send the PARAM_VALUEs of the list streams that the pacing allows."""
        if self._last_s is not None:
            self._tokens = min(self.burst, self._tokens + (now_s - self._last_s) * self.rate_hz)
        self._last_s = now_s
        while self._streams and self._tokens >= 1.0:
            for key, (client, index) in list(self._streams.items()):
                if self._tokens < 1.0:
                    break
                if index >= len(self.store):
                    del self._streams[key]
                    continue
                self._send(client, self.value_message(index))
                self._tokens -= 1.0
                if index + 1 >= len(self.store):
                    del self._streams[key]
                else:
                    self._streams[key] = (client, index + 1)

    def value_message(self, index: int) -> mavlink.MAVLink_message:
        name = self.store.name_at(index)
        kind = self.param_type(name)
        value = param_to_wire(self.store[name], kind, self.encoding)
        return mavlink.MAVLink_param_value_message(
            name.encode("ascii"), value, kind, len(self.store), index
        )

    def param_type(self, name: str) -> int:
        integer = self.store.spec(name).integer
        return mavlink.MAV_PARAM_TYPE_INT32 if integer else mavlink.MAV_PARAM_TYPE_REAL32

    # -- handlers ------------------------------------------------------------------
    def _on_request_list(self, msg, client: Client, now_s: float) -> None:
        self._streams[client.key] = (client, 0)
        self.tick(now_s)  # the first values at once

    def _on_request_read(self, msg, client: Client, now_s: float) -> None:
        index = msg.param_index
        if index < 0:
            name = _name(msg.param_id)
            if name not in self.store:
                self.stats["params_unknown"] += 1
                return
            index = self.store.index_of(name)
        elif index >= len(self.store):
            self.stats["params_unknown"] += 1
            return
        self._send(client, self.value_message(index))

    def _on_set(self, msg, client: Client, now_s: float) -> None:
        name = _name(msg.param_id)
        if name not in self.store:
            self.stats["params_rejected"] += 1
            self._say(f"Param {name!r} unknown: not set", mavlink.MAV_SEVERITY_WARNING)
            return
        try:
            self.store.set(name, param_from_wire(msg.param_value, msg.param_type, self.encoding))
        except ParamError as exc:
            self.stats["params_rejected"] += 1
            self._send(client, self.value_message(self.store.index_of(name)))
            self._say(f"Param not set: {exc}", mavlink.MAV_SEVERITY_WARNING)
            return
        except OSError as exc:  # set in memory, but the file could not be written
            self.stats["params_save_errors"] += 1
            self._say(f"Param {name} set but not saved: {exc}", mavlink.MAV_SEVERITY_WARNING)
        self.stats["params_set"] += 1
        self._broadcast(self.value_message(self.store.index_of(name)))


def _name(param_id: str | bytes) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", errors="replace")
    return param_id.split("\x00", 1)[0]
