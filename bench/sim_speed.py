"""Simulated seconds per wall second of the simulator alone, in lockstep over UDP.

Each rate is run with the simulator's Zenoh telemetry on (as in SITL) and off, and in
each lockstep: `batched` (the client announces a 20 ms answer period, the companion's
control period, and answers only those steps, as the companion does) and `per-sample`
(every step answered and waited for). The JSON is a list of rows with at least
`imu_hz`, `zenoh`, `lockstep` and `speedup`.

Starts `quad-sim` as a process and answers from a minimal HIL client (the hover pulse),
so the figure includes MAVLink encoding and loopback UDP both ways.

    python bench/sim_speed.py [--seconds 20] [--imu-hz 250 50]
                              [--lockstep batched per-sample] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sim.hil_client import HilClient  # noqa: E402

HOVER = (1.7 - 0.9) / 1.1
CONTROL_PERIOD_US = 20_000  # the companion's (companion/pipeline.py control_period_s)
LOCKSTEPS = ("batched", "per-sample")


def one_run(imu_hz: float, sim_seconds: float, zenoh: bool = True, lockstep: str = "batched"
            ) -> float:  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim.cli", "--link", "udpin:127.0.0.1:0",
         "--imu-hz", str(imu_hz), *([] if zenoh else ["--no-zenoh"])],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=REPO,
    )  # fmt: skip
    try:
        line = proc.stdout.readline()
        port = int(re.search(r"udpin:127\.0\.0\.1:(\d+)", line).group(1))
        period = CONTROL_PERIOD_US if lockstep == "batched" else None
        client = HilClient(("127.0.0.1", port), answer_period_us=period)
        client.hello()
        steps = round(sim_seconds * imu_hz)
        client.lockstep(10, [HOVER] * 4)  # warm up
        t0 = time.perf_counter()
        client.lockstep(steps, [HOVER] * 4)
        wall = time.perf_counter() - t0
        client.close()
        return sim_seconds / wall
    finally:
        proc.terminate()
        proc.wait(10)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3, help="runs per rate; the median is kept")
    ap.add_argument("--imu-hz", type=float, nargs="+", default=[250.0, 50.0])
    ap.add_argument("--lockstep", nargs="+", choices=LOCKSTEPS, default=list(LOCKSTEPS))
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    rows = []
    print(f"load average {os.getloadavg()[0]:.2f} at start")
    print(f"{'imu_hz':>7} {'zenoh':>6} {'lockstep':>10} {'speedup (median)':>17} {'runs':>24}")
    for hz in args.imu_hz:
        for zenoh in (True, False):
            runs: dict[str, list[float]] = {lockstep: [] for lockstep in args.lockstep}
            for _ in range(args.repeats):  # alternated: a change of load hits both
                for lockstep in args.lockstep:
                    runs[lockstep].append(one_run(hz, args.seconds, zenoh, lockstep))
            for lockstep in args.lockstep:
                row = {"imu_hz": hz, "zenoh": zenoh, "lockstep": lockstep,
                       "speedup": statistics.median(runs[lockstep]), "runs": runs[lockstep],
                       "sim_seconds": args.seconds,
                       "load_avg_1min": os.getloadavg()[0]}  # fmt: skip
                rows.append(row)
                each = " ".join(f"{r:.1f}" for r in runs[lockstep])
                print(f"{hz:7g} {str(zenoh):>6} {lockstep:>10} {row['speedup']:16.1f}x "
                      f"{each:>24}", flush=True)  # fmt: skip
    print(f"load average {os.getloadavg()[0]:.2f} at end")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
