"""``quad-logs info``: what a flight log holds, from its summary section when it has one.

With a summary (every file the recorder finished) the counts come from the statistics
record and the per-message times from the message indexes, without decompressing a
single chunk. Files without a summary are scanned.
"""

import struct
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Header, Message, Metadata, Schema

from core.errors import EmptyLogError, LogFileError, TruncatedLogError
from logs.reading import ScanState, check_mcap, scan_records

GAP_FACTOR = 5.0  # a gap is an interval longer than GAP_FACTOR median intervals ...
GAP_MIN_S = 0.1  # ... and longer than this


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    schema_name: str
    message_encoding: str
    message_count: int
    first_ns: int
    last_ns: int
    rate_hz: float | None  # None with fewer than two messages
    max_gap_s: float | None
    gaps: int  # intervals longer than max(GAP_FACTOR * median interval, GAP_MIN_S)


@dataclass(frozen=True)
class LogInfo:
    path: Path
    size_bytes: int
    has_summary: bool
    library: str
    profile: str
    start_ns: int
    end_ns: int
    message_count: int
    chunk_count: int
    compression: tuple[str, ...]
    channels: tuple[ChannelInfo, ...]
    metadata: tuple[tuple[str, dict[str, str]], ...]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9


def _channel_info(channel: Channel, schema_name: str, times_ns: np.ndarray) -> ChannelInfo:
    times_ns = np.sort(times_ns)
    rate_hz = max_gap_s = None
    gaps = 0
    if times_ns.size >= 2:
        intervals_s = np.diff(times_ns) / 1e9
        span_s = (times_ns[-1] - times_ns[0]) / 1e9
        rate_hz = (times_ns.size - 1) / span_s if span_s > 0 else None
        max_gap_s = float(intervals_s.max())
        threshold_s = max(GAP_FACTOR * float(np.median(intervals_s)), GAP_MIN_S)
        gaps = int(np.count_nonzero(intervals_s > threshold_s))
    return ChannelInfo(
        topic=channel.topic,
        schema_name=schema_name,
        message_encoding=channel.message_encoding,
        message_count=int(times_ns.size),
        first_ns=int(times_ns[0]) if times_ns.size else 0,
        last_ns=int(times_ns[-1]) if times_ns.size else 0,
        rate_hz=rate_hz,
        max_gap_s=max_gap_s,
        gaps=gaps,
    )


def _index_times(f, chunk_indexes) -> dict[int, list[np.ndarray]] | None:
    """Per channel, the log times in the message indexes after each chunk (None if absent)."""
    times: dict[int, list[np.ndarray]] = {}
    for chunk_index in chunk_indexes:
        if chunk_index.message_index_length == 0:
            return None
        f.seek(chunk_index.chunk_start_offset + chunk_index.chunk_length)
        block = f.read(chunk_index.message_index_length)
        pos = 0
        while pos + 9 <= len(block):
            opcode, length = struct.unpack_from("<BQ", block, pos)
            if opcode == Opcode.MESSAGE_INDEX:
                # channel_id u16, then records: u32 byte length, (log_time u64, offset u64)*
                channel_id, records_bytes = struct.unpack_from("<HI", block, pos + 9)
                entries = np.frombuffer(
                    block, dtype="<u8", count=records_bytes // 8, offset=pos + 15
                ).reshape(-1, 2)
                times.setdefault(channel_id, []).append(entries[:, 0])
            pos += 9 + length
    return times


def _from_summary(path: Path, size_bytes: int) -> LogInfo | None:
    with open(path, "rb") as f:
        reader = SeekingReader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return None
        times = _index_times(f, summary.chunk_indexes)
        if times is None:
            return None
        header = reader.get_header()
        metadata = tuple((m.name, dict(m.metadata)) for m in reader.iter_metadata())
    channels = []
    for channel_id, channel in sorted(summary.channels.items()):
        schema = summary.schemas.get(channel.schema_id)
        schema_name = schema.name if schema else channel.metadata.get("schema", "")
        parts = times.get(channel_id, [])
        channel_times = np.concatenate(parts) if parts else np.zeros(0, dtype=np.uint64)
        channels.append(_channel_info(channel, schema_name, channel_times))
    statistics = summary.statistics
    return LogInfo(
        path=path,
        size_bytes=size_bytes,
        has_summary=True,
        library=header.library,
        profile=header.profile,
        start_ns=statistics.message_start_time,
        end_ns=statistics.message_end_time,
        message_count=statistics.message_count,
        chunk_count=statistics.chunk_count,
        compression=tuple(sorted({c.compression or "none" for c in summary.chunk_indexes})),
        channels=tuple(channels),
        metadata=metadata,
    )


def _from_scan(path: Path, size_bytes: int) -> LogInfo:
    state = ScanState()
    header = Header(profile="", library="")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    times: dict[int, list[int]] = {}
    metadata: list[tuple[str, dict[str, str]]] = []
    for record in scan_records(path, state):
        if isinstance(record, Message):
            times.setdefault(record.channel_id, []).append(record.log_time)
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
        elif isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Metadata):
            metadata.append((record.name, dict(record.metadata)))
        elif isinstance(record, Header):
            header = record
    if not state.complete:
        count = sum(len(t) for t in times.values())
        raise TruncatedLogError(
            path,
            f"truncated: it ends before its footer ({state.error}; {count} messages readable);"
            " `quad-logs recover` rewrites what is readable",
        )
    infos = []
    for channel_id, channel in sorted(channels.items()):
        schema = schemas.get(channel.schema_id)
        schema_name = schema.name if schema else channel.metadata.get("schema", "")
        channel_times = np.asarray(times.get(channel_id, []), dtype=np.uint64)
        infos.append(_channel_info(channel, schema_name, channel_times))
    all_times = [t for ts in times.values() for t in ts]
    return LogInfo(
        path=path,
        size_bytes=size_bytes,
        has_summary=False,
        library=header.library,
        profile=header.profile,
        start_ns=min(all_times, default=0),
        end_ns=max(all_times, default=0),
        message_count=len(all_times),
        chunk_count=0,
        compression=(),
        channels=tuple(infos),
        metadata=tuple(metadata),
    )


def read_info(path: Path) -> LogInfo:
    """Describe the log at ``path``; LogFileError (with the reason) for anything unusable:
    a missing, empty, non-MCAP or truncated file, or one with no messages."""
    path = Path(path)
    check = check_mcap(path)
    if not check.complete:
        _from_scan(path, check.size_bytes)  # raises TruncatedLogError with what is readable
    try:
        info = _from_summary(path, check.size_bytes)
    except (McapError, struct.error, ValueError) as error:
        raise LogFileError(path, f"unreadable summary section ({error})") from None
    if info is None:
        info = _from_scan(path, check.size_bytes)
    if info.message_count == 0:
        raise EmptyLogError(path, "a valid MCAP file with no messages")
    return info


def _utc(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")


def format_info(info: LogInfo) -> str:
    """The human-readable report."""
    compression = ", ".join(info.compression) or "-"
    summary = (
        f"summary, {info.chunk_count} chunks, {compression}"
        if info.has_summary
        else "no summary (scanned)"
    )
    lines = [
        f"file      {info.path} ({info.size_bytes / 1e6:.2f} MB, {summary})",
        f"library   {info.library or '-'}",
        f"start     {_utc(info.start_ns)}",
        f"end       {_utc(info.end_ns)}",
        f"duration  {info.duration_s:.3f} s",
        f"messages  {info.message_count}",
        "",
    ]
    width = max([len(c.topic) for c in info.channels] + [5])
    swidth = max([len(c.schema_name) for c in info.channels] + [6])
    row = f"{{:<{width}}}  {{:<{swidth}}}  {{:>8}}  {{:>9}}  {{:>9}}  {{:>5}}"
    lines.append(row.format("topic", "schema", "count", "rate_hz", "max_gap_s", "gaps"))
    for c in info.channels:
        rate = f"{c.rate_hz:.2f}" if c.rate_hz is not None else "-"
        gap = f"{c.max_gap_s:.3f}" if c.max_gap_s is not None else "-"
        lines.append(row.format(c.topic, c.schema_name, c.message_count, rate, gap, c.gaps))
    lines.append("")
    lines.append("metadata" if info.metadata else "metadata  none")
    for name, values in info.metadata:
        lines.append(f"  {name}")
        for key, value in sorted(values.items()):
            lines.append(f"    {key} = {value}")
    return "\n".join(lines)


def info_dict(info: LogInfo) -> dict:
    """The report as plain JSON-ready data (``quad-logs info --json``)."""
    data = asdict(info)
    data["path"] = str(info.path)
    data["duration_s"] = info.duration_s
    data["metadata"] = [{"name": name, "values": values} for name, values in info.metadata]
    return data
