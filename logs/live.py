"""``quad-logs live``: the Zenoh bus of one vehicle on a Foxglove WebSocket server.

The server is the ``foxglove-sdk``'s (Foxglove WebSocket protocol, subprotocol
``foxglove.websocket.v1``), bound to 127.0.0.1 unless told otherwise. The channels and
schemas are those of the flight files (docs/TELEMETRY.md): every bus key as JSON with
its topic's JSON Schema, and the derived ``foxglove/*`` channels of ``logs.foxglove``
with the SDK's own schemas; each message's log time is its sample's time (``time_us``).

A client that reads slowly loses its oldest messages (the SDK's per-client backlog,
``BACKLOG_MESSAGES``); nothing waits for it, neither this bridge nor the vehicle. The
static ``enu`` -> ``ned`` transform and the mission are sent again every
``REPEAT_S`` (wall clock), so a client that connects late still has them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import foxglove
import zenoh
from foxglove import channels as fc

from core import bus, schemas
from logs import foxglove as derive
from logs.recorder import sample_time_ns

DEFAULT_PORT = 8765
BACKLOG_MESSAGES = 4096  # per client: about 2 s of one vehicle's telemetry
REPEAT_S = 1.0
_TYPED_CHANNELS = {
    "foxglove.LocationFix": fc.LocationFixChannel,
    "foxglove.FrameTransform": fc.FrameTransformChannel,
    "foxglove.PoseInFrame": fc.PoseInFrameChannel,
    "foxglove.Log": fc.LogChannel,
    "foxglove.GeoJSON": fc.GeoJsonChannel,
}


@dataclass
class LiveBridge:
    """Bus messages in (``handle``), Foxglove channels out; one vehicle."""

    context: foxglove.Context
    max_rate_hz: float = 50.0
    _channels: dict[str, object] = field(default_factory=dict)
    _deriver: derive.FoxgloveDeriver | None = None
    _repeat: dict[str, derive.Derived] = field(default_factory=dict)
    _last_time_ns: int = 0
    _next_repeat_s: float = 0.0
    forwarded: int = 0

    def __post_init__(self) -> None:
        self._deriver = derive.FoxgloveDeriver(min_interval_ns=int(1e9 / self.max_rate_hz))

    def _raw_channel(self, key: str, schema_id: str):
        channel = self._channels.get(key)
        if channel is None:
            topic_schema = schemas.SCHEMAS_BY_ID.get(schema_id)
            schema = None
            if topic_schema is not None:
                schema = foxglove.Schema(
                    name=schema_id, encoding="jsonschema", data=topic_schema.json_schema_bytes()
                )
            channel = foxglove.Channel(
                key, schema=schema, message_encoding="json", context=self.context
            )
            self._channels[key] = channel
        return channel

    def _typed_channel(self, derived: derive.Derived):
        channel = self._channels.get(derived.topic)
        if channel is None:
            make = _TYPED_CHANNELS[derived.schema_name]
            channel = self._channels[derived.topic] = make(derived.topic, context=self.context)
        return channel

    def handle(self, key: str, payload: bytes) -> None:
        """One bus sample: forwarded as it is, then its derived messages."""
        try:
            _, topic = bus.parse_key(key)
            message = bus.decode_message(payload)
        except ValueError:
            return
        time_ns = sample_time_ns(message, time.time_ns())
        self._last_time_ns = max(self._last_time_ns, time_ns)
        self._raw_channel(key, message["schema"]).log(payload, log_time=time_ns)
        self.forwarded += 1
        for derived in self._deriver.derive(topic, message, time_ns):
            if derived.lasting:
                self._repeat[derived.topic] = derived
            self._typed_channel(derived).log(derived.message, log_time=time_ns)

    def repeat_due(self) -> None:
        """Send the static transform and the mission again, once every REPEAT_S."""
        now_s = time.monotonic()
        if now_s < self._next_repeat_s:
            return
        self._next_repeat_s = now_s + REPEAT_S
        for derived in self._repeat.values():
            self._typed_channel(derived).log(derived.message, log_time=self._last_time_ns)


def serve(
    session: zenoh.Session,
    *,
    vehicle_id: str,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    stop: Callable[[], bool],
    out: Callable[[str], None] = print,
) -> int:
    """Bridge ``quad/<vehicle_id>/**`` to a WebSocket server until ``stop()``; returns the
    number of bus messages forwarded."""
    context = foxglove.Context()
    server = foxglove.start_server(
        name=f"quadstack vehicle {vehicle_id}",
        host=host,
        port=port,
        context=context,
        message_backlog_size=BACKLOG_MESSAGES,
    )
    bridge = LiveBridge(context)
    key_expr = bus.subscription_key(vehicle_id)
    subscriber = session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(100_000))
    out(f"live {key_expr} -> ws://{host}:{server.port} (Foxglove WebSocket)")
    try:
        while not stop():
            sample = subscriber.handler.try_recv()
            bridge.repeat_due()
            if sample is None:
                time.sleep(0.002)
                continue
            bridge.handle(str(sample.key_expr), sample.payload.to_bytes())
    finally:
        subscriber.undeclare()
        server.stop()
    return bridge.forwarded
