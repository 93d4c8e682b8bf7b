"""The ground station's exceptions: one tree, each message carrying the offending values.

`quad-gcs` maps them to exit codes (see `gcs.cli`):
MissionFileError -> 2 (bad input), VehicleRefused -> 1, LinkTimeout -> 3.
"""

from __future__ import annotations


class GcsError(Exception):
    """Base of every error the ground station raises on purpose."""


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
