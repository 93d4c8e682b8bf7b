"""``quad-sitl``: the whole stack on one machine, as processes.

``quad-sitl run`` starts the recorder (``quad-logs record``), the simulator
(``quad-sim``) and the companion (``quad-companion``) on free loopback ports, flies a
mission with ``quad-gcs fly``, stops everything, and prints the summary computed from
the MCAP log. ``quad-sitl up`` starts the same stack and keeps it running for any ground
station until Ctrl-C or SIGTERM.

Exit codes: 0 the mission completed (run) or a clean stop (up); 1 the mission did not
complete; 2 bad usage; 3 a process of the stack did not start; 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from core.errors import MissionFileError
from core.mission.files import read_mission, write_mission
from core.mission.summary import summarize
from core.version import add_version_option
from sitl.faults import parse_faults
from sitl.missions import FLEET_CLEARANCE_M, default_mission, fleet_spacing_m
from sitl.procs import ChildError
from sitl.stack import (
    CORK_DECLINATION_DEG,
    DEFAULT_ESTIMATOR,
    ESTIMATORS,
    PROFILES,
    Stack,
    StackConfig,
)

EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE, EXIT_STARTUP, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
DEFAULT_OUT = Path("out") / "sitl"
UP_GCS_URLS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")  # as PX4: MAVProxy, MAVSDK


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _not_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number >= 0")
    return value


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default=DEFAULT_ESTIMATOR,
        help=f"the companion's attitude estimator (default {DEFAULT_ESTIMATOR})",
    )
    p.add_argument(
        "--sensor-profile",
        choices=PROFILES,
        default="modern",
        help="IMU, magnetometer, barometer and sonar of the simulator "
        "(default modern; seed: the report's; real: fitted to a real PX4 hover)",
    )
    p.add_argument(
        "--gps-profile",
        choices=PROFILES,
        default="modern",
        help="GPS receiver of the simulator, and the one the companion's filter is "
        "tuned for (default modern: 10 Hz, about 1.5 m; seed: 1 Hz, about 12 m; real: "
        "modern, 100-200 ms late, changing accuracy; the companion is tuned for modern)",
    )
    p.add_argument("--imu-hz", type=_positive, default=250.0, help="IMU rate (default 250)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--declination",
        type=float,
        default=CORK_DECLINATION_DEG,
        metavar="DEG",
        help="magnetic declination the companion is told, degrees east "
        f"(default {CORK_DECLINATION_DEG:g}: the simulator's field at Cork)",
    )
    p.add_argument(
        "--no-mag-calibration",
        dest="mag_calibration",
        action="store_false",
        help="skip the compass calibration before flight (quad-sim --mag-calibration, "
        "quad-companion --calibrate-mag; 0.5-1.5 s more start-up): the "
        "simulator's hard-iron offset then shows in the heading",
    )
    p.add_argument(
        "--wind",
        metavar="N,E[,D][:SIGMA[:TAU]]",
        help="steady wind in m/s with gusts, as quad-sim --wind",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"where logs and the report go (default {DEFAULT_OUT}/<UTC time>)",
    )
    p.add_argument(
        "--key",
        type=Path,
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing key (32 bytes, quad-gcs key new FILE): the companion signs "
        "its ground-station links and the harness's ground stations sign with it "
        "(docs/SIGNING.md)",
    )


def build_parser() -> argparse.ArgumentParser:
    text = __doc__.replace("``", "").split("\n\n")
    p = _Parser(
        prog="quad-sitl", description=text[1].replace("\n", " "), epilog=text[2].replace("\n", " ")
    )
    add_version_option(p)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser(
        "run",
        help="fly one mission and print the summary",
        description="Start the stack, fly the mission with quad-gcs fly, stop "
        "everything, print the summary.",
    )
    run.add_argument(
        "--mission",
        type=Path,
        metavar="FILE",
        help="mission file (QGC WPL, .plan, CSV); default: a 331 m survey at "
        "20 m near University College Cork, ending with return and land",
    )
    _common(run)
    run.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="repeatable: gps-loss:START:END, gps-glitch:START:END, "
        "sensor-freeze:START:END, gust:START:END, hil-drop:START:END, "
        "gcs-loss:START[:END], gcs-drop:P, gcs-garbage:RATE, companion-kill:T "
        "(times in simulated seconds; see docs/SITL.md)",
    )
    clock = run.add_mutually_exclusive_group()
    clock.add_argument(
        "--lockstep",
        action="store_true",
        help="simulator steps once per actuator message (default)",
    )
    clock.add_argument(
        "--speed", type=_positive, metavar="X", help="real time times X instead of lockstep"
    )
    run.add_argument(
        "--lockstep-per-sample",
        action="store_true",
        help="the simulator waits for the companion at every sensor sample, not only at its "
        "control steps (the same flight, more round trips; docs/SITL.md)",
    )
    run.add_argument(
        "--pin",
        action="store_true",
        help="lockstep: put each simulator and its companion on one CPU and the recorder on "
        "the others (machines with two CPUs or more; off by default: it measured slower on "
        "2 cores, docs/SITL.md)",
    )
    run.add_argument(
        "--autostart",
        type=float,
        metavar="T",
        help="the companion arms and starts the mission itself at simulated time T, so that "
        "fault windows fall at the same point of the flight in every run (quad-gcs fly is "
        "not used; the harness keeps the ground-station link)",
    )
    run.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="companion parameter, repeatable (e.g. FS_GCS_TIMEOUT=2); lockstep and "
        "--speed above 1 set DISARM_DELAY=0 unless given",
    )
    run.add_argument(
        "--max-sim-time",
        type=_positive,
        metavar="S",
        help="give up after S simulated seconds (default: 3 x the planned mission time + 130 s)",
    )
    run.add_argument(
        "--vehicles",
        type=int,
        default=1,
        metavar="N",
        help="fly N vehicles at once, each its own simulator and companion",
    )
    run.add_argument(
        "--spacing",
        type=_not_negative,
        metavar="M",
        help="with --vehicles: vehicle k takes off k x M metres east of the first and flies "
        "the mission moved as far east (default: the mission's east-west extent + "
        f"{FLEET_CLEARANCE_M:g} m, so that no two planned paths come closer than that)",
    )
    run.add_argument(
        "--profile",
        type=Path,
        metavar="DIR",
        help="run the recorder, simulators and companions under cProfile, their statistics "
        "written to DIR/NAME.prof when they stop (slower: for where the time goes, not speed)",
    )
    run.add_argument(
        "--summary-json", type=Path, metavar="FILE", help="also write the summary as JSON to FILE"
    )
    run.add_argument("--quiet", action="store_true", help="print only the summary")
    run.add_argument(
        "--no-report",
        dest="report",
        action="store_false",
        help="skip quad-logs report (HTML and figures, a few seconds); report.md is written",
    )

    up = sub.add_parser(
        "up",
        help="start the stack and keep it running for a ground station",
        description="Start the stack and keep it running until Ctrl-C or "
        "SIGTERM, printing the ground-station endpoints.",
    )
    _common(up)
    up.add_argument(
        "--speed", type=_positive, default=1.0, metavar="X", help="real time times X (default 1)"
    )
    up.add_argument(
        "--gcs",
        action="append",
        metavar="URL",
        help="companion ground-station endpoint, repeatable (default "
        f"{' and '.join(UP_GCS_URLS)}; a udpin:127.0.0.1:0 one is always added)",
    )
    up.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=8765,
        metavar="PORT",
        help="also serve vehicle 1 live to Foxglove on ws://127.0.0.1:PORT (default 8765; "
        "quad-logs live, docs/REVIEW.md)",
    )
    up.add_argument(
        "--unsigned-link",
        action="append",
        default=[],
        metavar="URL",
        help="with --key: leave this --gcs endpoint unsigned, e.g. udpout:127.0.0.1:14540 "
        "for MAVSDK, which cannot sign (repeatable)",
    )
    return p  # fmt: skip


def _params(pairs: list[str]) -> tuple[tuple[str, float], ...]:
    params = []
    for pair in pairs:
        name, sep, value = pair.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name or not math.isfinite(number):
            raise ValueError(f"--param {pair!r} is not NAME=NUMBER")
        params.append((name, number))
    return tuple(params)


def planned_max_sim_s(mission, start_s: float) -> float:
    """The default limit: start, then 3 x the planned mission time (5 m/s) + 120 s."""
    planned_s = summarize(mission, speed_m_s=5.0).total_duration_s
    return start_s + 3.0 * planned_s + 120.0


def _out_dir(args: argparse.Namespace) -> Path:
    if args.out is not None:
        return args.out.resolve()
    stamp = datetime.now(tz=UTC).strftime("%Y%m%dT%H%M%S%fZ")
    return (DEFAULT_OUT / stamp).resolve()


def _check_key(args: argparse.Namespace) -> None:
    """Refuse a bad key file before anything starts (ValueError: exit 2); say which key."""
    if args.key is None:
        return
    from core.signing import read_key_file

    key = read_key_file(args.key)
    print(f"quad-sitl: signing the ground-station links with key {key.fingerprint}", flush=True)


def _stack_config(args: argparse.Namespace, out_dir: Path, **kw) -> StackConfig:
    return StackConfig(
        out_dir=out_dir,
        estimator=args.estimator,
        sensor_profile=args.sensor_profile,
        gps_profile=args.gps_profile,
        imu_hz=args.imu_hz,
        seed=args.seed,
        wind=args.wind,
        declination_deg=args.declination,
        key_path=args.key.resolve() if args.key is not None else None,
        mag_calibration=args.mag_calibration,
        **kw,
    )


def _run(args: argparse.Namespace) -> int:
    from sitl.run import ARM_AFTER_S, RunConfig, Terminated, run_mission
    from sitl.summary import log_report, report_markdown, summary_lines, vehicle_summary

    faults = parse_faults(args.fault)
    _check_key(args)
    out_dir = _out_dir(args)
    out_dir.mkdir(parents=True, exist_ok=True)
    mission = read_mission(args.mission) if args.mission is not None else default_mission()
    mission_path = out_dir / "mission.waypoints"
    write_mission(mission, mission_path)
    if args.autostart is not None and args.autostart < 0:
        raise ValueError(f"--autostart {args.autostart!r} must be >= 0")
    start_s = args.autostart if args.autostart is not None else ARM_AFTER_S
    spacing_m = 0.0
    if args.vehicles > 1:
        spacing_m = args.spacing if args.spacing is not None else fleet_spacing_m(mission)
        print(f"quad-sitl: {args.vehicles} vehicles, homes and missions {spacing_m:g} m apart "
              "(east)", flush=True)  # fmt: skip
    config = RunConfig(
        stack=_stack_config(
            args,
            out_dir,
            speed=args.speed,
            vehicles=args.vehicles,
            faults=faults,
            companion_params=_params(args.param),
            mission_path=mission_path,
            autostart_s=args.autostart,
            spacing_m=spacing_m,
            lockstep_per_sample=args.lockstep_per_sample,
            pin=args.pin,
            profile_dir=args.profile.resolve() if args.profile is not None else None,
        ),
        mission_path=mission_path,
        max_sim_s=args.max_sim_time or planned_max_sim_s(mission, start_s),
        autostart_s=args.autostart,
        echo=not args.quiet,
    )
    print(f"quad-sitl: output in {out_dir}", flush=True)
    try:
        result = run_mission(config, out=lambda line: print(line, flush=True))
    except (KeyboardInterrupt, Terminated):
        print("quad-sitl: interrupted while starting; everything stopped", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary_md = out_dir / "report.md"
    summaries = []
    for outcome in result.outcomes:
        log_path = result.log_paths.get(outcome.vehicle_id)
        flown_path = outcome.mission_path or mission_path
        flown = mission if flown_path == mission_path else read_mission(flown_path)
        report_path, report_error = summary_md, None
        if args.report and log_path is not None:
            suffix = "" if len(result.outcomes) == 1 else f"_{outcome.vehicle_id}"
            report_path, report_error = log_report(
                log_path, flown_path, out_dir / f"report{suffix}"
            )
        summary = vehicle_summary(
            config=config,
            mission=flown,
            outcome=outcome,
            log_path=log_path,
            report_path=report_path or summary_md,
            total_wall_s=result.total_wall_s,
        )
        summary["report_error"] = report_error
        summaries.append(summary)
    processes = sorted(p.name for p in out_dir.glob("*.log"))
    summary_md.write_text(report_markdown(summaries, processes=processes), encoding="utf-8")
    document = summaries[0] if len(summaries) == 1 else {
        "completed": all(s["completed"] for s in summaries), "vehicles": summaries,
    }  # fmt: skip
    text = json.dumps(document, indent=2)
    (out_dir / "summary.json").write_text(text + "\n", encoding="utf-8")
    if args.summary_json is not None:
        args.summary_json.write_text(text + "\n", encoding="utf-8")
    for summary in summaries:
        print("\n".join(summary_lines(summary)), flush=True)
    interrupted = any(o.reason.startswith(("interrupted", "stopped by")) for o in result.outcomes)
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if all(s["completed"] for s in summaries) else EXIT_INCOMPLETE


def _up(args: argparse.Namespace) -> int:
    out_dir = _out_dir(args)
    urls = tuple(args.gcs) if args.gcs else UP_GCS_URLS
    if args.unsigned_link and args.key is None:
        raise ValueError("--unsigned-link needs --key")
    _check_key(args)
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        raise ValueError(f"--foxglove port must be in 0..65535, got {args.foxglove}")
    stack = Stack(_stack_config(args, out_dir, speed=args.speed, extra_gcs_urls=urls,
                                unsigned_urls=tuple(args.unsigned_link),
                                foxglove_port=args.foxglove))  # fmt: skip
    stopping = []

    def _stop(signum, frame):
        stopping.append(signum)

    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stack.start()
        procs = stack.vehicles[0]
        print(f"quad-sitl: stack up (simulator x{args.speed:g}, estimator {args.estimator}); "
              f"output in {out_dir}", flush=True)  # fmt: skip
        for url in urls:
            signed = args.key is not None and url not in args.unsigned_link
            print(f"quad-sitl: ground station endpoint {url} (the companion sends there"
                  f"{', signed' if signed else ''})")  # fmt: skip
        key = f"--key {args.key} " if args.key is not None else ""
        print(f"quad-sitl: ground station endpoint udpin:127.0.0.1:{procs.companion_gcs_port} "
              f"(send first: quad-gcs --connect udpout:127.0.0.1:{procs.companion_gcs_port} "
              f"{key}status)", flush=True)  # fmt: skip
        if stack.live is not None:
            url = stack.live.wait_for(r"(ws://\S+)", 5.0)[1]
            print(f"quad-sitl: Foxglove live view {url} (open it with "
                  "docs/foxglove_layout.json)", flush=True)  # fmt: skip
        print(f"quad-sitl: processes {stack.processes()}", flush=True)
        print("quad-sitl: Ctrl-C stops everything", flush=True)
        sim_lines_seen = 0
        while not stopping:
            new_lines = procs.sim.lines[sim_lines_seen:]
            sim_lines_seen += len(new_lines)
            for line in new_lines:
                if "behind real time" in line:  # --speed X the machine does not hold
                    print(f"quad-sitl: {line}", file=sys.stderr, flush=True)
            note = stack.keep_recorder(procs.watch.sim_time_s if procs.watch else 0.0)
            if note is not None:  # the recorder died: a new one, the flight goes on
                print(f"quad-sitl: {note}", file=sys.stderr, flush=True)
            for child in (procs.sim, procs.companion, stack.live):
                if child is not None and not child.running():
                    print(f"quad-sitl: {child.name} exited ({child.returncode}); stopping",
                          file=sys.stderr)  # fmt: skip
                    stopping.append(0)
            time.sleep(0.2)
    finally:
        for s in previous:
            signal.signal(s, signal.SIG_IGN)
        logs = stack.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    for path in logs.values():
        print(f"quad-sitl: log {path}")
    return EXIT_OK if stopping and stopping[0] else EXIT_INCOMPLETE


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return _run(args)
        return _up(args)
    except (ValueError, MissionFileError) as error:
        print(f"quad-sitl: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except ChildError as error:
        print(f"quad-sitl: the stack did not start: {error}", file=sys.stderr)
        return EXIT_STARTUP


if __name__ == "__main__":
    sys.exit(main())
