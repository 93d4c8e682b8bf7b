"""The shell's parsing side: Tab completion from quad-gcs's own parser, the connection
from $QUAD_GCS_CONNECT, and no COMMAND off a terminal is a usage error."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gcs import cli
from gcs.shell import candidates


@pytest.fixture
def parser():
    return cli.build_parser()


def test_completion_offers_the_commands_then_their_actions_and_options(parser):
    assert candidates(parser, [], "mi") == ["mission"]
    assert {"arm", "takeoff", "shell", "exit", "help"} <= set(candidates(parser, [], ""))
    assert candidates(parser, ["mission"], "up") == ["upload"]
    assert candidates(parser, ["param"], "") == ["get", "list", "load", "save", "set", "show"]
    assert "--force" in candidates(parser, ["disarm"], "--f")
    assert candidates(parser, ["mission", "show"], "--ho") == ["--home"]


def test_completion_after_the_actions_is_file_names(parser, tmp_path, monkeypatch):
    (tmp_path / "survey.plan").write_text("{}")
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path)
    assert candidates(parser, ["mission", "upload"], "su") == ["sub/", "survey.plan"]


def test_the_connection_comes_from_quad_gcs_connect(monkeypatch):
    monkeypatch.setenv("QUAD_GCS_CONNECT", "udpout:127.0.0.1:14999")
    seen = {}
    monkeypatch.setattr(cli, "run", lambda args: seen.setdefault("connect", args.connect) and 0)
    cli.main(["status"])
    assert seen["connect"] == "udpout:127.0.0.1:14999"
    assert cli.build_parser().parse_args(["status"]).connect == cli.DEFAULT_CONNECT


def test_no_command_off_a_terminal_is_a_usage_error():
    done = subprocess.run([sys.executable, "-m", "gcs.cli"], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=30)  # fmt: skip
    assert done.returncode == 2
    assert "a COMMAND is required" in done.stderr


def test_help_lists_the_connection_forms_that_work(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for form in ("udpin:HOST:PORT", "udp://HOST:PORT", "udpout:HOST:PORT", "tcp:HOST:PORT",
                 "serial:DEVICE[:BAUD]", "QUAD_GCS_CONNECT"):  # fmt: skip
        assert form in out
