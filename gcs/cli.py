"""`quad-gcs`: the ground-station command line.

Exit codes: 0 success, 1 the vehicle refused, 2 bad input (a bad mission file, bad
usage), 3 no vehicle or a timeout. The commands are in gcs/commands/, one module per
group; this module builds the parser and maps errors to exit codes.
"""

from __future__ import annotations

import argparse
import sys

from core.errors import LinkTimeout, MissionFileError, VehicleRefused
from gcs.commands import flight, fly, key, mission, params, status
from gcs.commands.common import (
    EXIT_BAD_INPUT,
    EXIT_NO_VEHICLE,
    EXIT_OK,
    EXIT_REFUSED,
    positive_float,
    positive_int,
)

__all__ = ["EXIT_BAD_INPUT", "EXIT_NO_VEHICLE", "EXIT_OK", "EXIT_REFUSED", "build_parser", "main"]

DEFAULT_CONNECT = "udpin:0.0.0.0:14550"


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
        type=positive_int,
        default=None,
        help="the vehicle's system id (default: the first heard)",
    )
    parser.add_argument(
        "--timeout",
        type=positive_float,
        default=10.0,
        metavar="S",
        help="how long to wait for the vehicle (default 10 s)",
    )
    parser.add_argument(
        "--key",
        metavar="FILE",
        default=None,
        help="sign every message with the 32-byte key in FILE and accept only messages "
        "signed with it (MAVLink 2 signing; make one with: quad-gcs key new FILE)",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for group in (key, status, mission, flight, fly, params):  # the order of --help
        group.add_parsers(commands)
    return parser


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
    except OSError as error:  # the link's socket or serial port failed
        print(f"quad-gcs: link failed: {error}", file=sys.stderr)
        return EXIT_NO_VEHICLE
    except KeyboardInterrupt:
        print("quad-gcs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
