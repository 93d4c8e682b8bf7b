"""A Zenoh client for the router tests.

`pub ENDPOINT` publishes a numbered telemetry event of vehicle "probe"
(quad/probe/event) every 50 ms; `sub ENDPOINT` prints, every 100 ms, how many it has
received and how many peers and routers its session is connected to. Both are clients
(core.bus mode "client"): they connect to ENDPOINT only and never listen.
"""

from __future__ import annotations

import sys
import time

from core import bus
from core.stopping import SignalStop

KEY = "quad/probe/**"


def main(role: str, endpoint: str) -> int:
    stop = SignalStop()
    session = bus.open_session(connect=[endpoint], mode="client")
    received = []
    if role == "sub":
        session.declare_subscriber(KEY, lambda sample: received.append(sample.payload.to_bytes()))
    print(f"{role} open", flush=True)
    publisher = bus.TelemetryPublisher(session, "probe", block=True)
    n = 0
    while not stop.is_set():
        time.sleep(0.05 if role == "pub" else 0.1)
        if role == "pub":
            event = {"severity": "info", "text": f"probe {n}", "source": "companion"}
            publisher.publish("event", event, time_us=n)
            n += 1
        else:
            info = session.info
            print(f"got {len(received)} peers {len(info.peers_zid())} "
                  f"routers {len(info.routers_zid())}", flush=True)  # fmt: skip
    publisher.close()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
