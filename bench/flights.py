"""One flight data set of sitl/flights.py, flown and summarised.

    python bench/flights.py [--manoeuvre survey] [--duration 60] [--seed 0]
        [--sensor-profile seed] [--gps-profile seed] [--imu-hz 250] [--wind N,E]
        [--json FILE] [--npz FILE]

prints a summary table; --npz saves every array (sitl.flights.FlightData's fields).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

# bench/ holds scripts named like our packages (sitl.py, companion.py): the
# repository goes first on the path so that the packages are found
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sitl.flights import MANOEUVRES, fly, summary  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--manoeuvre", choices=MANOEUVRES, default="survey")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sensor-profile", default="seed")
    ap.add_argument("--gps-profile", default="seed")
    ap.add_argument("--imu-hz", type=float, default=250.0)
    ap.add_argument("--wind", default=None, help="N,E[,D][:SIGMA[:TAU]] m/s")
    ap.add_argument("--json", type=Path, help="write the summary as JSON")
    ap.add_argument("--npz", type=Path, help="save every array (numpy .npz)")
    args = ap.parse_args(argv)
    try:
        t0 = time.perf_counter()
        f = fly(
            sensor_profile=args.sensor_profile,
            gps_profile=args.gps_profile,
            seed=args.seed,
            manoeuvre=args.manoeuvre,
            duration_s=args.duration,
            imu_hz=args.imu_hz,
            wind=args.wind,
        )
        wall = time.perf_counter() - t0
    except ValueError as exc:
        print(f"flights: {exc}", file=sys.stderr)
        return 2
    s = summary(f) | {"wall_s": wall}
    for key, value in s.items():
        print(f"{key:<16} {value:.3f}" if isinstance(value, float) else f"{key:<16} {value}")
    if args.json:
        args.json.write_text(json.dumps(s, indent=2) + "\n")
    if args.npz:
        arrays = {k.name: getattr(f, k.name) for k in dataclasses.fields(f)}
        arrays["events"] = np.array([f"{t:.3f} {e}" for t, e in f.events])
        np.savez_compressed(args.npz, **arrays)
    return 0


if __name__ == "__main__":
    sys.exit(main())
