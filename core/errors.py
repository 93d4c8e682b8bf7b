"""The project's exceptions: one tree, each message carrying the offending values.

QuadError
 +-- GcsError: MissionFileError (a mission that cannot be used), LinkError (talking to a
 |   vehicle: LinkTimeout, VehicleRefused)
 +-- LogError: StorageError (writing a log), LogFileError (reading one: NotMcapError,
     TruncatedLogError, EmptyLogError)

The command lines map them to exit codes (README): bad input -> 2 (MissionFileError,
LogFileError), the vehicle refused -> 1, no vehicle or a timeout -> 3.
"""

from __future__ import annotations

import errno
from pathlib import Path


class QuadError(Exception):
    """Base of every error the project raises on purpose."""


class GcsError(QuadError):
    """Base of the errors of missions and of the link to a vehicle."""


class MissionFileError(GcsError, ValueError):
    """A mission that cannot be used: bad syntax, an unsupported command, a value out of range.

    `path`, `line` (1-based) and `field` say where; any of them is None when unknown
    (a mission built in code or downloaded from a vehicle has no file or line).
    """

    def __init__(
        self,
        reason: str,
        *,
        path: str | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.reason = reason
        self.path = path
        self.line = line
        self.field = field
        super().__init__(self._text())

    def _text(self) -> str:
        where = self.path if self.path is not None else "<mission>"
        if self.line is not None:
            where = f"{where}:{self.line}"
        field = f" field {self.field}:" if self.field is not None else ""
        return f"{where}:{field} {self.reason}"

    def located(self, *, path: str | None, line: int | None) -> MissionFileError:
        """The same error with the file and line filled in where they were unknown."""
        return MissionFileError(
            self.reason,
            path=self.path if self.path is not None else path,
            line=self.line if self.line is not None else line,
            field=self.field,
        )


class LinkError(GcsError):
    """Something went wrong talking to the vehicle."""


class LinkTimeout(LinkError, TimeoutError):
    """No vehicle, or the vehicle stopped answering within the allowed time and retries."""


class VehicleRefused(LinkError):
    """The vehicle answered, and the answer was no (a NACK, a failed mission transfer...)."""


# errno values that mean "no more room for this file"
STORAGE_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


class LogError(QuadError):
    """Base of the logs package's errors."""


class StorageError(LogError, OSError):
    """Writing a log file failed; ``full`` when the disk (or quota, or file size limit) is."""

    def __init__(self, path: Path, error: OSError) -> None:
        self.path = Path(path)
        self.full = error.errno in STORAGE_FULL_ERRNOS
        what = "storage full" if self.full else "cannot write"
        super().__init__(error.errno, f"{what} writing {self.path}: {error.strerror or error}")


class LogFileError(LogError, ValueError):
    """A file that cannot be read as a flight log."""

    def __init__(self, path: Path, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class NotMcapError(LogFileError):
    """The file does not start with the MCAP magic."""


class TruncatedLogError(LogFileError):
    """The file ends before its footer (a recorder killed mid-write, a partial copy)."""


class EmptyLogError(LogFileError):
    """The file is empty or holds no messages."""
