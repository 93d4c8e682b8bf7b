"""`quad-gcs status`: one vehicle's telemetry, every vehicle on a link (--all), or
the fleet on the Zenoh bus (--all --zenoh)."""

from __future__ import annotations

import argparse
import json

from core.errors import LinkTimeout
from gcs.commands.common import (
    EXIT_OK,
    link_command,
    linked,
    positive_int,
    report,
    with_link,
)
from gcs.fleet import collect_fleet, fleet_json, fleet_text
from gcs.link import Link
from gcs.status import collect_status, status_json, status_line, status_text


def add_parsers(commands) -> None:
    """The `status` command(s), on the subparsers of quad-gcs."""
    status = link_command(commands, "status", _status, "the vehicle's telemetry")
    status.add_argument(
        "--all",
        action="store_true",
        help="every vehicle heard on the link, one line each (a udpin link that several "
        "vehicles send to); with --watch, one block every second",
    )
    status.add_argument(
        "--zenoh",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="with --all: read the vehicles' own telemetry from the Zenoh bus at ENDPOINT "
        "(e.g. a router's, tcp/192.168.1.10:7447) instead of MAVLink; repeatable",
    )
    status.add_argument(
        "--zenoh-mode",
        choices=("peer", "client"),
        default="client",
        help="with --zenoh: the session mode (default client: through a router)",
    )
    status.add_argument("--watch", action="store_true", help="print a line every second")
    status.add_argument(
        "--count",
        type=positive_int,
        default=None,
        metavar="N",
        help="with --watch: stop after N lines (default: until Ctrl-C)",
    )
    status.add_argument("--json", action="store_true", help="print JSON")


def _status(args: argparse.Namespace) -> int:
    if args.zenoh is not None:
        if not args.all:
            raise ValueError("--zenoh reads the whole fleet: use it with status --all")
        return _status_bus(args)
    if not args.all:
        return with_link(_status_one)(args)
    with linked(args, wait=False) as link:
        return _status_all(link, args)


def _status_bus(args: argparse.Namespace) -> int:
    from zenoh import ZError

    from gcs.fleet_bus import bus_fleet_json, bus_fleet_text, collect_bus_fleet

    printed = 0
    try:
        while True:
            duration_s = 1.0 if args.watch else min(2.0, args.timeout)
            try:
                fleet = collect_bus_fleet(
                    connect=args.zenoh, mode=args.zenoh_mode, duration_s=duration_s
                )
            except ZError as error:  # a client whose router is not up
                raise LinkTimeout(f"cannot reach the Zenoh bus at {args.zenoh}: {error}") from None
            if not fleet and not args.watch:
                raise LinkTimeout(f"no vehicle on the Zenoh bus at {', '.join(args.zenoh)}")
            text = bus_fleet_json(fleet) if args.json else bus_fleet_text(fleet)
            report(json.dumps(json.loads(text)) if args.json and args.watch else text)
            printed += 1
            if not args.watch or (args.count is not None and printed >= args.count):
                return EXIT_OK
    except KeyboardInterrupt:
        return EXIT_OK


def _status_all(link: Link, args: argparse.Namespace) -> int:
    printed = 0
    try:
        while True:
            duration_s = 1.0 if args.watch else min(2.0, args.timeout)
            fleet = collect_fleet(link, duration_s=duration_s, timeout_s=args.timeout)
            if args.json:
                text = fleet_json(fleet)
                print(json.dumps(json.loads(text)) if args.watch else text, flush=True)
            else:
                report(fleet_text(fleet))
            printed += 1
            if not args.watch or (args.count is not None and printed >= args.count):
                return EXIT_OK
    except KeyboardInterrupt:
        return EXIT_OK


def _status_one(link: Link, args: argparse.Namespace) -> int:
    if not args.watch:
        status = collect_status(link, duration_s=min(1.2, args.timeout))
        print(status_json(status) if args.json else status_text(status))
        return EXIT_OK
    printed = 0
    try:
        while args.count is None or printed < args.count:
            status = collect_status(link, duration_s=1.0)
            age_s = link.heartbeat_age_s()
            if age_s is not None and age_s > args.timeout:
                raise LinkTimeout(f"lost the vehicle: no heartbeat for {age_s:.1f} s")
            if args.json:
                print(json.dumps(json.loads(status_json(status))), flush=True)
            else:
                report(status_line(status))
            printed += 1
    except KeyboardInterrupt:
        return EXIT_OK
    return EXIT_OK
