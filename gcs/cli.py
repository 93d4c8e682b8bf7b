"""`quad-gcs`: the ground-station command line.

Exit codes: 0 success, 1 the vehicle refused, 2 bad input (a bad mission file, bad
usage), 3 no vehicle or a timeout.
"""

from __future__ import annotations

import argparse
import math
import sys

from gcs.errors import LinkTimeout, MissionFileError, VehicleRefused
from gcs.mission_model import Home
from gcs.mission_summary import summarize
from gcs.missions import FORMATS, MissionLimits, detect_format, read_mission
from gcs.show import summary_json, summary_text

EXIT_OK = 0
EXIT_REFUSED = 1
EXIT_BAD_INPUT = 2
EXIT_NO_VEHICLE = 3

DEFAULT_CONNECT = "udpin:0.0.0.0:14550"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def _home(text: str) -> Home:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON,ALT")
    try:
        lat_deg, lon_deg, alt_m = (float(p) for p in parts)
        return Home(lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)
    except (ValueError, MissionFileError) as error:
        raise argparse.ArgumentTypeError(f"{text!r}: {error}") from None


def _mission_file_parent() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("file", metavar="FILE", help="mission file (.waypoints/.txt, .plan, .csv)")
    parent.add_argument("--format", choices=FORMATS, help="force the file format")
    parent.add_argument(
        "--ceiling",
        type=_positive_float,
        default=120.0,
        metavar="M",
        help="highest altitude above home allowed (default 120 m)",
    )
    parent.add_argument(
        "--max-leg",
        type=_positive_float,
        default=5000.0,
        metavar="M",
        help="longest leg allowed (default 5000 m)",
    )
    parent.add_argument(
        "--max-items",
        type=_positive_int,
        default=500,
        metavar="N",
        help="most mission items allowed (default 500)",
    )
    return parent


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quad-gcs",
        description="Ground station for the quadstack companion (and any MAVLink vehicle).",
        epilog="exit codes: 0 success, 1 vehicle refused, 2 bad input, 3 no vehicle/timeout",
    )
    parser.add_argument(
        "--connect",
        default=DEFAULT_CONNECT,
        metavar="URL",
        help=f"udpin:HOST:PORT, udpout:HOST:PORT or tcp:HOST:PORT (default {DEFAULT_CONNECT})",
    )
    parser.add_argument(
        "--sysid",
        type=_positive_int,
        default=None,
        help="the vehicle's system id (default: the first heard)",
    )
    parser.add_argument(
        "--timeout",
        type=_positive_float,
        default=10.0,
        metavar="S",
        help="how long to wait for the vehicle (default 10 s)",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    mission = commands.add_parser(
        "mission",
        help="mission files and the vehicle's mission",
        description="Mission files and the vehicle's mission.",
    )
    mission_commands = mission.add_subparsers(
        dest="mission_command", required=True, metavar="ACTION"
    )
    show = mission_commands.add_parser(
        "show",
        parents=[_mission_file_parent()],
        help="summarize a mission file",
        description="Each waypoint's position and NED offset from home, each leg's length "
        "and bearing, the total distance and time at the planned speed.",
    )
    show.add_argument(
        "--home",
        type=_home,
        metavar="LAT,LON,ALT",
        help="home (altitude above sea level) instead of the file's",
    )
    show.add_argument(
        "--speed",
        type=_positive_float,
        default=5.0,
        metavar="M_S",
        help="planned speed (default 5 m/s)",
    )
    show.add_argument("--json", action="store_true", help="print JSON")
    show.set_defaults(handler=_mission_show)
    return parser


def _limits(args: argparse.Namespace) -> MissionLimits:
    return MissionLimits(ceiling_m=args.ceiling, max_leg_m=args.max_leg, max_items=args.max_items)


def _mission_show(args: argparse.Namespace) -> int:
    mission = read_mission(args.file, fmt=args.format, limits=_limits(args), home=args.home)
    fmt = args.format or detect_format(_head(args.file), args.file)
    summary = summarize(mission, speed_m_s=args.speed, home=args.home)
    if args.json:
        print(summary_json(mission, summary, fmt=fmt))
    else:
        print(summary_text(mission, summary, fmt=fmt))
    return EXIT_OK


def _head(path: str) -> str:
    with open(path, encoding="utf-8-sig", errors="replace") as file:
        return file.read(64)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except MissionFileError as error:
        print(f"quad-gcs: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except VehicleRefused as error:
        print(f"quad-gcs: vehicle refused: {error}", file=sys.stderr)
        return EXIT_REFUSED
    except LinkTimeout as error:
        print(f"quad-gcs: {error}", file=sys.stderr)
        return EXIT_NO_VEHICLE
    except ValueError as error:
        print(f"quad-gcs: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
