"""`quad-gcs`: the ground-station command line.

Exit codes: 0 success, 1 the vehicle refused, 2 bad input (a bad mission file, bad
usage), 3 no vehicle or a timeout. The commands are in gcs/commands/, one module per
group; this module builds the parser and maps errors to exit codes.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from core.errors import LinkTimeout, MissionFileError, VehicleRefused
from core.version import add_version_option
from gcs.commands import flight, fly, key, mission, params, shell, status
from gcs.commands.common import (
    EXIT_BAD_INPUT,
    EXIT_NO_VEHICLE,
    EXIT_OK,
    EXIT_REFUSED,
    add_json_options,
    positive_float,
    positive_int,
)

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_NO_VEHICLE",
    "EXIT_OK",
    "EXIT_REFUSED",
    "build_parser",
    "main",
    "run",
]

DEFAULT_CONNECT = "udpin:0.0.0.0:14550"
CONNECT_ENV = "QUAD_GCS_CONNECT"
EPILOG = f"""\
connection URLs (--connect, or ${CONNECT_ENV}):
  udpin:HOST:PORT    listen for the vehicle (udpin:0.0.0.0:14550 is the default)
  udp://HOST:PORT    the same, as MAVSDK writes it
  udpout:HOST:PORT   send first (e.g. to quad-sitl up's udpin endpoint)
  tcp:HOST:PORT      connect over TCP
  serial:DEVICE[:BAUD]  a serial port or radio, e.g. serial:/dev/ttyUSB0:57600 (default 57600)

with no COMMAND on a terminal, quad-gcs starts the interactive shell (quad-gcs shell)

exit codes: 0 success, 1 vehicle refused, 2 bad input, 3 no vehicle/timeout"""


def build_parser(connect_default: str = DEFAULT_CONNECT) -> argparse.ArgumentParser:
    """The parser; `connect_default` is what --connect takes when not given (main()
    passes $QUAD_GCS_CONNECT when it is set)."""
    parser = argparse.ArgumentParser(
        prog="quad-gcs",
        description="Ground station for the quadstack companion (and any MAVLink vehicle).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_version_option(parser)
    parser.add_argument(
        "--connect",
        default=connect_default,
        metavar="URL",
        help=f"the vehicle's connection, forms below (default ${CONNECT_ENV} if set, else "
        f"{DEFAULT_CONNECT}; now {connect_default})",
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
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    for group in (key, status, mission, flight, fly, params, shell):  # the order of --help
        group.add_parsers(commands)
    add_json_options(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser(os.environ.get(CONNECT_ENV) or DEFAULT_CONNECT)
    args = parser.parse_args(argv)
    if args.command is None:
        if not (sys.stdin.isatty() and sys.stdout.isatty()):
            parser.error("a COMMAND is required (with none, on a terminal: the shell)")
        args.handler = shell.run_shell
    return run(args)


def run(args: argparse.Namespace) -> int:
    """Run the command of `args`, its errors mapped to exit codes (also for the shell).
    With --json an error is also printed on stdout as {"ok": false, "error", "exit_code"}."""
    try:
        return args.handler(args)
    except MissionFileError as error:
        return _failed(args, str(error), EXIT_BAD_INPUT)
    except VehicleRefused as error:
        return _failed(args, f"vehicle refused: {error}", EXIT_REFUSED)
    except LinkTimeout as error:
        return _failed(args, str(error), EXIT_NO_VEHICLE)
    except ValueError as error:
        return _failed(args, str(error), EXIT_BAD_INPUT)
    except OSError as error:  # the link's socket or serial port failed
        return _failed(args, f"link failed: {error}", EXIT_NO_VEHICLE)
    except KeyboardInterrupt:
        return _failed(args, "interrupted", 130)


def _failed(args: argparse.Namespace, message: str, code: int) -> int:
    print(f"quad-gcs: {message}", file=sys.stderr)
    if getattr(args, "json", False):
        print(json.dumps({"ok": False, "error": message, "exit_code": code}), flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
