"""One MCAP flight log being written: channels, schemas, metadata, periodic flushes."""

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from core.errors import StorageError

COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


@dataclass(frozen=True)
class SchemaSpec:
    """A schema to register: its name and text (empty: schemaless JSON), the schema's
    encoding and that of its channels' messages (JSON Schema and JSON unless given, e.g.
    protobuf for the foxglove-sdk's schemas)."""

    name: str
    data: bytes
    encoding: str = SchemaEncoding.JSONSchema
    message_encoding: str = MessageEncoding.JSON


def foxglove_spec(name: str) -> SchemaSpec:
    """The foxglove-sdk's schema (protobuf) of a derived ``foxglove/*`` channel."""
    from logs.foxglove import foxglove_schema

    schema = foxglove_schema(name)
    return SchemaSpec(name=schema.name, data=schema.data, encoding=schema.encoding,
                      message_encoding=schema.encoding)  # fmt: skip


@dataclass(frozen=True)
class FlightFileSummary:
    path: Path
    vehicle_id: str
    message_count: int
    channel_count: int
    complete: bool  # finished with a summary section (False after a write error)


def metadata_strings(values: Mapping[str, object], prefix: str = "") -> dict[str, str]:
    """MCAP metadata is str -> str: nested mappings become dotted keys, others JSON text."""
    result: dict[str, str] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            result.update(metadata_strings(value, prefix=f"{name}."))
        elif isinstance(value, str):
            result[name] = value
        else:
            result[name] = json.dumps(value)
    return result


class FlightFile:
    """An MCAP file for one vehicle's flight, chunked and compressed, one channel per key.

    Every write error is raised as StorageError; the file is then abandoned (closed
    without a summary, still readable by a streaming reader or ``quad-logs recover``).
    """

    def __init__(
        self,
        *,
        path: Path,
        vehicle_id: str,
        chunk_size_bytes: int = 1 << 20,
        compression: str = "zstd",
        library: str = "quadstack",
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression {compression!r} is not one of {sorted(COMPRESSIONS)}")
        self.path = Path(path)
        self.vehicle_id = vehicle_id
        self.message_count = 0
        self.last_log_time_ns: int | None = None
        self.last_publish_time_ns: int | None = None  # the wall clock of the last write
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._sequence: dict[int, int] = {}
        self._broken = False
        self._closed = False
        self._complete = False
        try:
            self._stream = open(self.path, "xb")  # noqa: SIM115 (closed in close())
        except OSError as error:
            raise StorageError(self.path, error) from error
        self._writer = Writer(
            self._stream,
            chunk_size=chunk_size_bytes,
            compression=COMPRESSIONS[compression],
        )
        self._guard(lambda: self._writer.start(library=f"{library}; {LIBRARY_IDENTIFIER}"))

    def _guard(self, action):
        if self._broken or self._closed:
            raise StorageError(self.path, OSError(0, "file already closed"))
        try:
            return action()
        except OSError as error:
            self._broken = True
            raise StorageError(self.path, error) from error

    def _channel(self, topic: str, schema: SchemaSpec | None) -> int:
        key = (topic, schema.name if schema else "")
        channel_id = self._channels.get(key)
        if channel_id is not None:
            return channel_id
        schema_id = 0
        if schema is not None and schema.data:
            schema_id = self._schemas.get(schema.name, 0)
            if not schema_id:
                schema_id = self._guard(
                    lambda: self._writer.register_schema(
                        name=schema.name, encoding=schema.encoding, data=schema.data
                    )
                )
                self._schemas[schema.name] = schema_id
        metadata = {"schema": schema.name} if schema is not None and not schema_id else {}
        channel_id = self._guard(
            lambda: self._writer.register_channel(
                topic=topic,
                message_encoding=schema.message_encoding if schema else MessageEncoding.JSON,
                schema_id=schema_id,
                metadata=metadata,
            )
        )
        self._channels[key] = channel_id
        return channel_id

    def write(
        self,
        topic: str,
        schema: SchemaSpec | None,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Add one message on channel ``topic`` with ``schema`` (registered once): log time
        the sample's own time, publish time the wall clock (default: the log time)."""
        publish_time_ns = log_time_ns if publish_time_ns is None else publish_time_ns
        channel_id = self._channel(topic, schema)
        sequence = self._sequence.get(channel_id, 0)
        self._sequence[channel_id] = sequence + 1
        self._guard(
            lambda: self._writer.add_message(
                channel_id=channel_id,
                log_time=log_time_ns,
                data=data,
                publish_time=publish_time_ns,
                sequence=sequence,
            )
        )
        self.message_count += 1
        self.last_log_time_ns = log_time_ns
        self.last_publish_time_ns = publish_time_ns

    def add_metadata(self, name: str, values: Mapping[str, object]) -> None:
        self._guard(lambda: self._writer.add_metadata(name, metadata_strings(values)))

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (survives a kill -9)."""
        self._guard(self._writer.flush)

    def close(self) -> FlightFileSummary:
        """Finish the file (summary section) and close it; after a write error just close."""
        if self._closed:
            return self.summary()
        self._closed = True
        try:
            if not self._broken:
                self._writer.finish()
                self._complete = True
        except OSError as error:
            self._broken = True
            raise StorageError(self.path, error) from error
        finally:
            try:
                self._stream.close()
            except OSError:
                # the buffered tail is lost; the error that caused it was raised already
                self._complete = False
        return self.summary()

    def summary(self) -> FlightFileSummary:
        return FlightFileSummary(
            path=self.path,
            vehicle_id=self.vehicle_id,
            message_count=self.message_count,
            channel_count=len(self._channels),
            complete=self._complete,
        )
