"""`quad-gcs param list|get|set|save|load`: the vehicle's parameters."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gcs.commands.common import (
    EXIT_OK,
    finite,
    result,
    with_link,
)
from gcs.link import Link
from gcs.params import (
    check_name,
    format_param_file,
    load_params,
    param_get,
    param_list,
    param_set,
    read_param_file,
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
        print(format_param_file(params), end="")
    return EXIT_OK


@with_link
def _param_get(link: Link, args: argparse.Namespace) -> int:
    value = param_get(link, vehicle_name(args.name))
    result(args, f"{value.name} {value.text}", name=value.name, value=value.value)
    return EXIT_OK


@with_link
def _param_set(link: Link, args: argparse.Namespace) -> int:
    value = param_set(link, vehicle_name(args.name), args.value)
    result(args, f"{value.name} {value.text}", name=value.name, value=value.value)
    return EXIT_OK


@with_link
def _param_save(link: Link, args: argparse.Namespace) -> int:
    params = param_list(link)
    Path(args.file).write_text(format_param_file(params), encoding="utf-8")
    result(args, f"saved {len(params)} parameters to {args.file}", count=len(params))
    return EXIT_OK


def _param_load(args: argparse.Namespace) -> int:
    values = read_param_file(args.file)  # refused before anything is sent
    return with_link(lambda link, a: _do_param_load(link, values, a))(args)


def _do_param_load(link: Link, values: dict[str, float], args: argparse.Namespace) -> int:
    changed = load_params(link, values)
    result(args, f"set {changed} of {len(values)} parameters from {args.file}",
           changed=changed, count=len(values))  # fmt: skip
    return EXIT_OK
