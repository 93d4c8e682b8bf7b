"""Which of the real profile's effects costs the companion's attitude estimate what.

In process (sitl/closed_loop.py PipelineFlight: the companion's pipeline and the simulator
stepped together): take off to 10 m and hover for ``--seconds``, with the real sensor and GPS
profiles, once as they are and once with each effect removed (docs/SITL.md, "The real
profile"); the compass offsets are set to the drawn hard iron, as the calibration before
flight would find them. Prints roll, pitch and yaw RMSE against truth per variant.

    python bench/real_effects.py [--estimator ins] [--seed 0] [--seconds 60] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from companion.attitude import DEFAULT_ESTIMATOR  # noqa: E402
from sim.sensors import IMU_PROFILES  # noqa: E402
from sim.vehicle import VehicleConfig  # noqa: E402
from sitl.closed_loop import PipelineFlight as Flight  # noqa: E402

REAL = IMU_PROFILES["real"].real
ZERO = (0.0, 0.0, 0.0)
NO_VIBRATION = replace(REAL, accel_line_mps2=(ZERO, ZERO), gyro_line_rad_s=(ZERO, ZERO),
                       accel_broadband_mps2=ZERO, gyro_broadband_rad_s=ZERO)  # fmt: skip
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
VARIANTS = ("nothing", "motor field on the compass (M1)", "vibration (V1, V2)",
            "misalignment and accelerometer bias (R1)", "gyro bias walk", "all four")  # fmt: skip


def remove(flight: Flight, variant: str) -> None:
    v, every = flight.vehicle, variant == "all four"
    if every or variant.startswith("motor field"):
        v.draw = replace(v.draw, mag_motor_gauss_per_a=(0.0, 0.0, 0.0))
    if every or variant.startswith("vibration"):
        v._vibration.real = NO_VIBRATION
    if every or variant.startswith("misalignment"):
        v.draw = replace(v.draw, misalignment=IDENTITY, accel_bias_mps2=(0.0, 0.0, 0.0))
    if every or variant.startswith("gyro bias walk"):
        v.imu = replace(v.imu, gyro_bias_walk_rad_s_sqrt_s=0.0)


def one(variant: str, *, estimator: str, seed: int, seconds: float) -> dict:
    config = VehicleConfig(seed=seed, sensor_profile="real", gps_profile="real")
    flight = Flight(sim_config=config, profile="modern", estimator=estimator)
    for axis, gauss in zip("XYZ", flight.vehicle.draw.hard_iron_gauss, strict=True):
        flight.autopilot.set_param(f"COMPASS_OFS_{axis}", gauss * 1000.0)  # mGauss
    remove(flight, variant)
    flight.run(3.0)
    flight.take_off(10.0)
    err = []
    for _ in range(round(seconds / 0.04)):
        flight.run(0.04)
        att, truth = flight.pipeline.att, flight.vehicle.truth.euler_rad
        yaw = (att.yaw_rad - truth[2] + math.pi) % (2 * math.pi) - math.pi
        err.append((att.roll_rad - truth[0], att.pitch_rad - truth[1], yaw))
    rmse = np.degrees(np.sqrt(np.mean(np.square(err), axis=0)))
    return {"removed": variant, "roll_deg": rmse[0], "pitch_deg": rmse[1], "yaw_deg": rmse[2]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--estimator",
        default=DEFAULT_ESTIMATOR,
        help=f"attitude estimator (default {DEFAULT_ESTIMATOR}, the companion's)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=60.0, help="hover seconds measured")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    print(f"{'removed':44} {'roll':>6} {'pitch':>6} {'yaw':>6}  (RMSE deg, {args.estimator})")
    rows = []
    for variant in VARIANTS:
        r = one(variant, estimator=args.estimator, seed=args.seed, seconds=args.seconds)
        rows.append(r)
        print(f"{variant:44} {r['roll_deg']:6.2f} {r['pitch_deg']:6.2f} {r['yaw_deg']:6.2f}",
              flush=True)  # fmt: skip
    if args.json:
        plain = [{k: v if k == "removed" else float(v) for k, v in r.items()} for r in rows]
        args.json.write_text(json.dumps(plain, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
