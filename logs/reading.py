"""Opening flight logs: checks that turn bad input into LogFileError, and a tolerant scan.

``check_mcap`` tells an MCAP file from anything else and a complete file from one that
ends early; ``scan_records`` reads records in order with mcap's streaming reader (no
summary needed) and stops cleanly where a truncated file stops making sense.
"""

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import zstandard
from mcap.exceptions import McapError
from mcap.records import McapRecord
from mcap.stream_reader import StreamReader

from core.errors import EmptyLogError, LogFileError, NotMcapError

MCAP_MAGIC = b"\x89MCAP0\r\n"
FOOTER_RECORD_BYTES = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, offsets, crc

# What the streaming reader raises where a file was cut short: a short read inside a
# record (struct, EndOfFile), a compressed chunk cut in two (zstd, lz4: RuntimeError), a
# CRC that no longer matches (ValueError) or a length read from garbage (McapError).
TAIL_ERRORS = (McapError, struct.error, zstandard.ZstdError, RuntimeError, ValueError)


@dataclass(frozen=True)
class McapCheck:
    size_bytes: int
    complete: bool  # ends with a footer and the magic


def check_mcap(path: Path) -> McapCheck:
    """Size and completeness of an MCAP file; LogFileError if it is missing, empty or not MCAP."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            size = f.seek(0, 2)
            tail = b""
            if size >= 2 * len(MCAP_MAGIC) + FOOTER_RECORD_BYTES:
                f.seek(size - len(MCAP_MAGIC))
                tail = f.read(len(MCAP_MAGIC))
    except FileNotFoundError:
        raise LogFileError(path, "no such file") from None
    except IsADirectoryError:
        raise LogFileError(path, "is a directory, not a log file") from None
    except OSError as error:
        raise LogFileError(path, f"cannot read ({error.strerror})") from None
    if size == 0:
        raise EmptyLogError(path, "empty file (0 bytes)")
    if head != MCAP_MAGIC[: len(head)] or len(head) < len(MCAP_MAGIC):
        raise NotMcapError(path, f"not an MCAP file (starts with {head[:8]!r})")
    return McapCheck(size_bytes=size, complete=tail == MCAP_MAGIC)


@dataclass
class ScanState:
    """Filled in by ``scan_records``: whether the file ended cleanly, and if not, why."""

    complete: bool = False
    error: str = ""


def scan_records(path: Path, state: ScanState) -> Iterator[McapRecord]:
    """Every record of ``path`` in file order (chunks opened), up to where it stops parsing.

    A truncated file's last, partial record is dropped and ``state.error`` says why;
    ``state.complete`` is set when the footer was reached.
    """
    with open(path, "rb") as f:
        records = StreamReader(f, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                state.complete = True
                return
            except TAIL_ERRORS as error:
                state.error = f"{type(error).__name__}: {error}".rstrip(": ")
                return
            yield record
