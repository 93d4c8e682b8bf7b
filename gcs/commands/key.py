"""`quad-gcs key new`: MAVLink 2 signing keys (docs/SIGNING.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from core.signing import key_from_passphrase, new_key_file, write_key_file
from gcs.commands.common import (
    EXIT_OK,
    result,
)


def add_parsers(commands) -> None:
    """The `key` command(s), on the subparsers of quad-gcs."""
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
    result(args, f"wrote signing key {key.fingerprint} to {args.file} (mode 0600)",
           fingerprint=key.fingerprint, file=args.file)  # fmt: skip
    return EXIT_OK
