"""The exceptions of the logs package, each with the offending file or value."""

import errno
from pathlib import Path

# errno values that mean "no more room for this file"
STORAGE_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


class LogError(Exception):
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
