"""The whole SITL stack's speed and the default survey's figures, through ``quad-sitl run``.

Speed rows: the default survey with quad-sitl's default estimator in lockstep at each IMU rate
(all processes: recorder, simulator, companion, ground station; real UDP and Zenoh);
``speedup`` is simulated over wall seconds from the start of the flight to its end.
Estimator rows: the default survey with each estimator (at ``--table-imu-hz``), the
mission figures of the summary. JSON: a list of rows with ``kind`` ("speed" or
"estimator"), ``imu_hz``, ``speedup`` and the summary fields.

    python bench/sitl.py [--imu-hz 250 50] [--estimators ...] [--table-imu-hz 250]
                         [--gps-profile modern] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

# bench/ holds scripts named like our packages (sitl.py, companion.py): the
# repository goes first on the path so that the packages are found
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sitl import api  # noqa: E402

ESTIMATORS = ("cf1", "cf2", "ekf", "kinematic_kf", "static_kf")
TARGET_SPEEDUP_250HZ = 20.0


def one_run(*, imu_hz: float, estimator: str | None, gps_profile: str, seed: int) -> dict:
    """One default survey; ``estimator`` None: quad-sitl's default."""
    with tempfile.TemporaryDirectory(prefix="bench_sitl_") as tmp:
        try:
            summary = api.fly(
                Path(tmp), "--quiet", "--imu-hz", f"{imu_hz:g}",
                *(["--estimator", estimator] if estimator else []),
                "--gps-profile", gps_profile, "--seed", str(seed),
            )  # fmt: skip
        except api.SitlRunError as exc:
            return {"imu_hz": imu_hz, "estimator": estimator or "default", "completed": False,
                    "reason": str(exc).strip()[-300:], "speedup": None}  # fmt: skip
    summary["imu_hz"] = imu_hz
    return summary


def _f(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def table(rows: list[dict]) -> str:
    head = (
        f"{'kind':9} {'est':12} {'IMU Hz':>6} {'done':>5} {'speedup':>7} {'mission s':>9} "
        f"{'wall s':>7} {'roll':>5} {'pitch':>5} {'yaw':>5} {'kf m':>5} {'gps m':>5} "
        f"{'xt max':>6} {'xt rms':>6} {'wp err max':>10} failsafes"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        att = r.get("attitude_rmse_deg") or {}
        errors = [e for e in r.get("waypoint_errors_m") or [] if e is not None]
        lines.append(
            f"{r['kind']:9} {r.get('estimator', '-'):12} {r['imu_hz']:>6g} "
            f"{'yes' if r.get('completed') else 'NO':>5} {_f(r.get('speedup'), 1):>7} "
            f"{_f(r.get('mission_time_s'), 1):>9} {_f(r.get('wall_time_s'), 1):>7} "
            f"{_f(att.get('roll')):>5} {_f(att.get('pitch')):>5} {_f(att.get('yaw')):>5} "
            f"{_f(r.get('kf_h_rmse_m')):>5} {_f(r.get('gps_h_rmse_m')):>5} "
            f"{_f(r.get('cross_track_max_m')):>6} {_f(r.get('cross_track_rmse_m')):>6} "
            f"{_f(max(errors) if errors else None):>10} "
            f"{','.join(r.get('failsafes') or []) or '-'}"
            + ("" if r.get("completed") else f"  ({r.get('reason')})")
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--imu-hz",
        type=float,
        nargs="+",
        default=[250.0, 50.0],
        help="rates of the speed rows (default 250 50)",
    )
    ap.add_argument(
        "--estimators",
        nargs="*",
        default=list(ESTIMATORS),
        help="estimators of the table (default all five; none: no table)",
    )
    ap.add_argument(
        "--table-imu-hz",
        type=float,
        default=250.0,
        help="IMU rate of the estimator table (default 250, quad-sitl's)",
    )
    ap.add_argument("--gps-profile", default="modern", choices=("modern", "seed"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)  # fmt: skip
    rows = []
    for imu_hz in args.imu_hz:
        row = one_run(imu_hz=imu_hz, estimator="cf1", gps_profile=args.gps_profile,
                      seed=args.seed)  # fmt: skip
        rows.append({"kind": "speed", **row})
        print(f"speed: {imu_hz:g} Hz -> {_f(row.get('speedup'), 1)}x", flush=True)
    for estimator in args.estimators:
        row = one_run(imu_hz=args.table_imu_hz, estimator=estimator,
                      gps_profile=args.gps_profile, seed=args.seed)  # fmt: skip
        rows.append({"kind": "estimator", **row})
        print(f"estimator: {estimator} done", flush=True)
    print(table(rows))
    at_250 = [r["speedup"] for r in rows if r["kind"] == "speed" and r["imu_hz"] == 250.0]
    if at_250 and at_250[0] is not None:
        verdict = "meets" if at_250[0] >= TARGET_SPEEDUP_250HZ else "misses"
        print(f"250 Hz speed-up {at_250[0]:.1f}x {verdict} the {TARGET_SPEEDUP_250HZ:g}x target")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
