"""--version from the package metadata, transfer progress (a bar on a terminal, plain
lines otherwise), the fly status line redrawn in place, case-insensitive parameter names."""

from __future__ import annotations

import importlib
import io
import json
from importlib.metadata import version

import pytest

from gcs.commands.fly import _outputs
from gcs.commands.params import vehicle_name
from gcs.progress import Progress


@pytest.mark.parametrize(
    ("module", "prog"),
    [("gcs.cli", "quad-gcs"), ("sim.cli", "quad-sim"), ("logs.cli", "quad-logs"),
     ("sitl.cli", "quad-sitl"), ("companion.cli", "quad-companion")],
)  # fmt: skip
def test_version_comes_from_the_package_metadata(module, prog, capsys):
    with pytest.raises(SystemExit) as done:
        importlib.import_module(module).main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"{prog} {version('quadstack')}"


def test_progress_is_a_bar_on_a_terminal_and_a_few_lines_otherwise():
    tty = io.StringIO()
    bar = Progress("uploading", stream=tty, tty=True)
    for done in range(1, 11):
        bar(done, 10)
    assert tty.getvalue().count("\r") == 10 and tty.getvalue().endswith("] 10/10\n")
    assert "[" + "#" * 15 + "-" * 15 + "] 5/10" in tty.getvalue()
    plain = io.StringIO()
    lines = Progress("uploading", stream=plain, tty=False)
    for done in range(1, 101):
        lines(done, 100)
    assert plain.getvalue().splitlines() == [
        "uploading: 1/100 items", "uploading: 25/100 items", "uploading: 50/100 items",
        "uploading: 75/100 items", "uploading: 100/100 items",
    ]  # fmt: skip


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_fly_redraws_one_status_line_on_a_terminal():
    screen = _Terminal()
    outputs = _outputs(screen)
    outputs["status"]("item 1/4, 50 m to go")
    outputs["status"]("item 1/4, 45 m to go")
    outputs["out"]("vehicle: reached item 1")
    assert screen.getvalue() == (
        "\r\x1b[Kitem 1/4, 50 m to go\r\x1b[Kitem 1/4, 45 m to go\r\x1b[Kvehicle: reached item 1\n"
    )
    assert set(_outputs(io.StringIO())) == {"out"}  # not a terminal: plain lines


def test_parameter_names_are_case_insensitive():
    assert vehicle_name("wpnav_speed") == "WPNAV_SPEED"
    with pytest.raises(ValueError, match="16 printable"):
        vehicle_name("a" * 17)


def test_every_command_takes_json_and_errors_come_as_json_too(capsys):
    from gcs import cli
    from gcs.commands.common import EXIT_NO_VEHICLE

    parser = cli.build_parser()
    commands = (["arm"], ["takeoff", "10"], ["fly", "x.plan"], ["param", "get", "X"],
                ["mission", "upload", "x.plan"], ["mission", "clear"],
                ["key", "new", "k"])  # fmt: skip
    for argv in commands:
        assert parser.parse_args([*argv, "--json"]).json is True
    code = cli.main(["--connect", "udpout:127.0.0.1:9", "--timeout", "0.3", "arm", "--json"])
    assert code == EXIT_NO_VEHICLE
    document = json.loads(capsys.readouterr().out)
    assert document["ok"] is False and document["exit_code"] == EXIT_NO_VEHICLE
    assert "no vehicle heartbeat" in document["error"]
