"""The flight commands of quad-gcs: arm, disarm, takeoff, start, hold, rtl, land, goto, mode."""

from __future__ import annotations

import argparse

from core.mission.limits import DEFAULT_LIMITS
from gcs.commands.common import (
    EXIT_OK,
    finite,
    link_command,
    positive_float,
    result,
    with_link,
)
from gcs.link import SETTABLE_MODES, Link


def add_parsers(commands) -> None:
    """The `flight` command(s), on the subparsers of quad-gcs."""
    arm = link_command(commands, "arm", _arm, "arm the motors")
    disarm = link_command(commands, "disarm", _disarm, "disarm the motors")
    disarm.add_argument(
        "--force", action="store_true", help="disarm even in flight (MAVLink's 21196 in param2)"
    )
    takeoff = link_command(
        commands, "takeoff", _takeoff, "take off to ALT metres above home (GUIDED + NAV_TAKEOFF)"
    )
    takeoff.add_argument("alt", type=positive_float, metavar="ALT")
    takeoff.add_argument(
        "--ceiling",
        type=positive_float,
        default=DEFAULT_LIMITS.ceiling_m,
        metavar="M",
        help=f"highest altitude allowed (default {DEFAULT_LIMITS.ceiling_m:g} m)",
    )
    start = link_command(commands, "start", _start, "start the mission (AUTO + MISSION_START)")
    hold = link_command(commands, "hold", _hold, "hold position (LOITER)")
    rtl = link_command(commands, "rtl", _rtl, "return to launch (NAV_RETURN_TO_LAUNCH)")
    land = link_command(commands, "land", _land, "land where the vehicle is (NAV_LAND)")
    goto = link_command(
        commands, "goto", _goto, "fly to LAT LON at ALT metres above home (DO_REPOSITION)"
    )
    goto.add_argument("lat", type=finite, metavar="LAT")
    goto.add_argument("lon", type=finite, metavar="LON")
    goto.add_argument("alt", type=finite, metavar="ALT")
    goto.add_argument(
        "--ceiling",
        type=positive_float,
        default=DEFAULT_LIMITS.ceiling_m,
        metavar="M",
        help=f"highest altitude allowed (default {DEFAULT_LIMITS.ceiling_m:g} m)",
    )
    mode = link_command(commands, "mode", _mode, "set the flight mode (ArduCopter's names)")
    mode.add_argument(
        "name",
        metavar="NAME",
        type=str.upper,
        choices=list(SETTABLE_MODES),
        help=", ".join(SETTABLE_MODES),
    )
    # Run once, these leave the vehicle armed (or flying) as the process exits: say that
    # the GCS failsafe will act (gcs.commands.common.warn_if_flying).
    for sub in (arm, takeoff, start, hold, rtl, land, goto, mode):
        sub.set_defaults(warn_flying=True)


@with_link
def _arm(link: Link, args: argparse.Namespace) -> int:
    link.arm()
    result(args, "armed")
    return EXIT_OK


@with_link
def _disarm(link: Link, args: argparse.Namespace) -> int:
    link.disarm(force=args.force)
    result(args, "disarmed")
    return EXIT_OK


def _takeoff(args: argparse.Namespace) -> int:
    if args.alt > args.ceiling:
        raise ValueError(
            f"take-off altitude {args.alt:g} m is above the ceiling {args.ceiling:g} m"
        )
    return with_link(_do_takeoff)(args)


def _do_takeoff(link: Link, args: argparse.Namespace) -> int:
    link.takeoff(args.alt)
    result(args, f"taking off to {args.alt:g} m", alt_m=args.alt)
    return EXIT_OK


@with_link
def _start(link: Link, args: argparse.Namespace) -> int:
    link.start_mission()
    result(args, "mission started")
    return EXIT_OK


@with_link
def _hold(link: Link, args: argparse.Namespace) -> int:
    link.hold()
    result(args, "holding (LOITER)")
    return EXIT_OK


@with_link
def _rtl(link: Link, args: argparse.Namespace) -> int:
    link.return_to_launch()
    result(args, "returning to launch")
    return EXIT_OK


@with_link
def _land(link: Link, args: argparse.Namespace) -> int:
    link.land()
    result(args, "landing")
    return EXIT_OK


def _goto(args: argparse.Namespace) -> int:
    if not (-90 <= args.lat <= 90 and -180 <= args.lon <= 180):
        raise ValueError(f"goto target {args.lat:g}, {args.lon:g} is beyond +-90 / +-180 degrees")
    if not 0 < args.alt <= args.ceiling:
        raise ValueError(f"goto altitude {args.alt:g} m is outside (0, {args.ceiling:g}] m")
    return with_link(_do_goto)(args)


def _do_goto(link: Link, args: argparse.Namespace) -> int:
    link.goto(args.lat, args.lon, args.alt)
    result(args, f"going to {args.lat:.7f}, {args.lon:.7f} at {args.alt:g} m")
    return EXIT_OK


@with_link
def _mode(link: Link, args: argparse.Namespace) -> int:
    link.set_mode(args.name)
    result(args, f"mode {args.name}", mode=args.name)
    return EXIT_OK
