"""The whole SITL stack's speed and the default survey's figures, through ``quad-sitl run``.

Speed rows: the default survey with quad-sitl's default estimator in lockstep at each IMU rate
(all processes: recorder, simulator, companion, ground station; real UDP and Zenoh);
``speedup`` is simulated over wall seconds from the start of the flight to its end.
Estimator rows: the default survey with each estimator (at ``--table-imu-hz``), the
mission figures of the summary. Real rows: the same with the simulator's ``real`` sensor
and GPS profiles (docs/SITL.md, "The real profile") for each of ``--real-estimators``
(default the companion's estimator only: one more survey). JSON: a list of rows with
``kind`` ("speed", "estimator" or "real"), ``imu_hz``, ``speedup`` and the summary fields.

With ``--profile``: where a lockstep step's wall time and CPU go, per process. From the
first speed row (unprofiled): each process's CPU (user and system, from /proc) and its
context switches over the flight, per simulated step: ``wakeups`` are voluntary switches
(it slept on a socket and was woken), ``preempted`` involuntary ones. Then one more
flight at the same rate under cProfile (``quad-sitl run --profile``; slower, so only its
shares count): the functions with the most own time in the simulator, the companion and
the recorder.

    python bench/sitl.py [--imu-hz 250 50] [--estimators ...] [--table-imu-hz 250]
                         [--gps-profile modern] [--profile] [--real-estimators ...]
                         [--json FILE]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import pstats
import sys
import tempfile
from pathlib import Path

# bench/ holds scripts named like our packages (sitl.py, companion.py): the
# repository goes first on the path so that the packages are found
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from companion.attitude.settings import DEFAULT_ESTIMATOR  # noqa: E402
from sitl import api  # noqa: E402
from sitl.stack import ESTIMATORS  # noqa: E402

TARGET_SPEEDUP_250HZ = 20.0
PROFILED = ("sim", "companion", "recorder")
TOP_FUNCTIONS = 12


def one_run(
    *,
    imu_hz: float,
    estimator: str | None,
    gps_profile: str,
    seed: int,
    extra: tuple[str, ...] = (),
    profile_dir: Path | None = None,
) -> dict:
    """One default survey; ``estimator`` None: quad-sitl's default; ``extra``: more
    quad-sitl arguments; ``profile_dir``: under cProfile, the statistics left there."""
    with tempfile.TemporaryDirectory(prefix="bench_sitl_") as tmp:
        try:
            summary = api.fly(
                Path(tmp), "--quiet", "--imu-hz", f"{imu_hz:g}",
                *(["--estimator", estimator] if estimator else []),
                "--gps-profile", gps_profile, "--seed", str(seed), *extra,
                *(["--profile", str(profile_dir)] if profile_dir is not None else []),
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
            f"{r.get('variant', r['kind'])[:9]:9} {r.get('estimator', '-'):12} {r['imu_hz']:>6g} "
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


def usage_table(row: dict) -> str:
    """Per process, per simulated step: CPU (user, system), wake-ups, preemptions."""
    steps = (row.get("sim_time_s") or 0.0) * row["imu_hz"]
    usage = row.get("process_usage") or {}
    if steps <= 0 or not usage:
        return "no process usage in the summary"
    wall_us = row["wall_time_s"] / steps * 1e6
    lines = [
        f"per simulated step ({steps:.0f} steps, wall {wall_us:.0f} us/step, "
        f"load average {os.getloadavg()[0]:.2f}):",
        f"{'process':10} {'CPU us':>7} {'user':>6} {'sys':>6} {'of wall':>7} "
        f"{'wakeups':>7} {'preempted':>9}",
    ]
    for role, u in sorted(usage.items(), key=lambda kv: -(kv[1]["user_s"] + kv[1]["sys_s"])):
        cpu_us = (u["user_s"] + u["sys_s"]) / steps * 1e6
        lines.append(
            f"{role:10} {cpu_us:7.0f} {u['user_s'] / steps * 1e6:6.0f} "
            f"{u['sys_s'] / steps * 1e6:6.0f} {cpu_us / wall_us:6.0%} "
            f"{u['wakeups'] / steps:7.2f} {u['preempted'] / steps:9.2f}"
        )
    return "\n".join(lines)


def top_functions(path: Path, steps: float, n: int = TOP_FUNCTIONS) -> tuple[str, list[dict]]:
    """The functions with the most own time in one cProfile file: text and rows."""
    stats = pstats.Stats(str(path), stream=io.StringIO())
    total_s = stats.total_tt
    rows = []
    for (file, line, name), (_, calls, own_s, cum_s, _) in stats.stats.items():
        where = f"{Path(file).name}:{line}({name})" if line else name
        rows.append({"function": where, "calls": calls, "own_s": own_s, "cum_s": cum_s})
    rows.sort(key=lambda r: -r["own_s"])
    lines = [f"{path.stem}: {total_s:.1f} s profiled, {total_s / steps * 1e6:.0f} us/step",
             f"  {'own %':>6} {'own us/step':>11} {'calls/step':>10}  function"]  # fmt: skip
    for r in rows[:n]:
        lines.append(f"  {r['own_s'] / total_s:6.1%} {r['own_s'] / steps * 1e6:11.1f} "
                     f"{r['calls'] / steps:10.2f}  {r['function']}")  # fmt: skip
    return "\n".join(lines), rows[:n]


def profile_run(args: argparse.Namespace, imu_hz: float) -> dict:
    """One more speed flight under cProfile: the top functions of each process."""
    with tempfile.TemporaryDirectory(prefix="bench_sitl_prof_") as tmp:
        prof_dir = Path(tmp) / "prof"
        row = one_run(imu_hz=imu_hz, estimator=DEFAULT_ESTIMATOR, gps_profile=args.gps_profile,
                      seed=args.seed, extra=tuple(args.sitl_arg), profile_dir=prof_dir)  # fmt: skip
        steps = max((row.get("sim_time_s") or 0.0) * imu_hz, 1.0)
        found = {}
        for name in PROFILED:
            path = prof_dir / f"{name}.prof"
            if path.exists():
                text, rows = top_functions(path, steps)
                print(text, flush=True)
                found[name] = rows
            else:
                print(f"{name}: no profile written", flush=True)
    return {"kind": "profile", "imu_hz": imu_hz, "speedup": row.get("speedup"),
            "completed": row.get("completed"), "top_functions": found}  # fmt: skip


def _variant(text: str, extra: tuple[str, ...]) -> tuple[str, tuple[str, ...]]:
    name, sep, rest = text.partition("=")
    if not sep or not name:
        raise SystemExit(f"bench/sitl.py: --compare {text!r}: expected NAME=ARG[,ARG...]")
    return name, extra + tuple(a for a in rest.split(",") if a)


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
    ap.add_argument(
        "--real-estimators",
        nargs="*",
        default=[DEFAULT_ESTIMATOR],
        help=f"estimators flown with the real sensor and GPS profiles (default "
        f"{DEFAULT_ESTIMATOR}, the companion's; none: none)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1, help="speed runs per rate (median kept)")
    ap.add_argument(
        "--profile", action="store_true", help="where a step's time goes, per process (see above)"
    )
    ap.add_argument(
        "--sitl-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="one more argument for every quad-sitl run, repeatable "
        "(e.g. --sitl-arg=--lockstep-per-sample)",
    )
    ap.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="NAME=ARG[,ARG...]",
        help="a variant of the speed rows with these quad-sitl arguments, its runs alternated "
        "with the default's (e.g. per-sample=--lockstep-per-sample or pin=--pin); repeatable",
    )
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)  # fmt: skip
    rows = []
    extra = tuple(args.sitl_arg)
    variants = [("default", extra)] + [_variant(text, extra) for text in args.compare]
    print(f"load average {os.getloadavg()[0]:.2f} at start", flush=True)
    for imu_hz in args.imu_hz:
        runs: dict[str, list[dict]] = {name: [] for name, _ in variants}
        for _ in range(args.repeats):  # alternated: a change of load hits every variant
            for name, variant_args in variants:
                runs[name].append(one_run(imu_hz=imu_hz, estimator=DEFAULT_ESTIMATOR,
                                          gps_profile=args.gps_profile, seed=args.seed,
                                          extra=variant_args))  # fmt: skip
        for name, _ in variants:
            done = sorted((r for r in runs[name] if r.get("speedup") is not None),
                          key=lambda r: r["speedup"])  # fmt: skip
            row = done[len(done) // 2] if done else runs[name][0]
            row["speedup_runs"] = [r.get("speedup") for r in runs[name]]
            row["variant"] = name
            row["load_avg_1min"] = os.getloadavg()[0]
            rows.append({"kind": "speed", **row})
            print(f"speed: {imu_hz:g} Hz {name} -> {_f(row.get('speedup'), 1)}x (runs "
                  f"{' '.join(_f(r.get('speedup'), 1) for r in runs[name])}; load "
                  f"{row['load_avg_1min']:.2f})", flush=True)  # fmt: skip
            if args.profile and imu_hz == args.imu_hz[0]:
                print(usage_table(row), flush=True)
    if args.profile:
        rows.append(profile_run(args, args.imu_hz[0]))
    for estimator in args.estimators:
        row = one_run(imu_hz=args.table_imu_hz, estimator=estimator,
                      gps_profile=args.gps_profile, seed=args.seed, extra=extra)  # fmt: skip
        rows.append({"kind": "estimator", **row})
        print(f"estimator: {estimator} done", flush=True)
    for estimator in args.real_estimators:
        row = one_run(imu_hz=args.table_imu_hz, estimator=estimator, gps_profile="real",
                      seed=args.seed, extra=(*extra, "--sensor-profile", "real"))  # fmt: skip
        rows.append({"kind": "real", **row})
        print(f"real: {estimator} done", flush=True)
    print(table([r for r in rows if r["kind"] != "profile"]))
    at_250 = [r["speedup"] for r in rows if r["kind"] == "speed" and r["imu_hz"] == 250.0
              and r["variant"] == "default"]  # fmt: skip
    if at_250 and at_250[0] is not None:
        verdict = "meets" if at_250[0] >= TARGET_SPEEDUP_250HZ else "misses"
        print(f"250 Hz speed-up {at_250[0]:.1f}x {verdict} the {TARGET_SPEEDUP_250HZ:g}x target")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
