"""`quad-gcs param list|get|show|set|save|load`: the vehicle's parameters.

Names in any case (the vehicle's are upper case). `show` adds the metadata (range, units,
meaning: `core/param_meta.py`); `save`/`load` read and write QGC `.params` and MAVProxy
files (`gcs/param_files.py`)."""

from __future__ import annotations

import argparse
import json

from core.param_meta import lookup
from gcs.commands.common import (
    EXIT_OK,
    finite,
    result,
    with_link,
)
from gcs.link import Link
from gcs.param_files import format_mavproxy, read_param_file, write_param_file
from gcs.params import (
    ParamValue,
    check_name,
    load_params,
    param_get,
    param_list,
    param_set,
)


def add_parsers(commands) -> None:
    """The `params` command(s), on the subparsers of quad-gcs."""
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
        "get",
        help="print one parameter",
        description="Print one parameter (NAME in any case: the vehicle's are upper case).",
    )
    param_get_parser.add_argument("name", metavar="NAME")
    param_get_parser.set_defaults(handler=_param_get)
    param_show_parser = param_commands.add_parser(
        "show",
        help="print one parameter with its range, units and meaning",
        description="Print one parameter (NAME in any case) and its metadata: range, units, "
        "integer or real, default, meaning.",
    )
    param_show_parser.add_argument("name", metavar="NAME")
    param_show_parser.set_defaults(handler=_param_show)
    param_set_parser = param_commands.add_parser(
        "set",
        help="set one parameter",
        description="Set one parameter; the vehicle must confirm the new value.",
    )
    param_set_parser.add_argument("name", metavar="NAME")
    param_set_parser.add_argument("value", type=finite, metavar="VALUE")
    param_set_parser.set_defaults(handler=_param_set)
    param_save = param_commands.add_parser(
        "save",
        help="save every parameter to FILE",
        description="Save every parameter to FILE: QGroundControl's format when FILE ends "
        "in .params (vehicle-id, component-id, name, value, type; tab-separated), else "
        "MAVProxy's (NAME VALUE lines).",
    )
    param_save.add_argument("file", metavar="FILE")
    param_save.set_defaults(handler=_param_save)
    param_load = param_commands.add_parser(
        "load",
        help="set the parameters of FILE",
        description="Set every parameter of FILE that differs on the vehicle. FILE is a QGC "
        ".params file or a MAVProxy / Mission Planner one (NAME VALUE or NAME,VALUE lines, "
        "# comments), told apart by its content; a bad line is refused, naming it, before "
        "anything is sent.",
    )
    param_load.add_argument("file", metavar="FILE")
    param_load.set_defaults(handler=_param_load)


def vehicle_name(text: str) -> str:
    """Parameter names are case-insensitive here: ArduPilot's and PX4's are upper case,
    and the vehicle matches them exactly (`param get wpnav_speed` asks for WPNAV_SPEED)."""
    return check_name(text).upper()


@with_link
def _param_list(link: Link, args: argparse.Namespace) -> int:
    params = param_list(link)
    if args.json:
        print(json.dumps({p.name: p.value for p in params.values()}, indent=2))
    else:
        print(format_mavproxy(params), end="")
    return EXIT_OK


def _fields(value: ParamValue) -> dict:
    """The JSON of one parameter: name, value and its metadata where known."""
    meta = lookup(value.name)
    if meta is None:
        return dict(name=value.name, value=value.value)
    extra = dict(units=meta.units, min=meta.min, max=meta.max, integer=meta.integer,
                 description=meta.description)  # fmt: skip
    return dict(name=value.name, value=value.value, **extra)


@with_link
def _param_get(link: Link, args: argparse.Namespace) -> int:
    value = param_get(link, vehicle_name(args.name))
    result(args, f"{value.name} {value.text}", **_fields(value))
    return EXIT_OK


@with_link
def _param_show(link: Link, args: argparse.Namespace) -> int:
    value = param_get(link, vehicle_name(args.name))
    meta = lookup(value.name)
    unit = f" {meta.units}" if meta is not None and meta.units else ""
    about = meta.text() if meta is not None else "no metadata for this parameter"
    result(args, f"{value.name} {value.text}{unit}\n  {about}", **_fields(value))
    return EXIT_OK


@with_link
def _param_set(link: Link, args: argparse.Namespace) -> int:
    value = param_set(link, vehicle_name(args.name), args.value)
    result(args, f"{value.name} {value.text}", **_fields(value))
    return EXIT_OK


@with_link
def _param_save(link: Link, args: argparse.Namespace) -> int:
    params = param_list(link)
    sysid, compid = link.target
    fmt = write_param_file(args.file, params, sysid=sysid, compid=compid)
    result(args, f"saved {len(params)} parameters to {args.file} ({fmt})",
           count=len(params), format=fmt)  # fmt: skip
    return EXIT_OK


def _param_load(args: argparse.Namespace) -> int:
    values = read_param_file(args.file)  # refused before anything is sent
    return with_link(lambda link, a: _do_param_load(link, values, a))(args)


def _do_param_load(link: Link, values: dict[str, float], args: argparse.Namespace) -> int:
    changed = load_params(link, values)
    result(args, f"set {changed} of {len(values)} parameters from {args.file}",
           changed=changed, count=len(values))  # fmt: skip
    return EXIT_OK
