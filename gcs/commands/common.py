"""What the command groups of quad-gcs share: exit codes, argument types, the link.

Exit codes: 0 success, 1 the vehicle refused, 2 bad input (a bad mission file, bad
usage), 3 no vehicle or a timeout (gcs/cli.py maps the errors to them).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys

from core.errors import LinkTimeout, MissionFileError
from core.mission.files import FORMATS, MissionLimits, read_mission
from core.mission.limits import DEFAULT_LIMITS
from core.mission.model import Home
from core.signing import read_key_file
from gcs.link import Link

EXIT_OK = 0
EXIT_REFUSED = 1
EXIT_BAD_INPUT = 2
EXIT_NO_VEHICLE = 3


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def home(text: str) -> Home:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON,ALT")
    try:
        lat_deg, lon_deg, alt_m = (float(p) for p in parts)
        return Home(lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)
    except (ValueError, MissionFileError) as error:
        raise argparse.ArgumentTypeError(f"{text!r}: {error}") from None


def mission_file_parent() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("file", metavar="FILE", help="mission file (.waypoints/.txt, .plan, .csv)")
    parent.add_argument("--format", choices=FORMATS, help="force the file format")
    parent.add_argument(
        "--ceiling",
        type=positive_float,
        default=DEFAULT_LIMITS.ceiling_m,
        metavar="M",
        help=f"highest altitude above home allowed (default {DEFAULT_LIMITS.ceiling_m:g} m)",
    )
    parent.add_argument(
        "--max-leg",
        type=positive_float,
        default=DEFAULT_LIMITS.max_leg_m,
        metavar="M",
        help=f"longest leg allowed (default {DEFAULT_LIMITS.max_leg_m:g} m)",
    )
    parent.add_argument(
        "--max-items",
        type=positive_int,
        default=DEFAULT_LIMITS.max_items,
        metavar="N",
        help=f"most mission items allowed (default {DEFAULT_LIMITS.max_items})",
    )
    return parent


def link_command(commands, name: str, handler, help_text: str) -> argparse.ArgumentParser:
    sub = commands.add_parser(name, help=help_text, description=help_text)
    sub.set_defaults(handler=handler)
    return sub


def finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite")
    return value


def limits(args: argparse.Namespace) -> MissionLimits:
    return MissionLimits(ceiling_m=args.ceiling, max_leg_m=args.max_leg, max_items=args.max_items)


def head(path: str) -> str:
    with open(path, encoding="utf-8-sig", errors="replace") as file:
        return file.read(64)


def key(args: argparse.Namespace):
    return read_key_file(args.key) if args.key is not None else None


def open_link(args: argparse.Namespace, *, wait: bool = True) -> Link:
    link = Link(url=args.connect, sysid=args.sysid, timeout_s=args.timeout, key=key(args))
    if not wait:
        return link
    try:
        link.wait_vehicle()
    except BaseException:
        link.close()
        raise
    return link


def hinted(link: Link, error: LinkTimeout) -> LinkTimeout:
    """The timeout, with the link's signing hint if it has one and does not say it yet."""
    hint = link.signing_hint()
    if hint and hint not in str(error):
        return LinkTimeout(f"{error}{hint}")
    return error


@contextlib.contextmanager
def linked(args: argparse.Namespace, *, wait: bool = True):
    """The link for one command: the shell's own (`args.session_link`, kept open), or a
    new one closed when the command ends. Timeouts carry the link's signing hint."""
    shared = getattr(args, "session_link", None)
    link = shared if shared is not None else open_link(args, wait=wait)
    try:
        yield link
    except LinkTimeout as error:
        raise hinted(link, error) from None
    finally:
        if shared is None:
            if getattr(args, "warn_flying", False):
                warn_if_flying(link)
            link.close()


def warn_if_flying(link: Link) -> None:
    """Warn (stderr) when a one-shot command leaves the vehicle armed: once this process
    exits nobody sends the ground-station heartbeat, and the vehicle's GCS failsafe
    (FS_GCS_TIMEOUT, FS_GCS_ENABLE) will act, as ArduPilot's does."""
    with contextlib.suppress(LinkTimeout, OSError):
        link.wait_for({"HEARTBEAT"}, 1.5)  # one sent after the command took effect
    if link.armed:
        print(
            "quad-gcs: warning: the vehicle is armed and this command exits now: with no "
            "ground-station heartbeat its GCS failsafe will act in a few seconds; keep a "
            "link open (quad-gcs shell, or status --watch)",
            file=sys.stderr,
            flush=True,
        )


def with_link(action):
    def handler(args: argparse.Namespace) -> int:
        with linked(args) as link:
            return action(link, args)

    return handler


def report(text: str) -> None:
    print(text, flush=True)


def result(args: argparse.Namespace, text: str, **fields) -> None:
    """A command's result: the line `text`, or with --json one JSON object
    {"ok": true, "message": text, **fields} (errors: gcs.cli.run)."""
    if getattr(args, "json", False):
        print(json.dumps({"ok": True, "message": text, **fields}), flush=True)
    else:
        report(text)


def add_json_options(parser: argparse.ArgumentParser) -> None:
    """--json on every command that lacks it (one style: a flag; JSON on stdout)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        if "--json" not in parser._option_string_actions:
            parser.add_argument(
                "--json", action="store_true", help="print the result (or the error) as JSON"
            )
        return
    for sub in subs:
        for name, child in sub.choices.items():
            if name != "shell":
                add_json_options(child)


def read_checked(args: argparse.Namespace):
    return read_mission(args.file, fmt=args.format, limits=limits(args))
