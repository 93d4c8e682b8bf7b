"""A Zenoh router for fleets across machines (``quad-logs router``, docs/FLEETS.md).

zenoh-python opens a router as it opens any session (``mode: "router"``); no ``zenohd``
binary is needed (no PyPI wheel ships one). The router listens on explicit endpoints
only (default ``tcp/127.0.0.1:7447``, ``core.bus.DEFAULT_ENDPOINT``: put a LAN address
here to serve other machines) and may connect to other routers. Multicast scouting is
off, as everywhere in the project.

What reaches what through it (measured with zenoh 1.10): a router forwards between its
clients, and between clients and peers; it does not forward between two peers (its
peer-to-peer routing assumes peers that meet at it connect to each other directly,
which peers on different machines that listen on loopback only cannot). So a process
that must be reached across machines connects in client mode
(``quad-companion --zenoh-mode client``, ``quad-logs record --mode client``,
``quad-gcs status --all --zenoh ...``); a client cannot open its session while its
router is down, and reconnects by itself when the router comes back.
"""

import json
import re
import threading
from collections.abc import Callable

import zenoh

from core.stopping import SignalStop

_ENDPOINT = re.compile(r"^[a-z0-9]+/\S+$")  # as core.bus accepts them


def _endpoints(name: str, endpoints: list[str] | None) -> list[str]:
    if isinstance(endpoints, str):
        raise ValueError(f"{name} must be a list of endpoints, got the string {endpoints!r}")
    result = list(endpoints or [])
    for endpoint in result:
        if not isinstance(endpoint, str) or not _ENDPOINT.match(endpoint):
            raise ValueError(f"{name} endpoint {endpoint!r} is not like 'tcp/127.0.0.1:7447'")
    return result


def router_config(*, listen: list[str], connect: list[str] | None = None) -> zenoh.Config:
    """The config of a router listening on ``listen`` and connecting to ``connect``."""
    listen_endpoints = _endpoints("listen", listen)
    if not listen_endpoints:
        raise ValueError("a router needs at least one listen endpoint")
    connect_endpoints = _endpoints("connect", connect)
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(listen_endpoints))
    config.insert_json5("connect/endpoints", json.dumps(connect_endpoints))
    config.insert_json5("connect/exit_on_failure", "false")  # another router may start later
    return config


def open_router(*, listen: list[str], connect: list[str] | None = None) -> zenoh.Session:
    """Open the router (ValueError for bad endpoints, zenoh.ZError if a port is taken)."""
    return zenoh.open(router_config(listen=listen, connect=connect))


def serve(
    *,
    listen: list[str],
    connect: list[str] | None = None,
    out: Callable[[str], None] = print,
    stop: threading.Event | None = None,
) -> None:
    """Run a router until SIGINT or SIGTERM (or until ``stop`` is set)."""
    stop = stop or threading.Event()
    signals = SignalStop() if threading.current_thread() is threading.main_thread() else None
    session = open_router(listen=listen, connect=connect)
    try:
        out(f"router {session.info.zid()} listening on {', '.join(listen)}"
            + (f", connecting to {', '.join(connect)}" if connect else ""))  # fmt: skip
        while not (stop.wait(0.2) or (signals is not None and signals.is_set())):
            pass
    finally:
        session.close()
    out("router stopped")
