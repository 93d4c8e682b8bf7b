"""``quad-logs``: record the Zenoh bus to MCAP flight logs, describe and recover them;
review them (report, export, convert, replay, tune: logs/review_cli.py).

Exit codes (README): 0 done; 1 an output that cannot be written (disk full, no
permission); 2 bad input: a bad, truncated, empty or unreadable log file, a file of a
kind it does not read, bad usage. Each error is one line naming the file, no traceback.
"""

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import zenoh

from core import bus
from core.errors import LogFileError, StorageError
from core.stopping import SignalStop
from core.version import add_version_option
from logs import review_cli
from logs.info import format_info, info_dict, read_info
from logs.recorder import Recorder, RecorderConfig
from logs.recover import recover

EXIT_OK, EXIT_WRITE_FAILED, EXIT_BAD_INPUT = 0, 1, 2
DEFAULT_OUT = Path("flight_logs")


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line and exit 2 (bad input)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="quad-logs", description=__doc__.split("\n")[0], epilog=__doc__)
    add_version_option(parser)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    record = sub.add_parser("record", help="record quad/** (or one vehicle) to MCAP files")
    record.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR")
    record.add_argument("--vehicle", metavar="ID", help="record only quad/<ID>/**")
    bus.add_zenoh_arguments(
        record, prefix="--", connect_default=f"{bus.DEFAULT_ENDPOINT} unless --listen"
    )
    record.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    record.add_argument(
        "--meta",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="metadata for every file (repeatable), e.g. --meta seed=7 --meta estimator=vqf",
    )
    record.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    record.add_argument(
        "--split-after",
        type=float,
        default=30.0,
        metavar="S",
        help="a vehicle silent this long ends its flight file (default 30)",
    )
    record.add_argument(
        "--no-foxglove", action="store_true", help="do not derive Foxglove channels"
    )

    info = sub.add_parser("info", help="duration, channels (counts, rates, gaps), metadata")
    info.add_argument("file", type=Path)
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")

    rec = sub.add_parser("recover", help="rewrite a truncated log as a complete file")
    rec.add_argument("file", type=Path)
    rec.add_argument("--out", type=Path, metavar="FILE", help="default <stem>.recovered.mcap")
    router = sub.add_parser(
        "router",
        help="a Zenoh router for fleets across machines (docs/FLEETS.md)",
        description="Run a Zenoh router until Ctrl-C: clients on any machine that connect "
        "to it reach each other through it.",
    )
    router.add_argument(
        "--listen",
        nargs="+",
        default=[bus.DEFAULT_ENDPOINT],
        metavar="EP",
        help=f"endpoints to listen on (default {bus.DEFAULT_ENDPOINT}; a LAN address such "
        "as tcp/192.168.1.10:7447 serves other machines)",
    )
    router.add_argument("--connect", nargs="+", default=[], metavar="EP", help="other routers")
    live = sub.add_parser(
        "live",
        help="one vehicle's bus on a Foxglove WebSocket server (docs/REVIEW.md)",
        description="Serve quad/<ID>/** on a Foxglove WebSocket server (foxglove-sdk) with "
        "the channels and schemas of the flight files, until Ctrl-C. Open it in Foxglove "
        "with docs/foxglove_layout.json.",
    )
    live.add_argument("--port", type=int, default=8765, help="WebSocket port (default 8765)")
    live.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on (default 127.0.0.1, this machine only)",
    )
    live.add_argument("--vehicle", default="1", metavar="ID", help="vehicle id (default 1)")
    bus.add_zenoh_arguments(live, prefix="--", connect_default=bus.DEFAULT_ENDPOINT)
    review_cli.add_commands(sub)  # report, export, convert, replay, tune
    return parser


def _metadata(pairs: list[str]) -> dict[str, str]:
    result = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--meta {pair!r} is not KEY=VALUE")
        result[key] = value
    return result


def _record(args: argparse.Namespace) -> int:
    stop = SignalStop()
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be > 0, got {args.duration}")
    config = RecorderConfig(
        out_dir=args.out,
        vehicle_id=args.vehicle,
        compression=args.compression,
        split_after_silence_s=args.split_after,
        metadata=_metadata(args.meta),
        foxglove=not args.no_foxglove,
    )
    connect = args.connect
    if connect is None and args.listen is None:
        connect = [bus.DEFAULT_ENDPOINT]
    try:
        session = bus.open_session(connect=connect, listen=args.listen, mode=args.mode)
    except zenoh.ZError as error:  # a client whose router is not up
        print(f"quad-logs: cannot open the Zenoh session: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        recorder = Recorder(session=session, config=config)
        try:
            key_expr = recorder.start()
        except OSError as error:
            print(f"quad-logs: cannot create {config.out_dir}: {error.strerror}", file=sys.stderr)
            return EXIT_WRITE_FAILED
        print(f"recording {key_expr} -> {config.out_dir}", flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        try:
            while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
                recorder.poll(timeout_s=0.1)
            summary = recorder.close()
        except StorageError as error:
            print(f"quad-logs: {error.strerror}; recording stopped", file=sys.stderr)
            with contextlib.suppress(OSError):  # the same full disk: reported once above
                recorder.close()
            return EXIT_WRITE_FAILED
    finally:
        session.close()
    for flight in summary.files:
        print(f"wrote {flight.path} ({flight.message_count} messages)", flush=True)
    if summary.rejected:
        print(f"ignored {summary.rejected} samples that were not telemetry messages")
    return EXIT_OK


def _info(args: argparse.Namespace) -> int:
    info = read_info(args.file)
    print(json.dumps(info_dict(info), indent=2) if args.json else format_info(info))
    return EXIT_OK


def _live(args: argparse.Namespace) -> int:
    from logs.live import serve

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be in 0..65535, got {args.port}")
    bus.check_vehicle_id(args.vehicle)
    stop = SignalStop()
    connect = args.connect
    if connect is None and args.listen is None:
        connect = [bus.DEFAULT_ENDPOINT]
    try:
        session = bus.open_session(connect=connect, listen=args.listen, mode=args.mode)
    except zenoh.ZError as error:
        print(f"quad-logs: cannot open the Zenoh session: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        forwarded = serve(session, vehicle_id=args.vehicle, host=args.host, port=args.port,
                          stop=stop.is_set, out=lambda line: print(line, flush=True))  # fmt: skip
    except RuntimeError as error:  # the port is taken
        print(f"quad-logs: cannot start the WebSocket server: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        session.close()
    print(f"forwarded {forwarded} messages", flush=True)
    return EXIT_OK


def _router(args: argparse.Namespace) -> int:
    from logs.router import serve

    try:
        serve(listen=args.listen, connect=args.connect, out=lambda line: print(line, flush=True))
    except zenoh.ZError as error:  # a port taken, an address not ours
        print(f"quad-logs: cannot start the router: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _recover(args: argparse.Namespace) -> int:
    result = recover(args.file, args.out)
    how = "was complete" if result.source_complete else f"stopped at: {result.stopped_at}"
    print(
        f"recovered {result.message_count} messages on {result.channel_count} channels"
        f" to {result.output} (source {how})"
    )
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    commands = {"record": _record, "info": _info, "recover": _recover, "router": _router,
                "live": _live, **review_cli.COMMANDS}  # fmt: skip
    command = commands[args.command]
    try:
        return command(args)
    except LogFileError as error:  # core/errors.py: bad input
        print(f"quad-logs: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except StorageError as error:
        print(f"quad-logs: {error.strerror}", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except ValueError as error:
        print(f"quad-logs: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
