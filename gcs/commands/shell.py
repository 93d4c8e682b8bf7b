"""`quad-gcs shell` (and `quad-gcs` alone on a terminal): the interactive session (gcs/shell.py)."""

from __future__ import annotations

import argparse

from gcs.commands.common import open_link, warn_if_flying
from gcs.shell import run_session


def add_parsers(commands) -> None:
    """The `shell` command, on the subparsers of quad-gcs."""
    shell = commands.add_parser(
        "shell",
        help="an interactive session that keeps the link (and the heartbeat) open",
        description="An interactive session on one link: the same commands as quad-gcs "
        "(without the global options, which the session's are), readline history "
        "(~/.quad_gcs_history) and Tab completion. The ground-station heartbeat goes on "
        "between commands, so an armed vehicle's GCS failsafe stays quiet. exit, quit or "
        "Ctrl-D leaves.",
    )
    shell.set_defaults(handler=run_shell)


def run_shell(args: argparse.Namespace) -> int:
    from gcs import cli  # the parser and the error mapping of quad-gcs itself

    return run_session(
        args,
        parser=cli.build_parser(args.connect),
        run=cli.run,
        open_link=open_link,
        warn_if_flying=warn_if_flying,
    )
