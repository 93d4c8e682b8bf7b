"""What the companion's ground-station server costs the flight loop, and how fast it talks.

In one process, on loopback UDP, against the tests' recording fake autopilot
(tests/gcs_server_fakes.py) and a pymavlink client:
- tick: one `GcsServer.tick` with one ground station and the default streams (the
  companion calls it at 100 Hz), microseconds, median and 99th percentile;
- command: a COMMAND_LONG answered by its COMMAND_ACK, round trip, microseconds;
- upload / download: a mission of N waypoints, wall milliseconds for the whole transfer;
- param list: every PARAM_VALUE of N parameters at the default pacing (400/s).

    python bench/gcs_server.py [--items 500] [--params 100] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from gcs_server_fakes import HOME, Clock, FakeAutopilot, GroundStation, make_server  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from companion.params import ParamStore  # noqa: E402

M = mavlink


class WallClock(Clock):
    def __call__(self) -> float:
        return time.monotonic()


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def bench_tick(n: int = 3000) -> dict:
    ap, clock = FakeAutopilot(), Clock()
    server = make_server(ap)
    gs = GroundStation(server, clock)
    gs.say_heartbeat()
    gs.pump()
    costs = []
    for _ in range(n):
        clock.advance(0.01)
        t0 = time.perf_counter()
        server.tick(clock())
        costs.append((time.perf_counter() - t0) * 1e6)
        if len(costs) % 100 == 0:  # once a second: keep the peer (and read what came)
            gs.say_heartbeat()
            gs.take_unread()
            gs.pump()
    sent = server.stats["tx_messages"]
    gs.close()
    server.close()
    return {
        "name": "tick",
        "mean_us": statistics.fmean(costs),
        "median_us": statistics.median(costs),
        "p99_us": percentile(costs, 0.99),
        "messages_per_s": sent / (n * 0.01),
    }


def bench_command(n: int = 500) -> dict:
    ap, clock = FakeAutopilot(), WallClock()
    server = make_server(ap)
    gs = GroundStation(server, clock)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        gs.command_long(400, 1)
        times.append((time.perf_counter() - t0) * 1e6)
        gs.take_unread()
    gs.close()
    server.close()
    return {
        "name": "command round trip",
        "median_us": statistics.median(times),
        "p99_us": percentile(times, 0.99),
    }


def bench_mission(n_items: int) -> list[dict]:
    from core.mission.plan import MissionLimits

    ap, clock = FakeAutopilot(limits=MissionLimits(max_items=n_items)), WallClock()
    server = make_server(ap, max_mission_items=n_items)
    gs = GroundStation(server, clock)
    lat0, lon0, _ = HOME
    t0 = time.perf_counter()
    gs.send(M.MAVLink_mission_count_message(1, 1, n_items, 0))
    while True:
        msg = gs.expect_any(("MISSION_REQUEST_INT", "MISSION_ACK"), timeout_s=5.0)
        if msg.get_type() == "MISSION_ACK":
            break
        k = msg.seq
        gs.send(
            M.MAVLink_mission_item_int_message(
                1,
                1,
                k,
                6,
                16,
                0,
                1,
                0,
                1,
                0,
                0,
                round((lat0 + 1e-5 * (k % 100)) * 1e7),
                round(lon0 * 1e7),
                10.0,
                0,
            )
        )
    upload_ms = (time.perf_counter() - t0) * 1e3
    assert msg.type == 0 and len(ap.items) == n_items, (msg.type, len(ap.items))
    t0 = time.perf_counter()
    gs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    count = gs.expect("MISSION_COUNT").count
    for k in range(count):
        gs.send(M.MAVLink_mission_request_int_message(1, 1, k, 0))
        gs.expect("MISSION_ITEM_INT", lambda m, k=k: m.seq == k)
    download_ms = (time.perf_counter() - t0) * 1e3
    gs.close()
    server.close()
    return [
        {"name": f"upload {n_items} items", "wall_ms": upload_ms},
        {"name": f"download {n_items} items", "wall_ms": download_ms},
    ]


def bench_params(n_params: int) -> dict:
    ap, clock = FakeAutopilot(), WallClock()
    store = ParamStore()
    for i in range(n_params):
        store.register(f"P_{i:03d}", default=i, min=0, max=1e6, description="bench")
    server = make_server(ap, params=store)
    gs = GroundStation(server, clock)
    t0 = time.perf_counter()
    gs.send(M.MAVLink_param_request_list_message(1, 1))
    got = 0
    while got < n_params:
        gs.expect("PARAM_VALUE", timeout_s=5.0)
        got += 1
    wall_ms = (time.perf_counter() - t0) * 1e3
    gs.close()
    server.close()
    return {"name": f"param list {n_params}", "wall_ms": wall_ms}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--items", type=int, default=500, help="mission size for the transfers")
    ap.add_argument("--params", type=int, default=100, help="parameters in the list")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    rows = [bench_tick(), bench_command(), *bench_mission(args.items), bench_params(args.params)]
    print(
        f"{'what':<24} {'mean us':>10} {'median us':>10} {'p99 us':>10} {'wall ms':>10} "
        f"{'msg/s':>8}"
    )
    for r in rows:
        cells = [
            f"{r[k]:10.1f}" if k in r else f"{'':>10}"
            for k in ("mean_us", "median_us", "p99_us", "wall_ms")
        ]
        rate = f"{r['messages_per_s']:8.0f}" if "messages_per_s" in r else ""
        print(f"{r['name']:<24} {' '.join(cells)} {rate}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
