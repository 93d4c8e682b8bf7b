"""The review half of ``quad-logs``: report, export, convert, replay, tune.

``add_commands(subparsers)`` declares them on the ``quad-logs`` parser (logs/cli.py) and
``COMMANDS`` maps each name to its handler. Exit codes as logs/cli.py's: 0 done; 1 an
output that cannot be written; 2 bad input: a bad, truncated or empty log file, a file
of a kind convert does not read, a log without an IMU, a dataset folder missing a CSV,
bad usage (an unknown topic, estimator or parameter, a bad mission file). Long steps
show a progress bar on standard error when they take more than a second (on a terminal).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from core.errors import StorageError
from logs.progress import Progress

EXIT_OK = 0


def _partial(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--partial",
        action="store_true",
        help="review a truncated file as far as it reads (default: refuse it)",
    )


def add_commands(sub) -> None:
    """Declare report, export, convert, replay and tune on ``sub`` (add_subparsers())."""
    report = sub.add_parser(
        "report",
        help="HTML report with figures, and metrics.json",
        description="Write DIR/report.html (interactive figures, opens offline), PNG figures "
        "and DIR/metrics.json. On a log that quad-logs convert imported, the page opens with "
        "the companion's estimation against the log's reference (attitude, map, position "
        "error; the numbers of quad-logs replay --json).",
    )
    report.add_argument("file", type=Path)
    report.add_argument("--out", type=Path, metavar="DIR", help="default <stem>_report/")
    report.add_argument("--mission", type=Path, metavar="FILE",
                        help="the mission flown (.waypoints, .plan, .csv)")  # fmt: skip
    report.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    _partial(report)

    export = sub.add_parser(
        "export",
        help="one topic as CSV (vector fields as columns), or the MAVLink frames as a tlog",
        description="Write one topic as CSV, or with --tlog the mavlink topic as a telemetry "
        "log that pymavlink, MAVExplorer and UAVLogViewer read. A topic with no rows is an "
        "error (exit 2), not an empty file.",
    )
    export.add_argument("file", type=Path)
    export.add_argument("--topic", metavar="KEY", help="e.g. sensors/imu (default with --tlog: "
                        "mavlink)")  # fmt: skip
    output = export.add_mutually_exclusive_group()
    output.add_argument("--csv", type=Path, metavar="OUT", help="default: standard output")
    output.add_argument("--tlog", type=Path, metavar="OUT", help="the MAVLink frames as a tlog")
    _partial(export)

    convert = sub.add_parser(
        "convert",
        help="a PX4 ULog, ArduPilot .bin, MAVLink .tlog or dataset folder to MCAP",
        description="Convert a log to MCAP with the recorder's topics; the input is "
        "recognised by its content: PX4 ULog, ArduPilot DataFlash .bin, MAVLink .tlog, a "
        "qdr trajectory folder (IMU_1.csv + GT.csv) or a EuRoC MAV folder (docs/REVIEW.md).",
    )
    convert.add_argument("source", type=Path, metavar="IN")
    convert.add_argument("out", type=Path, metavar="OUT.mcap")
    convert.add_argument(
        "--imu-rotation",
        metavar="ROLL,PITCH,YAW",
        help="dataset folders: the IMU's mounting, sensor -> body FRD, degrees (qdr default "
        "179.8,-1.4,-1.0; EuRoC default: levelled from the first second at rest)",
    )
    convert.add_argument(
        "--partial",
        action="store_true",
        help="convert a truncated file as far as it reads (default: refuse it)",
    )

    replay = sub.add_parser(
        "replay",
        help="re-run the companion's estimation on the log's sensors",
        description="On an imported log (quad-logs convert: it has reference/attitude): the "
        "companion's gyro calibration, attitude estimator and GPS/INS filter over the "
        "sensors, against the log's reference. On our own flight logs: the estimator alone "
        "on sensors/imu against the recorded estimate and truth (docs/REVIEW.md).",
    )
    replay.add_argument("file", type=Path)
    replay.add_argument("--estimator", metavar="NAME",
                        help="attitude estimator (default: the companion's default)")  # fmt: skip
    replay.add_argument("--gps-profile", metavar="NAME",
                        help="imported logs: the GPS filter's profile (default: the "
                        "companion's)")  # fmt: skip
    replay.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="estimator parameter (repeatable): --param tau_s=0.6")  # fmt: skip
    replay.add_argument("--report-defaults", action="store_true",
                        help="start from the report's defaults, not the companion's flight "
                        "settings")  # fmt: skip
    replay.add_argument("--json", action="store_true", help="print JSON instead of a table")
    _partial(replay)

    tune = sub.add_parser("tune", help="tune an estimator against the log's truth")
    tune.add_argument("file", type=Path)
    tune.add_argument("--estimator", required=True, metavar="NAME")
    tune.add_argument("--iterations", type=int, default=12, metavar="N",
                      help="golden-section steps for the Kalman filters (default 12)")  # fmt: skip
    tune.add_argument("--report-defaults", action="store_true",
                      help="start from the report's defaults, not the companion's flight "
                      "settings")  # fmt: skip
    tune.add_argument("--json", action="store_true", help="print JSON instead of a table")
    _partial(tune)


def _report(args: argparse.Namespace) -> int:
    from logs.report import write_report
    from logs.review import load_mission

    mission = load_mission(args.mission) if args.mission is not None else None
    out = args.out or args.file.with_name(f"{args.file.stem}_report")
    with Progress("report") as progress:
        try:
            result = write_report(args.file, out, mission=mission,
                                  mission_name=args.mission.name if args.mission else "",
                                  partial=args.partial, progress=progress)  # fmt: skip
        except OSError as error:
            if isinstance(error, StorageError):
                raise
            raise StorageError(Path(error.filename or out), error) from error
    if args.json:
        print(json.dumps(result.metrics, indent=2))
        return EXIT_OK
    m = result.metrics
    att = m.get("attitude_rmse_deg")
    pos = m.get("position_rmse_m") or {}
    print(f"wrote {result.html_path} and {result.metrics_path} "
          f"({len(result.figures)} figures, {result.elapsed_s:.1f} s)")  # fmt: skip
    if att:
        print(f"attitude RMSE [deg]: roll {att['roll_deg']:.3f}, pitch {att['pitch_deg']:.3f}, "
              f"yaw {att['yaw_deg']:.3f}")  # fmt: skip
    for key, label in (("kf_h_rmse_m", "GPS filter"), ("gps_h_rmse_m", "raw GPS")):
        if pos.get(key) is not None:
            print(f"{label} horizontal RMSE: {pos[key]:.3f} m")
    if m.get("replay") is not None:  # an imported log: ours against its reference
        from logs.replay_real import RealReplay, format_real

        print(format_real(RealReplay(**m["replay"])))
    if m.get("mission_time_s") is not None:
        print(f"mission time: {m['mission_time_s']:.1f} s, {len(m['legs'])} legs")
    if m["failsafes"]:
        print("failsafes: " + ", ".join(f["name"] for f in m["failsafes"]))
    return EXIT_OK


def _export(args: argparse.Namespace) -> int:
    from logs.export import export_csv
    from logs.reader import read_log

    name = args.topic or ("mavlink" if args.tlog is not None else None)
    if name is None:
        raise ValueError("export needs --topic KEY (or --tlog OUT for the MAVLink frames)")
    with Progress("export") as progress:
        progress.stage("reading")
        log = read_log(args.file, topics=[name, _short(name)], partial=args.partial,
                       progress=progress.update)  # fmt: skip
        topic = log.topic(name)
        if len(topic) == 0:
            raise ValueError(f"{args.file}: topic {topic.name!r} has no rows to export (its "
                             "messages do not decode: no JSON object with a time_us)")  # fmt: skip
        progress.stage("writing")
        if args.tlog is not None:
            from logs.tlog_export import write_tlog

            frames = write_tlog(topic, args.tlog)
            if frames == 0:
                args.tlog.unlink(missing_ok=True)
                raise ValueError(f"{args.file}: topic {topic.name!r} has no MAVLink frames")
            print(f"wrote {frames} frames of {topic.name} to {args.tlog}", file=sys.stderr)
            return EXIT_OK
        if args.csv is None:
            try:
                export_csv(topic, sys.stdout)
                sys.stdout.flush()
            except BrokenPipeError:  # e.g. | head: the reader has what it wanted
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
            return EXIT_OK
        try:
            with open(args.csv, "w", newline="") as out:
                rows = export_csv(topic, out, progress=progress.update)
        except OSError as error:
            raise StorageError(args.csv, error) from error
    print(f"wrote {rows} rows of {topic.name} to {args.csv}", file=sys.stderr)
    return EXIT_OK


def _short(key: str) -> str:
    """``quad/<vehicle>/sensors/imu`` -> ``sensors/imu`` (a topic name stays as it is)."""
    from logs.flight_log import topic_of_channel

    return topic_of_channel(key)[1]


def _rotation(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise ValueError(f"--imu-rotation {text!r} is not ROLL,PITCH,YAW in degrees")
    return values


def _convert(args: argparse.Namespace) -> int:
    from logs.importing import convert

    with Progress("convert") as progress:
        result = convert(args.source, args.out, partial=args.partial,
                         imu_rotation_deg=_rotation(args.imu_rotation),
                         progress=progress.update)  # fmt: skip
    topics = ", ".join(f"{k} {v}" for k, v in sorted(result.topics.items()))
    print(f"wrote {result.output} from {result.kind}: {'; '.join(result.notes)} ({topics})")
    return EXIT_OK


def _params(pairs: list[str]) -> dict:
    params = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"--param {pair!r} is not NAME=VALUE")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        params[name] = tuple(value) if isinstance(value, list) else value
    return params


def _replay(args: argparse.Namespace) -> int:
    from logs import replay_real
    from logs.reader import read_log
    from logs.replay import check_estimator, format_replay, replay

    params = _params(args.param)
    args.estimator = args.estimator or replay_real.DEFAULT_ESTIMATOR  # the companion's
    check_estimator(args.estimator, params)
    topics = {"sensors/imu", "estimate/attitude", "truth", "meta", *replay_real.TOPICS}
    with Progress("replay") as progress:
        progress.stage("reading")
        log = read_log(args.file, topics=topics, partial=args.partial,
                       progress=progress.update)  # fmt: skip
        if log.has("reference/attitude"):
            if params or args.report_defaults:
                raise ValueError("--param and --report-defaults apply to our own flight logs; "
                                 "an imported log replays the companion's settings")  # fmt: skip
            progress.stage(f"running the companion's estimation ({args.estimator})")
            real = replay_real.replay_real(log, args.estimator, args.gps_profile,
                                           progress=progress.update)  # fmt: skip
            print(json.dumps(real.as_dict(), indent=2) if args.json
                  else replay_real.format_real(real))  # fmt: skip
            return EXIT_OK
        progress.stage(f"running {args.estimator}")
        result = replay(log, args.estimator, params=params, progress=progress.update,
                        report_defaults=args.report_defaults)  # fmt: skip
    print(json.dumps(result.as_dict(), indent=2) if args.json else format_replay(result))
    return EXIT_OK


def _tune(args: argparse.Namespace) -> int:
    from logs.reader import read_log
    from logs.replay import check_estimator
    from logs.tune import format_tune, tune

    check_estimator(args.estimator)
    if args.iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {args.iterations}")
    with Progress("tune") as progress:
        progress.stage("reading")
        log = read_log(args.file, topics=["sensors/imu", "truth", "meta"], partial=args.partial,
                       progress=progress.update)  # fmt: skip
        result = tune(log, args.estimator, iterations=args.iterations, progress=progress,
                      report_defaults=args.report_defaults)  # fmt: skip
    print(json.dumps(result.as_dict(), indent=2) if args.json else format_tune(result))
    return EXIT_OK


COMMANDS = {
    "report": _report,
    "export": _export,
    "convert": _convert,
    "replay": _replay,
    "tune": _tune,
}
