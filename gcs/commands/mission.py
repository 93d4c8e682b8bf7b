"""`quad-gcs mission show|upload|download|clear`: mission files and the vehicle's mission."""

from __future__ import annotations

import argparse

from core.mission.files import (
    FORMATS,
    detect_format,
    format_for_path,
    format_mission,
    read_mission,
    write_mission,
)
from core.mission.summary import summarize
from gcs.commands.common import (
    EXIT_OK,
    head,
    home,
    limits,
    linked,
    mission_file_parent,
    positive_float,
    read_checked,
    result,
    with_link,
)
from gcs.link import Link
from gcs.mission_transfer import clear_mission, download_mission, upload_mission
from gcs.progress import Progress
from gcs.show import summary_json, summary_text


def add_parsers(commands) -> None:
    """The `mission` command(s), on the subparsers of quad-gcs."""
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
        parents=[mission_file_parent()],
        help="summarize a mission file",
        description="Each waypoint's position and NED offset from home, each leg's length "
        "and bearing, the total distance and time at the planned speed.",
    )
    show.add_argument(
        "--home",
        type=home,
        metavar="LAT,LON,ALT",
        help="home (altitude above sea level) instead of the file's",
    )
    show.add_argument(
        "--speed",
        type=positive_float,
        default=5.0,
        metavar="M_S",
        help="planned speed (default 5 m/s)",
    )
    show.add_argument("--json", action="store_true", help="print JSON")
    show.set_defaults(handler=_mission_show)
    upload = mission_commands.add_parser(
        "upload",
        parents=[mission_file_parent()],
        help="check a mission file and upload it",
        description="Check a mission file and upload it with the MAVLink mission protocol; "
        "a .plan's geofence and rally points go too (mission types FENCE and RALLY).",
    )
    upload.set_defaults(handler=_mission_upload)
    download = mission_commands.add_parser(
        "download",
        help="download the vehicle's mission",
        description="Download the vehicle's mission to FILE (format from the extension; "
        "a .plan gets the geofence and rally points too), or print it as QGC WPL 110.",
    )
    download.add_argument("file", metavar="FILE", nargs="?", help="where to write it")
    download.add_argument("--format", choices=FORMATS, help="force the file format")
    download.set_defaults(handler=_mission_download)
    clear = mission_commands.add_parser(
        "clear",
        help="clear the vehicle's mission",
        description="Clear the vehicle's mission (with --all its geofence and rally points too).",
    )
    clear.add_argument(
        "--all", action="store_true", help="clear the geofence and the rally points too"
    )
    clear.set_defaults(handler=_mission_clear)


def _mission_show(args: argparse.Namespace) -> int:
    mission = read_mission(args.file, fmt=args.format, limits=limits(args), home=args.home)
    fmt = args.format or detect_format(head(args.file), args.file)
    summary = summarize(mission, speed_m_s=args.speed, home=args.home)
    if args.json:
        print(summary_json(mission, summary, fmt=fmt))
    else:
        print(summary_text(mission, summary, fmt=fmt))
    return EXIT_OK


def _mission_upload(args: argparse.Namespace) -> int:
    mission = read_checked(args)  # refused before anything is sent
    plan = (args.format or detect_format(head(args.file), args.file)) == "plan"
    with linked(args) as link:
        # a .plan always sends its fence and rally lists (empty ones clear the vehicle's,
        # as QGC does); other formats have none and leave the vehicle's as they are
        count = upload_mission(link, mission, progress=Progress("uploading"),
                               fence_and_rally=True if plan else None)  # fmt: skip
    text = f"uploaded {len(mission.items)} items ({count} on the wire)"
    if plan or mission.fence or mission.rally:
        text += f", a geofence of {len(mission.fence)} zones and {len(mission.rally)} rally points"
    result(args, text, items=len(mission.items), wire_items=count,
           fence_zones=len(mission.fence), rally_points=len(mission.rally))  # fmt: skip
    return EXIT_OK


@with_link
def _mission_download(link: Link, args: argparse.Namespace) -> int:
    fmt = "plan" if args.json and args.file is None else (args.format or "wpl")
    if args.file is not None and args.format is None:
        fmt = format_for_path(args.file)
    # only a .plan holds a geofence and rally points: read them back for one
    mission = download_mission(
        link, progress=Progress("downloading"), fence_and_rally=fmt == "plan"
    )
    if args.file is None:
        print(format_mission(mission, fmt), end="")
    else:
        write_mission(mission, args.file, fmt=args.format)
        extra = (f", a geofence of {len(mission.fence)} zones and {len(mission.rally)} rally "
                 "points" if fmt == "plan" else "")  # fmt: skip
        result(args, f"downloaded {len(mission.items)} items{extra} to {args.file}",
               items=len(mission.items), fence_zones=len(mission.fence),
               rally_points=len(mission.rally), file=args.file)  # fmt: skip
    return EXIT_OK


@with_link
def _mission_clear(link: Link, args: argparse.Namespace) -> int:
    clear_mission(link, fence_and_rally=args.all)
    result(args, "mission, geofence and rally points cleared" if args.all else "mission cleared")
    return EXIT_OK
