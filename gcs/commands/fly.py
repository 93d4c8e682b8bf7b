"""`quad-gcs fly FILE`: a mission from the ground to the ground (gcs/fly.py)."""

from __future__ import annotations

import argparse
import json
import sys

from gcs.commands.common import (
    EXIT_OK,
    linked,
    mission_file_parent,
    positive_float,
    read_checked,
    report,
    result,
)
from gcs.fly import check_flyable, fly


def add_parsers(commands) -> None:
    """The `fly` command(s), on the subparsers of quad-gcs."""
    fly = commands.add_parser(
        "fly",
        parents=[mission_file_parent()],
        help="fly a mission from the ground to the ground",
        description="Upload, arm, take off, start, follow the mission, and exit 0 once it "
        "has ended with the vehicle landed and disarmed.",
    )
    fly.add_argument(
        "--speed",
        type=positive_float,
        default=5.0,
        metavar="M_S",
        help="planned speed for the ETA (default 5 m/s)",
    )
    fly.add_argument(
        "--takeoff-alt",
        type=positive_float,
        default=None,
        metavar="M",
        help="take-off altitude (default: the mission's first)",
    )
    fly.add_argument(
        "--max-time",
        type=positive_float,
        default=None,
        metavar="S",
        help="give up after S seconds (default: 3 x the planned time + 2 min)",
    )
    fly.set_defaults(handler=_fly)


def _fly(args: argparse.Namespace) -> int:
    mission = read_checked(args)
    check_flyable(mission)
    with linked(args) as link:
        flown = fly(
            link,
            mission,
            speed_m_s=args.speed,
            takeoff_alt_m=args.takeoff_alt,
            max_time_s=args.max_time,
            **_outputs(sys.stdout, as_json=args.json),
        )
    if args.json:  # the text output said it already
        result(args, "mission complete, landed and disarmed", items=flown.items,
               duration_s=round(flown.duration_s, 1))  # fmt: skip
    return EXIT_OK


def _outputs(stream, *, as_json: bool = False) -> dict:
    """On a terminal, one status line redrawn in place, events printed above it; plain
    lines otherwise (a log, a pipe); with --json one JSON object a line."""
    if as_json:
        return {
            "out": lambda text: report(json.dumps({"event": text})),
            "status": lambda text: report(json.dumps({"status": text})),
        }
    if not stream.isatty():
        return {"out": report}
    shown = []  # whether a status line is on screen

    def out(text: str) -> None:
        stream.write(("\r\x1b[K" if shown else "") + text + "\n")
        stream.flush()
        shown.clear()

    def status(text: str) -> None:
        stream.write("\r\x1b[K" + text)
        stream.flush()
        shown.append(True)

    return {"out": out, "status": status}
