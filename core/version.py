"""The package version, from its installed metadata, for every application's --version."""

from __future__ import annotations

import argparse
from importlib.metadata import PackageNotFoundError, version


def package_version() -> str:
    try:
        return version("quadstack")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def add_version_option(parser: argparse.ArgumentParser) -> None:
    """`--version`: 'PROG VERSION' (importlib.metadata), then exit 0."""
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
