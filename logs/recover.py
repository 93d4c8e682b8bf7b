"""``quad-logs recover``: rewrite what is readable of a log into a complete MCAP file.

A recorder killed mid-write leaves a file without its summary and footer, possibly
ending inside a record. Everything before the first record that does not parse is kept
(schemas, channels, messages with their times, metadata, attachments) and written to a
new file with a summary section; the partial last chunk is lost.
"""

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from core.errors import EmptyLogError, LogFileError, StorageError
from logs.reading import ScanState, check_mcap, scan_records


@dataclass(frozen=True)
class RecoverResult:
    source: Path
    output: Path
    message_count: int
    channel_count: int
    metadata_count: int
    source_complete: bool  # the source already had its footer
    stopped_at: str  # why reading stopped early ("" if it did not)


def default_output(source: Path) -> Path:
    return source.with_name(f"{source.stem}.recovered.mcap")


def recover(source: Path, output: Path | None = None) -> RecoverResult:
    """Copy the readable records of ``source`` to ``output`` (default
    ``<stem>.recovered.mcap``) as a complete file. LogFileError if ``source`` is not an
    MCAP file or holds no readable message; StorageError if ``output`` cannot be written."""
    source = Path(source)
    output = default_output(source) if output is None else Path(output)
    if output.resolve() == source.resolve():
        raise LogFileError(source, "recover writes a new file; give another --out")
    check_mcap(source)
    state = ScanState()
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    messages = metadata_count = 0
    try:
        with open(output, "wb") as stream:
            writer = Writer(stream, compression=CompressionType.ZSTD)
            started = False
            for record in scan_records(source, state):
                if isinstance(record, Header):
                    writer.start(profile=record.profile, library=record.library)
                    started = True
                    continue
                if not started:
                    writer.start()
                    started = True
                if isinstance(record, Message):
                    channel_id = channel_ids.get(record.channel_id)
                    if channel_id is None:
                        continue  # a message before its channel: not a valid file anyway
                    writer.add_message(
                        channel_id=channel_id,
                        log_time=record.log_time,
                        data=record.data,
                        publish_time=record.publish_time,
                        sequence=record.sequence,
                    )
                    messages += 1
                elif isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(
                        name=record.name, encoding=record.encoding, data=record.data
                    )
                elif isinstance(record, Channel) and record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        topic=record.topic,
                        message_encoding=record.message_encoding,
                        schema_id=schema_ids.get(record.schema_id, 0),
                        metadata=dict(record.metadata),
                    )
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                    metadata_count += 1
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        create_time=record.create_time,
                        log_time=record.log_time,
                        name=record.name,
                        media_type=record.media_type,
                        data=record.data,
                    )
            if not started:
                writer.start()
            writer.finish()
    except OSError as error:
        raise StorageError(output, error) from error
    if messages == 0:
        output.unlink(missing_ok=True)
        why = f" ({state.error})" if state.error else ""
        raise EmptyLogError(source, f"no readable messages{why}")
    return RecoverResult(
        source=source,
        output=output,
        message_count=messages,
        channel_count=len(channel_ids),
        metadata_count=metadata_count,
        source_complete=state.complete,
        stopped_at=state.error,
    )
