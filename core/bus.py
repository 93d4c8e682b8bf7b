"""The Zenoh bus: session setup, key layout and telemetry encoding, in one place.

Imported by the simulator, the companion and the recorder, so it imports nothing from
``companion``, ``gcs`` or ``sim``.

Keys are ``quad/<vehicle_id>/<topic>`` with the topics of ``core.schemas``. A message is
a JSON object ``{"schema": "quad.sensors.imu/1", "time_us": ..., <fields>}``.

Sessions are peers on explicit endpoints only: no multicast scouting, and nothing is
opened on a non-loopback address unless an endpoint says so.
"""

import argparse
import base64
import json
import math
import re
import time
from collections.abc import Iterable, Mapping
from typing import Any

import zenoh

from core import schemas

KEY_PREFIX = "quad"
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # the conventional hub on this machine
LOOPBACK_ANY_PORT = "tcp/127.0.0.1:0"  # a loopback listener on a port the OS picks
SESSION_MODES = ("peer", "client")

_VEHICLE_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_ENDPOINT = re.compile(r"^[a-z0-9]+/\S+$")
_TX_QUEUE_BATCHES = 16  # Zenoh's maximum
_CONNECT_RETRY_MAX_MS = 1000  # a hub started later is found within about a second


def _endpoints(name: str, endpoints: Iterable[str] | None) -> list[str]:
    if isinstance(endpoints, str):
        raise ValueError(f"{name} must be a list of endpoints, got the string {endpoints!r}")
    result = list(endpoints or [])
    for endpoint in result:
        if not isinstance(endpoint, str) or not _ENDPOINT.match(endpoint):
            raise ValueError(f"{name} endpoint {endpoint!r} is not like 'tcp/127.0.0.1:7447'")
    return result


def session_config(
    *, connect: list[str] | None = None, listen: list[str] | None = None, mode: str = "peer"
) -> zenoh.Config:
    """The zenoh.Config that ``open_session`` opens (see there)."""
    if mode not in SESSION_MODES:
        raise ValueError(f"mode {mode!r} is not one of {SESSION_MODES}")
    connect_endpoints = _endpoints("connect", connect)
    listen_endpoints = _endpoints("listen", listen)
    if mode == "client":
        if listen_endpoints:
            raise ValueError(f"a client session cannot listen, got listen={listen_endpoints}")
        if not connect_endpoints:
            raise ValueError("a client session needs at least one connect endpoint")
    elif listen is None and connect_endpoints:
        # A peer that connects somewhere also listens on loopback, so that the peers it
        # meets there (gossip) can connect to it directly: zenoh peers do not forward.
        listen_endpoints = [LOOPBACK_ANY_PORT]
    gossip = mode == "peer" and bool(connect_endpoints or listen_endpoints)

    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", json.dumps(gossip))
    config.insert_json5("listen/endpoints", json.dumps(listen_endpoints))
    config.insert_json5("connect/endpoints", json.dumps(connect_endpoints))
    # Room for 16 batches (up to 1 MiB) of ordinary data per link instead of 2, so that
    # a few milliseconds without CPU for Zenoh's threads do not drop samples (DROP).
    config.insert_json5("transport/link/tx/queue/size/data", str(_TX_QUEUE_BATCHES))
    # Open even if a connect endpoint is not up yet, and keep trying in the background.
    config.insert_json5("connect/exit_on_failure", "false")
    config.insert_json5(
        "connect/retry",
        json.dumps(
            {
                "period_init_ms": _CONNECT_RETRY_MAX_MS // 2,
                "period_max_ms": _CONNECT_RETRY_MAX_MS,
                "period_increase_factor": 2,
            }
        ),
    )
    return config


def open_session(
    *, connect: list[str] | None = None, listen: list[str] | None = None, mode: str = "peer"
) -> zenoh.Session:
    """Open a Zenoh session on explicit endpoints only.

    connect: endpoints to connect to, e.g. ``["tcp/127.0.0.1:7447"]``; a missing peer is
        retried in the background (about every second), opening does not wait for it.
    listen: endpoints to listen on. None means: none, or one loopback listener on a free
        port (``tcp/127.0.0.1:0``) when ``connect`` is given, so that peers met through the
        connect endpoint can reach this one. Zenoh's own default (all interfaces) is never
        used; a non-loopback listener must be asked for explicitly.
    mode: ``"peer"`` (default) or ``"client"`` (connects to a router, never listens).

    Multicast scouting is off. Gossip scouting is on only when the session has endpoints,
    so that peers meeting at one endpoint connect to each other; it advertises only the
    endpoints listened on (loopback unless asked otherwise). With no endpoints at all the
    session is alone: publications reach subscribers of the same session only.
    """
    return zenoh.open(session_config(connect=connect, listen=listen, mode=mode))


def add_zenoh_arguments(
    parser: argparse.ArgumentParser,
    *,
    prefix: str = "--zenoh-",
    publishes: str | None = None,
    connect_default: str = "",
) -> None:
    """The Zenoh options of a command, the same in every tool.

    ``PREFIXconnect EP`` and ``PREFIXlisten EP`` (repeatable, or several endpoints after
    one flag; None when not given, which ``open_session`` reads as its defaults) and
    ``PREFIXmode peer|client``: ``--zenoh-connect``, ``--zenoh-listen``, ``--zenoh-mode``
    by default, ``--connect``, ``--listen``, ``--mode`` with ``prefix="--"`` (``quad-logs
    record``, whose every option is about Zenoh). For a process that publishes one
    vehicle's telemetry, ``publishes`` says what, for the help, and adds ``--vehicle-id
    ID`` (default 1) and ``--no-zenoh``. ``connect_default`` says in the help what no
    connect endpoint means.
    """
    group = parser.add_argument_group("Zenoh telemetry (docs/TELEMETRY.md, docs/FLEETS.md)")
    if publishes is not None:
        group.add_argument(
            "--vehicle-id", default="1", help="vehicle id in Zenoh keys quad/<id>/... (default 1)"
        )
    group.add_argument(
        f"{prefix}connect",
        action="extend",
        nargs="+",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)"
        + (f"; default {connect_default}" if connect_default else ""),
    )
    group.add_argument(
        f"{prefix}listen",
        action="extend",
        nargs="+",
        default=None,
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on (repeatable; default none, or a loopback port of "
        "the OS's choice when connecting as a peer)",
    )
    group.add_argument(
        f"{prefix}mode",
        choices=SESSION_MODES,
        default="peer",
        help="Zenoh session mode: peer (default) or client, to reach processes on other "
        "machines through a router (quad-logs router; docs/FLEETS.md)",
    )
    if publishes is not None:
        group.add_argument(
            "--no-zenoh", action="store_true", help=f"publish no {publishes} on Zenoh"
        )


def check_vehicle_id(vehicle_id: str) -> str:
    """``vehicle_id`` if it can be a key chunk (letters, digits, ``_``, ``-``), else ValueError."""
    if not isinstance(vehicle_id, str) or not _VEHICLE_ID.match(vehicle_id):
        raise ValueError(f"vehicle id {vehicle_id!r} must be 1-64 of [A-Za-z0-9_-]")
    return vehicle_id


def telemetry_key(vehicle_id: str, topic: str) -> str:
    """``quad/<vehicle_id>/<topic>`` for a known topic."""
    schemas.schema_for(topic)
    return f"{KEY_PREFIX}/{check_vehicle_id(vehicle_id)}/{topic}"


def subscription_key(vehicle_id: str | None = None) -> str:
    """``quad/**`` (every vehicle) or ``quad/<vehicle_id>/**``."""
    if vehicle_id is None:
        return f"{KEY_PREFIX}/**"
    return f"{KEY_PREFIX}/{check_vehicle_id(vehicle_id)}/**"


def parse_key(key: str) -> tuple[str, str]:
    """``(vehicle_id, topic)`` of a telemetry key; ValueError if it is not one."""
    parts = key.split("/", 2)
    if len(parts) != 3 or parts[0] != KEY_PREFIX or not parts[2]:
        raise ValueError(f"key {key!r} is not quad/<vehicle_id>/<topic>")
    return check_vehicle_id(parts[1]), parts[2]


def _to_json(value: Any) -> Any:
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    raise TypeError(f"cannot encode {type(value).__name__} {value!r} as JSON")


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "tolist"):
        return _finite(value.tolist())
    return value


def encode_message(schema_id: str, time_us: int, payload: Mapping[str, Any]) -> bytes:
    """The JSON bytes of one message: schema id, publisher time, then the payload fields.

    NaN and infinities become null. ValueError if ``payload`` sets ``schema``/``time_us``.
    """
    if isinstance(time_us, bool) or not isinstance(time_us, int) or time_us < 0:
        raise ValueError(f"time_us must be a non-negative int, got {time_us!r}")
    if "schema" in payload or "time_us" in payload:
        raise ValueError(f"payload must not set 'schema' or 'time_us': {sorted(payload)}")
    return json_bytes({"schema": schema_id, "time_us": time_us, **payload})


def json_bytes(value: Any) -> bytes:
    """Compact JSON bytes of ``value`` (numpy values as lists; NaN and infinity as null)."""
    try:
        text = json.dumps(value, separators=(",", ":"), allow_nan=False, default=_to_json)
    except ValueError:  # a NaN or infinity somewhere: the slow path
        text = json.dumps(_finite(value), separators=(",", ":"), allow_nan=False)
    return text.encode()


def decode_message(data: bytes) -> dict[str, Any]:
    """The message object of ``data``; ValueError unless it is a JSON object with a schema."""
    try:
        message = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"not a JSON message ({error}): {bytes(data[:40])!r}") from None
    if not isinstance(message, dict) or not isinstance(message.get("schema"), str):
        raise ValueError(f"not a telemetry message (no 'schema'): {bytes(data[:40])!r}")
    return message


def mavlink_frame_payload(
    *, frame: bytes, direction: str, link: str, msg_name: str, fields: dict | None = None
) -> dict:
    """The ``mavlink`` topic's payload for one raw frame, with its decoded fields if given
    (``core.mavlink.mavlink_fields``)."""
    if direction not in ("rx", "tx"):
        raise ValueError(f"direction must be 'rx' or 'tx', got {direction!r}")
    payload = {
        "direction": direction,
        "link": link,
        "data_b64": base64.b64encode(bytes(frame)).decode("ascii"),
        "msg_name": msg_name,
    }
    if fields is not None:
        payload["fields"] = fields
    return payload


class TelemetryPublisher:
    """Publishes one vehicle's telemetry: ``pub.publish("sensors/imu", {...}, time_us=t)``.

    Zenoh publishers are declared on first use of a topic and cached. Congestion control
    is DROP: when the link's queue stays full for a millisecond, samples are lost rather
    than the caller blocked. ``block=True`` (benchmarks, bulk replay) waits instead.

    ``hold_s`` > 0 holds messages (in order) until the oldest is that old on the wall
    clock, or ``HOLD_MAX`` are held, then puts them together; ``flush()`` puts them now,
    ``flush_due()`` if the time has come, ``close()`` always. A put on its own wakes
    Zenoh's threads and the subscriber's for one sample; in bursts the cost per message
    roughly halves on both sides (``bench/recorder.py --rate 1500 --topics sensors/imu
    --hold 0.02`` against ``--hold 0``: publisher 67-72 against 111-125 us, recorder
    72-75 against 153-168 us per message, none lost). The flight loops hold 20 ms.
    """

    HOLD_MAX = 64

    def __init__(
        self, session: zenoh.Session, vehicle_id: str, *, block: bool = False, hold_s: float = 0.0
    ) -> None:
        if not (math.isfinite(hold_s) and 0.0 <= hold_s <= 1.0):
            raise ValueError(f"hold_s must be within 0..1 s, got {hold_s}")
        self._session = session
        self.vehicle_id = check_vehicle_id(vehicle_id)
        self._congestion_control = (
            zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        )
        self._publishers: dict[str, tuple[zenoh.Publisher, str]] = {}
        self.hold_s = hold_s
        self._held: list[tuple[zenoh.Publisher, bytes]] = []
        self._held_since_s = 0.0

    def _publisher(self, topic: str) -> tuple[zenoh.Publisher, str]:
        schema = schemas.schema_for(topic)
        publisher = self._session.declare_publisher(
            telemetry_key(self.vehicle_id, topic),
            encoding=zenoh.Encoding.APPLICATION_JSON,
            congestion_control=self._congestion_control,
        )
        self._publishers[topic] = (publisher, schema.schema_id)
        return self._publishers[topic]

    def publish(self, topic: str, payload: Mapping[str, Any], *, time_us: int) -> None:
        """Encode ``payload`` with the topic's schema id and ``time_us``, and put it."""
        publisher, schema_id = self._publishers.get(topic) or self._publisher(topic)
        data = encode_message(schema_id, time_us, payload)
        if self.hold_s <= 0.0:
            publisher.put(data)
            return
        if not self._held:
            self._held_since_s = time.monotonic()
        self._held.append((publisher, data))
        if len(self._held) >= self.HOLD_MAX:
            self.flush()
        else:
            self.flush_due()

    def flush_due(self) -> None:
        """Put the held messages if the oldest has waited ``hold_s``."""
        if self._held and time.monotonic() - self._held_since_s >= self.hold_s:
            self.flush()

    def flush(self) -> None:
        """Put every held message now, oldest first."""
        held, self._held = self._held, []
        for publisher, data in held:
            publisher.put(data)

    def has_subscribers(self, topic: str) -> bool:
        """Whether a subscriber anywhere on the bus currently matches ``topic``'s key."""
        publisher, _ = self._publishers.get(topic) or self._publisher(topic)
        status = publisher.matching_status
        return bool(getattr(status, "matching", status))

    def close(self) -> None:
        """Put what is held, then undeclare the publishers (the session stays open)."""
        self.flush()
        for publisher, _ in self._publishers.values():
            publisher.undeclare()
        self._publishers.clear()

    def __enter__(self) -> "TelemetryPublisher":
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
