"""`quad-gcs`: the ground-station command line.

Exit codes: 0 success, 1 the vehicle refused, 2 bad input (a bad mission file, bad
usage), 3 no vehicle or a timeout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from core.errors import LinkTimeout, MissionFileError, VehicleRefused
from core.mission.files import (
    FORMATS,
    MissionLimits,
    detect_format,
    format_mission,
    read_mission,
    write_mission,
)
from core.mission.model import Home
from core.mission.summary import summarize
from core.signing import key_from_passphrase, new_key_file, read_key_file, write_key_file
from gcs.fleet import collect_fleet, fleet_json, fleet_text
from gcs.fly import check_flyable, fly
from gcs.link import SETTABLE_MODES, Link
from gcs.mission_transfer import clear_mission, download_mission, upload_mission
from gcs.params import (
    check_name,
    format_param_file,
    load_params,
    param_get,
    param_list,
    param_set,
    read_param_file,
)
from gcs.show import summary_json, summary_text
from gcs.status import collect_status, status_json, status_line, status_text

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


def _link_command(commands, name: str, handler, help_text: str) -> argparse.ArgumentParser:
    sub = commands.add_parser(name, help=help_text, description=help_text)
    sub.set_defaults(handler=handler)
    return sub


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite")
    return value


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
    parser.add_argument(
        "--key",
        metavar="FILE",
        default=None,
        help="sign every message with the 32-byte key in FILE and accept only messages "
        "signed with it (MAVLink 2 signing; make one with: quad-gcs key new FILE)",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    key = commands.add_parser(
        "key", help="signing keys", description="MAVLink 2 signing keys (docs/SIGNING.md)."
    )
    key_commands = key.add_subparsers(dest="key_command", required=True, metavar="ACTION")
    key_new = key_commands.add_parser(
        "new",
        help="write a new 32-byte key to FILE (mode 0600)",
        description="Write a new random 32-byte signing key to FILE, readable by its owner "
        "only. An existing FILE is kept unless --force.",
    )
    key_new.add_argument("file", metavar="FILE")
    key_new.add_argument("--force", action="store_true", help="overwrite an existing FILE")
    key_new.add_argument(
        "--passphrase",
        action="store_true",
        help="derive the key from a passphrase read from standard input (SHA-256, as "
        "MAVProxy's 'signing setup PASSPHRASE') instead of making a random one",
    )
    key_new.set_defaults(handler=_key_new)

    status = _link_command(commands, "status", _status, "the vehicle's telemetry")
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
        type=_positive_int,
        default=None,
        metavar="N",
        help="with --watch: stop after N lines (default: until Ctrl-C)",
    )
    status.add_argument("--json", action="store_true", help="print JSON")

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
    upload = mission_commands.add_parser(
        "upload",
        parents=[_mission_file_parent()],
        help="check a mission file and upload it",
        description="Check a mission file and upload it with the MAVLink mission protocol.",
    )
    upload.set_defaults(handler=_mission_upload)
    download = mission_commands.add_parser(
        "download",
        help="download the vehicle's mission",
        description="Download the vehicle's mission to FILE (format from the extension), "
        "or print it as QGC WPL 110.",
    )
    download.add_argument("file", metavar="FILE", nargs="?", help="where to write it")
    download.add_argument("--format", choices=FORMATS, help="force the file format")
    download.set_defaults(handler=_mission_download)
    clear = mission_commands.add_parser(
        "clear", help="clear the vehicle's mission", description="Clear the vehicle's mission."
    )
    clear.set_defaults(handler=_mission_clear)

    _link_command(commands, "arm", _arm, "arm the motors")
    disarm = _link_command(commands, "disarm", _disarm, "disarm the motors")
    disarm.add_argument(
        "--force", action="store_true", help="disarm even in flight (MAVLink's 21196 in param2)"
    )
    takeoff = _link_command(
        commands, "takeoff", _takeoff, "take off to ALT metres above home (GUIDED + NAV_TAKEOFF)"
    )
    takeoff.add_argument("alt", type=_positive_float, metavar="ALT")
    takeoff.add_argument(
        "--ceiling",
        type=_positive_float,
        default=120.0,
        metavar="M",
        help="highest altitude allowed (default 120 m)",
    )
    _link_command(commands, "start", _start, "start the mission (AUTO + MISSION_START)")
    _link_command(commands, "hold", _hold, "hold position (LOITER)")
    _link_command(commands, "rtl", _rtl, "return to launch (NAV_RETURN_TO_LAUNCH)")
    _link_command(commands, "land", _land, "land where the vehicle is (NAV_LAND)")
    goto = _link_command(
        commands, "goto", _goto, "fly to LAT LON at ALT metres above home (DO_REPOSITION)"
    )
    goto.add_argument("lat", type=_finite, metavar="LAT")
    goto.add_argument("lon", type=_finite, metavar="LON")
    goto.add_argument("alt", type=_finite, metavar="ALT")
    goto.add_argument(
        "--ceiling",
        type=_positive_float,
        default=120.0,
        metavar="M",
        help="highest altitude allowed (default 120 m)",
    )
    mode = _link_command(commands, "mode", _mode, "set the flight mode (ArduCopter's names)")
    mode.add_argument(
        "name",
        metavar="NAME",
        type=str.upper,
        choices=list(SETTABLE_MODES),
        help=", ".join(SETTABLE_MODES),
    )

    fly = commands.add_parser(
        "fly",
        parents=[_mission_file_parent()],
        help="fly a mission from the ground to the ground",
        description="Upload, arm, take off, start, follow the mission, and exit 0 once it "
        "has ended with the vehicle landed and disarmed.",
    )
    fly.add_argument(
        "--speed",
        type=_positive_float,
        default=5.0,
        metavar="M_S",
        help="planned speed for the ETA (default 5 m/s)",
    )
    fly.add_argument(
        "--takeoff-alt",
        type=_positive_float,
        default=None,
        metavar="M",
        help="take-off altitude (default: the mission's first)",
    )
    fly.add_argument(
        "--max-time",
        type=_positive_float,
        default=None,
        metavar="S",
        help="give up after S seconds (default: 3 x the planned time + 2 min)",
    )
    fly.set_defaults(handler=_fly)

    param = commands.add_parser(
        "param", help="vehicle parameters", description="Vehicle parameters."
    )
    param_commands = param.add_subparsers(dest="param_command", required=True, metavar="ACTION")
    param_list_parser = param_commands.add_parser(
        "list", help="list every parameter", description="List every parameter."
    )
    param_list_parser.add_argument("--json", action="store_true", help="print JSON")
    param_list_parser.set_defaults(handler=_param_list)
    param_get_parser = param_commands.add_parser(
        "get", help="print one parameter", description="Print one parameter."
    )
    param_get_parser.add_argument("name", metavar="NAME")
    param_get_parser.set_defaults(handler=_param_get)
    param_set_parser = param_commands.add_parser(
        "set",
        help="set one parameter",
        description="Set one parameter; the vehicle must confirm the new value.",
    )
    param_set_parser.add_argument("name", metavar="NAME")
    param_set_parser.add_argument("value", type=_finite, metavar="VALUE")
    param_set_parser.set_defaults(handler=_param_set)
    param_save = param_commands.add_parser(
        "save",
        help="save every parameter to FILE",
        description="Save every parameter to FILE (NAME VALUE lines).",
    )
    param_save.add_argument("file", metavar="FILE")
    param_save.set_defaults(handler=_param_save)
    param_load = param_commands.add_parser(
        "load",
        help="set the parameters of FILE",
        description="Set every parameter of FILE that differs on the vehicle.",
    )
    param_load.add_argument("file", metavar="FILE")
    param_load.set_defaults(handler=_param_load)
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


def _key(args: argparse.Namespace):
    return read_key_file(args.key) if args.key is not None else None


def _open_link(args: argparse.Namespace, *, wait: bool = True) -> Link:
    link = Link(url=args.connect, sysid=args.sysid, timeout_s=args.timeout, key=_key(args))
    if not wait:
        return link
    try:
        link.wait_vehicle()
    except BaseException:
        link.close()
        raise
    return link


def _hinted(link: Link, error: LinkTimeout) -> LinkTimeout:
    """The timeout, with the link's signing hint if it has one and does not say it yet."""
    hint = link.signing_hint()
    if hint and hint not in str(error):
        return LinkTimeout(f"{error}{hint}")
    return error


def _with_link(action):
    def handler(args: argparse.Namespace) -> int:
        link = _open_link(args)
        try:
            return action(link, args)
        except LinkTimeout as error:
            raise _hinted(link, error) from None
        finally:
            link.close()

    return handler


def _key_new(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if path.exists() and not args.force:
        raise ValueError(f"{args.file} exists: not overwritten (use --force)")
    if args.passphrase:
        passphrase = sys.stdin.readline().rstrip("\r\n")
        key = key_from_passphrase(passphrase)
        write_key_file(path, key, force=args.force)
    else:
        key = new_key_file(path, force=args.force)
    _report(f"wrote signing key {key.fingerprint} to {args.file} (mode 0600)")
    return EXIT_OK


def _report(text: str) -> None:
    print(text, flush=True)


def _status(args: argparse.Namespace) -> int:
    if args.zenoh is not None:
        if not args.all:
            raise ValueError("--zenoh reads the whole fleet: use it with status --all")
        return _status_bus(args)
    if not args.all:
        return _with_link(_status_one)(args)
    link = _open_link(args, wait=False)
    try:
        return _status_all(link, args)
    except LinkTimeout as error:
        raise _hinted(link, error) from None
    finally:
        link.close()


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
            _report(json.dumps(json.loads(text)) if args.json and args.watch else text)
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
                _report(fleet_text(fleet))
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
                _report(status_line(status))
            printed += 1
    except KeyboardInterrupt:
        return EXIT_OK
    return EXIT_OK


def _read_checked(args: argparse.Namespace):
    return read_mission(args.file, fmt=args.format, limits=_limits(args))


def _mission_upload(args: argparse.Namespace) -> int:
    mission = _read_checked(args)  # refused before anything is sent
    link = _open_link(args)
    try:
        count = upload_mission(link, mission)
    except LinkTimeout as error:
        raise _hinted(link, error) from None
    finally:
        link.close()
    _report(f"uploaded {len(mission.items)} items ({count} on the wire)")
    return EXIT_OK


@_with_link
def _mission_download(link: Link, args: argparse.Namespace) -> int:
    mission = download_mission(link)
    if args.file is None:
        print(format_mission(mission, args.format or "wpl"), end="")
    else:
        write_mission(mission, args.file, fmt=args.format)
        _report(f"downloaded {len(mission.items)} items to {args.file}")
    return EXIT_OK


@_with_link
def _mission_clear(link: Link, args: argparse.Namespace) -> int:
    clear_mission(link)
    _report("mission cleared")
    return EXIT_OK


@_with_link
def _arm(link: Link, args: argparse.Namespace) -> int:
    link.arm()
    _report("armed")
    return EXIT_OK


@_with_link
def _disarm(link: Link, args: argparse.Namespace) -> int:
    link.disarm(force=args.force)
    _report("disarmed")
    return EXIT_OK


def _takeoff(args: argparse.Namespace) -> int:
    if args.alt > args.ceiling:
        raise ValueError(
            f"take-off altitude {args.alt:g} m is above the ceiling {args.ceiling:g} m"
        )
    return _with_link(_do_takeoff)(args)


def _do_takeoff(link: Link, args: argparse.Namespace) -> int:
    link.takeoff(args.alt)
    _report(f"taking off to {args.alt:g} m")
    return EXIT_OK


@_with_link
def _start(link: Link, args: argparse.Namespace) -> int:
    link.start_mission()
    _report("mission started")
    return EXIT_OK


@_with_link
def _hold(link: Link, args: argparse.Namespace) -> int:
    link.hold()
    _report("holding (LOITER)")
    return EXIT_OK


@_with_link
def _rtl(link: Link, args: argparse.Namespace) -> int:
    link.return_to_launch()
    _report("returning to launch")
    return EXIT_OK


@_with_link
def _land(link: Link, args: argparse.Namespace) -> int:
    link.land()
    _report("landing")
    return EXIT_OK


def _goto(args: argparse.Namespace) -> int:
    if not (-90 <= args.lat <= 90 and -180 <= args.lon <= 180):
        raise ValueError(f"goto target {args.lat:g}, {args.lon:g} is beyond +-90 / +-180 degrees")
    if not 0 < args.alt <= args.ceiling:
        raise ValueError(f"goto altitude {args.alt:g} m is outside (0, {args.ceiling:g}] m")
    return _with_link(_do_goto)(args)


def _do_goto(link: Link, args: argparse.Namespace) -> int:
    link.goto(args.lat, args.lon, args.alt)
    _report(f"going to {args.lat:.7f}, {args.lon:.7f} at {args.alt:g} m")
    return EXIT_OK


@_with_link
def _mode(link: Link, args: argparse.Namespace) -> int:
    link.set_mode(args.name)
    _report(f"mode {args.name}")
    return EXIT_OK


def _fly(args: argparse.Namespace) -> int:
    mission = _read_checked(args)
    check_flyable(mission)
    link = _open_link(args)
    try:
        fly(
            link,
            mission,
            speed_m_s=args.speed,
            takeoff_alt_m=args.takeoff_alt,
            max_time_s=args.max_time,
            out=_report,
        )
    except LinkTimeout as error:
        raise _hinted(link, error) from None
    finally:
        link.close()
    return EXIT_OK


@_with_link
def _param_list(link: Link, args: argparse.Namespace) -> int:
    params = param_list(link)
    if args.json:
        print(json.dumps({p.name: p.value for p in params.values()}, indent=2))
    else:
        print(format_param_file(params), end="")
    return EXIT_OK


@_with_link
def _param_get(link: Link, args: argparse.Namespace) -> int:
    value = param_get(link, check_name(args.name))
    print(f"{value.name} {value.text}")
    return EXIT_OK


@_with_link
def _param_set(link: Link, args: argparse.Namespace) -> int:
    value = param_set(link, check_name(args.name), args.value)
    print(f"{value.name} {value.text}")
    return EXIT_OK


@_with_link
def _param_save(link: Link, args: argparse.Namespace) -> int:
    params = param_list(link)
    Path(args.file).write_text(format_param_file(params), encoding="utf-8")
    _report(f"saved {len(params)} parameters to {args.file}")
    return EXIT_OK


def _param_load(args: argparse.Namespace) -> int:
    values = read_param_file(args.file)  # refused before anything is sent
    return _with_link(lambda link, a: _do_param_load(link, values, a))(args)


def _do_param_load(link: Link, values: dict[str, float], args: argparse.Namespace) -> int:
    changed = load_params(link, values)
    _report(f"set {changed} of {len(values)} parameters from {args.file}")
    return EXIT_OK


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
