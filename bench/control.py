"""Closed-loop figures of companion.control flying the simulated vehicle, in process.

    python bench/control.py [--json FILE]

Scenarios (sitl/control_scenarios.py; tests/flight/test_control_flight.py flies the same):
- attitude steps with truth feedback: roll and pitch 10 deg, yaw 45 deg (figure 7.3):
  2 % settling time and overshoot;
- hover with seed sensor noise and an attitude estimator of companion.attitude in the
  loop (gyro bias from 2 s at rest), altitude from the sonar, horizontal position truth:
  largest altitude error and tilt after take-off;
- a 100 m straight leg at 5 m/s, 30 deg east of north: cross-track RMSE with truth
  feedback, and with the modern sensors, the modern GPS and companion.gps_kf (attitude
  truth, position, velocity and altitude from the filter);
- a 5 m/s wind step while holding position: largest excursion, error at the end of the
  gust, overshoot after it stops;
- the cost of one FlightController.update.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

# bench/ holds scripts named like our packages (sitl.py, companion.py): the
# repository goes first on the path so that the packages are found
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from companion.control import FlightController, Mission, Waypoint  # noqa: E402
from sitl.closed_loop import Attitude  # noqa: E402
from sitl.control_scenarios import attitude_step, hover_with_estimator, straight_leg, wind_step  # noqa: E402


def update_cost_us(n: int = 2000) -> dict:
    """Wall time of FlightController.update on a mission, median and 99th percentile."""
    fc = FlightController()
    mission = Mission(waypoints=(Waypoint(north_m=100.0, east_m=50.0, alt_m=10.0),))
    att = Attitude(0.01, -0.02, 0.3, (0.01, 0.0, -0.01))
    times = []
    for k in range(n):
        pos = (0.05 * k, 0.02 * k, -10.0)
        t0 = time.perf_counter()
        fc.update(att, pos, (2.5, 1.0, 0.0), mission)
        times.append(time.perf_counter() - t0)
    us = np.array(times) * 1e6
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, help="write the results as JSON")
    ap.add_argument("--estimators", nargs="*", default=["ekf", "cf2", "static_kf"])
    args = ap.parse_args(argv)
    out: dict[str, float | bool] = {}
    for name, axis, deg in (("roll", 0, 10.0), ("pitch", 1, 10.0), ("yaw", 2, 45.0)):
        r = attitude_step(axis, deg)
        out[f"{name}_settle_s"] = r["settle_s"]
        out[f"{name}_overshoot_pct"] = r["overshoot_pct"]
    for name in args.estimators:
        try:
            r = hover_with_estimator(name)
        except ImportError as exc:
            print(f"hover with {name}: skipped ({exc})", file=sys.stderr)
            continue
        out[f"hover_{name}_alt_err_m"] = r["alt_err_max_m"]
        out[f"hover_{name}_tilt_max_deg"] = r["tilt_max_deg"]
    if args.estimators and f"hover_{args.estimators[0]}_alt_err_m" in out:
        out["hover_alt_err_m"] = out[f"hover_{args.estimators[0]}_alt_err_m"]
    r = straight_leg(feedback="truth")
    out["leg_xtrack_rmse_truth_m"] = r["xtrack_rmse_m"]
    out["leg_xtrack_max_truth_m"] = r["xtrack_max_m"]
    try:
        r = straight_leg(feedback="gps_kf")
        out["leg_xtrack_rmse_est_m"] = r["xtrack_rmse_m"]
        out["leg_xtrack_max_est_m"] = r["xtrack_max_m"]
    except ImportError as exc:
        print(f"leg with the GPS filter: skipped ({exc})", file=sys.stderr)
    r = wind_step()
    out |= {f"wind_{k}": v for k, v in r.items()}
    out |= {f"update_{k}": v for k, v in update_cost_us().items()}
    width = max(len(k) for k in out)
    for k, v in out.items():
        print(f"{k:<{width}}  {v:.3f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
