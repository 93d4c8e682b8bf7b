"""`quad-gcs shell`: an interactive session on one link that stays open.

The one-shot commands open a link, act and exit; once they have exited nobody sends the
ground-station HEARTBEAT and an armed vehicle's GCS failsafe acts (FS_GCS_TIMEOUT). The
shell keeps the link: a keeper thread sends our HEARTBEAT once a second and reads the
vehicle's messages (printing its STATUSTEXTs) while the prompt waits; each line is parsed
by the same parser as `quad-gcs` (gcs/cli.py) and run by the same command handlers
(gcs/commands/), given the session's link (`args.session_link`), while the keeper pauses
(a command's own waits send the heartbeat meanwhile). Readline history is kept in
~/.quad_gcs_history; Tab completes commands, actions, options and file names.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import shlex
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from gcs.link import Link

SHELL_WORDS = ("help", "exit", "quit")
HISTORY_FILE = ".quad_gcs_history"
HISTORY_LENGTH = 1000


class Keeper(threading.Thread):
    """Services the link (our HEARTBEAT at 1 Hz, the vehicle's messages) between commands."""

    def __init__(self, link: Link, out: Callable[[str], None]) -> None:
        super().__init__(name="quad-gcs-keeper", daemon=True)
        self.link = link
        self.out = out
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._pausing = threading.Event()
        self._stopping = threading.Event()

    def run(self) -> None:
        while not self._stopping.is_set():
            if self._pausing.is_set():
                time.sleep(0.02)
                continue
            with self._lock:
                try:
                    msg = self.link.receive(time.monotonic() + 0.1)
                except (OSError, ValueError) as error:  # the socket closed or failed
                    self.error = error
                    return
            if msg is not None and msg.get_type() == "STATUSTEXT":
                self.out(f"vehicle: {msg.text}")

    @contextlib.contextmanager
    def paused(self):
        """The link to the caller alone for the duration."""
        self._pausing.set()
        with self._lock:
            try:
                yield
            finally:
                self._pausing.clear()

    def stop(self) -> None:
        self._stopping.set()
        self.join(timeout=2.0)


def subparsers_of(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def candidates(parser: argparse.ArgumentParser, words: list[str], text: str) -> list[str]:
    """What Tab may complete `text` to, after the complete `words` of the line."""
    current = parser
    depth = 0
    for word in words:
        sub = subparsers_of(current)
        if word in sub:
            current = sub[word]
            depth += 1
    sub = subparsers_of(current)
    options = [s for a in current._actions for s in a.option_strings if s.startswith("--")]
    if text.startswith("-"):
        return sorted(o for o in options if o.startswith(text))
    names = list(sub) + (list(SHELL_WORDS) if depth == 0 else [])
    matches = sorted(n for n in names if n.startswith(text))
    if matches or sub:
        return matches
    return sorted(p + ("/" if Path(p).is_dir() else "") for p in glob.glob(text + "*"))


def prompt(link: Link) -> str:
    mode = link.mode or "?"
    return f"quad-gcs {mode}{' armed' if link.armed else ''}> "


def _setup_readline(parser: argparse.ArgumentParser):
    try:
        import readline
    except ImportError:  # not on every platform: the shell works without it
        return None
    history = Path.home() / HISTORY_FILE
    with contextlib.suppress(OSError):
        readline.read_history_file(history)
    readline.set_history_length(HISTORY_LENGTH)

    def complete(text: str, state: int):
        before = readline.get_line_buffer()[: readline.get_begidx()]
        try:
            words = shlex.split(before)
        except ValueError:
            words = before.split()
        found = candidates(parser, words, text)
        return found[state] if state < len(found) else None

    readline.set_completer_delims(" \t\n")
    readline.set_completer(complete)
    readline.parse_and_bind("tab: complete")
    return history


def _printer(tty: bool, current_prompt: Callable[[], str]) -> Callable[[str], None]:
    """Print a line from the keeper thread without mangling the line being typed."""

    def out(text: str) -> None:
        if not tty:
            print(text, flush=True)
            return
        try:
            import readline

            typed = readline.get_line_buffer()
        except ImportError:
            typed = ""
        sys.stdout.write(f"\r\x1b[K{text}\n{current_prompt()}{typed}")
        sys.stdout.flush()

    return out


def run_session(
    args: argparse.Namespace,
    *,
    parser: argparse.ArgumentParser,
    run: Callable[[argparse.Namespace], int],
    open_link: Callable[[argparse.Namespace], Link],
    warn_if_flying: Callable[[Link], None],
) -> int:
    """The shell's loop; `run` maps a command's errors to exit codes (gcs.cli.run)."""
    link = open_link(args)
    args.session_link = link
    vehicle = link.wait_vehicle()
    print(
        f"quad-gcs shell: vehicle {vehicle.sysid} on {args.connect}; the link stays open and "
        "heartbeats while this runs. Tab completes, 'help' lists the commands, 'exit' or "
        "Ctrl-D leaves.",
        flush=True,
    )
    tty = sys.stdin.isatty() and sys.stdout.isatty()
    history = _setup_readline(parser) if tty else None
    keeper = Keeper(link, _printer(tty, lambda: prompt(link)))
    keeper.start()
    try:
        while True:
            try:
                line = input(prompt(link) if tty else "")
            except EOFError:
                print()
                break
            except KeyboardInterrupt:
                print()
                continue
            words = _split(line)
            if words is None or not words or words[0].startswith("#"):
                continue
            if words[0] in ("exit", "quit"):
                break
            if words[0] == "help":
                parser.print_help()
                continue
            if keeper.error is not None:
                print(f"quad-gcs: link failed: {keeper.error}", file=sys.stderr)
                return 3
            command = _parse(parser, words, args)
            if command is not None:
                with keeper.paused():
                    run(command)
    finally:
        keeper.stop()
        if history is not None:
            import readline

            with contextlib.suppress(OSError):
                readline.write_history_file(history)
        if keeper.error is None:
            warn_if_flying(link)
        link.close()
    return 0


def _split(line: str) -> list[str] | None:
    try:
        return shlex.split(line)
    except ValueError as error:
        print(f"quad-gcs: {error}", file=sys.stderr)
        return None


def _parse(
    parser: argparse.ArgumentParser, words: list[str], session: argparse.Namespace
) -> argparse.Namespace | None:
    """The command of one line, on the session's link; None after a usage error."""
    try:
        command = parser.parse_args(words)
    except SystemExit:  # argparse printed the usage error (or --help)
        return None
    if command.command in (None, "shell"):
        print("quad-gcs: already in the shell", file=sys.stderr)
        return None
    for name in ("connect", "sysid", "timeout", "key"):
        setattr(command, name, getattr(session, name))
    command.session_link = session.session_link
    return command
