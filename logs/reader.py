"""Reading an MCAP flight log into a ``FlightLog`` (``logs.flight_log``), one scan of the file.

    log = read_log("flight.mcap")                       # every channel
    log = read_log(path, topics=["truth", "estimate/attitude"], partial=True)
    att = log.topic("estimate/attitude")
    att.t_s, att["euler_deg"]                           # (N,), (N, 3)
    truth_deg = interp_angle_deg(att.t_s, log.topic("truth").t_s, log.topic("truth")["euler_deg"])
    error_deg = angle_error_deg(att["euler_deg"], truth_deg)

Topics are the key's last part (``quad/<vehicle>/sensors/imu`` -> ``sensors/imu``); other
channels (``foxglove/...``, ``mavlink`` written by ``quad-logs convert``) keep their
channel name. Times: ``time_us`` is each message's own field (the publisher's clock:
simulation time for the simulator, sensor time for the companion, so the two agree) and
``t_s`` is seconds since the earliest ``time_us`` in the file, the same origin for every
topic. Messages are sorted by ``time_us`` within a topic.

Fields become arrays: numbers (float; null as NaN), fixed-length number lists (N, k),
variable-length lists (N, max k) padded with NaN, booleans (bool), strings and objects
(object arrays). The simulator and companion write ``alt_m`` where the schema says
``alt_msl_m``; ``data["alt_msl_m"]`` finds either (``fields`` has what was written).

A file without a summary section is read by streaming (no index needed). A file that
ends before its footer (a recorder killed mid-write, a partial copy) raises
``TruncatedLogError`` unless ``partial=True``, which returns every complete record up to
the cut, with ``complete`` False and ``stopped_at`` saying why.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Metadata, Schema

from core.errors import EmptyLogError, TruncatedLogError
from logs.flight_log import FlightLog, TopicData, topic_of_channel
from logs.reading import MCAP_MAGIC, check_mcap

__all__ = ["read_log"]

_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length


@dataclass
class _Channel:
    topic: str
    vehicle_id: str | None
    schema: str
    wanted: bool
    data: list[bytes] = field(default_factory=list)
    decode: Callable[[bytes], dict] | None = None  # a protobuf channel's decoder
    log_time_ns: list[int] = field(default_factory=list)
    publish_time_ns: list[int] = field(default_factory=list)
    first: bytes | None = None  # the first message of a channel not decoded


class _Scan:
    """Walks the file's records with a tight loop (mcap's streaming reader builds an
    object per record and parses every message index: several times slower). Chunks are
    opened and their messages sliced out; the summary section is not needed."""

    def __init__(self, wanted: Callable[[str], bool]) -> None:
        self.wanted = wanted
        self.schemas: dict[int, str] = {}
        self.schema_records: dict[int, Schema] = {}
        self.channels: dict[int, _Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.message_count = 0

    def channel(self, body: bytes) -> None:
        record = Channel.read(ReadDataStream(io.BytesIO(body)))
        if record.id in self.channels:
            return
        schema = self.schemas.get(record.schema_id) or record.metadata.get("schema", "")
        vehicle, topic = topic_of_channel(record.topic)
        channel = _Channel(topic, vehicle, schema, self.wanted(topic))
        schema_record = self.schema_records.get(record.schema_id)
        if record.message_encoding == "protobuf" and schema_record is not None:
            channel.decode = _protobuf_decoder(schema_record)
        self.channels[record.id] = channel

    def schema(self, body: bytes) -> None:
        record = Schema.read(ReadDataStream(io.BytesIO(body)))
        self.schemas.setdefault(record.id, record.name)
        self.schema_records.setdefault(record.id, record)

    def records(self, data, *, top_level: bool) -> bool:
        """Handle the records in ``data``; True when the footer was met (top level)."""
        view = memoryview(data)
        end = len(data)
        offset = 0
        head_size, msg_size = _RECORD_HEAD.size, _MESSAGE_HEAD.size
        channels = self.channels
        while offset < end:
            if offset + head_size > end:
                raise _Cut(f"a record header cut at byte {offset}")
            opcode, length = _RECORD_HEAD.unpack_from(data, offset)
            body = offset + head_size
            offset = body + length
            if offset > end:
                raise _Cut(f"a record (opcode {opcode:#04x}) of {length} bytes cut short")
            if opcode == Opcode.MESSAGE:
                channel_id, _, log_time, publish_time = _MESSAGE_HEAD.unpack_from(data, body)
                self.message_count += 1
                channel = channels.get(channel_id)
                if channel is not None:
                    if channel.wanted:
                        channel.data.append(bytes(view[body + msg_size : offset]))
                        channel.log_time_ns.append(log_time)
                        channel.publish_time_ns.append(publish_time)
                    elif channel.first is None:
                        channel.first = bytes(view[body + msg_size : offset])
            elif opcode == Opcode.CHANNEL:
                self.channel(bytes(view[body:offset]))
            elif opcode == Opcode.SCHEMA:
                self.schema(bytes(view[body:offset]))
            elif top_level and opcode == Opcode.CHUNK:
                self.chunk(view[body:offset])
            elif top_level and opcode == Opcode.METADATA:
                record = Metadata.read(ReadDataStream(io.BytesIO(bytes(view[body:offset]))))
                self.metadata[record.name] = dict(record.metadata)
            elif top_level and opcode == Opcode.FOOTER:
                return True
        return False

    def chunk(self, body: memoryview) -> None:
        _, _, size, crc, name_len = _CHUNK_HEAD.unpack_from(body, 0)
        at = _CHUNK_HEAD.size
        compression = bytes(body[at : at + name_len]).decode()
        (data_len,) = struct.unpack_from("<Q", body, at + name_len)
        compressed = body[at + name_len + 8 : at + name_len + 8 + data_len]
        if compression == "zstd":
            data = zstandard.ZstdDecompressor().decompress(compressed, max_output_size=size)
        elif compression == "lz4":
            data = lz4.frame.decompress(compressed)
        elif compression == "":
            data = bytes(compressed)
        else:
            raise ValueError(f"unsupported chunk compression {compression!r}")
        if crc and zlib.crc32(data) != crc:
            raise ValueError(f"a chunk's CRC does not match ({zlib.crc32(data):#x} != {crc:#x})")
        self.records(data, top_level=False)


class _Cut(Exception):
    """The data ends inside a record."""


_CHUNK_HEAD = struct.Struct("<QQQII")  # start time, end time, size, crc, compression length
_READ_BLOCK = 8 << 20
_TAIL_ERRORS = (_Cut, ValueError, struct.error, zstandard.ZstdError, RuntimeError, EOFError)


def _scan_file(path: Path, scan: _Scan, size: int, progress) -> tuple[bool, str]:
    """Feed ``scan`` with the file's records, a block at a time; (complete, stopped_at)."""
    with open(path, "rb") as f:
        f.read(len(MCAP_MAGIC))  # checked by check_mcap
        pending = b""
        done = len(MCAP_MAGIC)
        while True:
            block = f.read(_READ_BLOCK)
            done += len(block)
            buffer = pending + block if pending else block
            # hand over whole records only; a record cut by the block waits for the next
            offset, end = 0, len(buffer)
            while offset + _RECORD_HEAD.size <= end:
                _, length = _RECORD_HEAD.unpack_from(buffer, offset)
                if offset + _RECORD_HEAD.size + length > end:
                    break
                offset += _RECORD_HEAD.size + length
            try:
                if scan.records(memoryview(buffer)[:offset], top_level=True):
                    return True, ""
            except _TAIL_ERRORS as error:
                return False, f"{type(error).__name__}: {error}".rstrip(": ")
            pending = buffer[offset:]
            if len(pending) >= _RECORD_HEAD.size:
                opcode, length = _RECORD_HEAD.unpack_from(pending, 0)
                if length > size - (done - len(pending)):
                    return False, (
                        f"a record (opcode {opcode:#04x}) of {length} bytes runs past the end "
                        f"of the file at byte {done - len(pending)}"
                    )
            if progress is not None:
                progress(done, size)
            if not block:
                what = f"{len(pending)} bytes of a cut record" if pending else "no footer"
                return False, f"the file ends before its footer ({what})"


def _protobuf_decoder(schema: Schema) -> Callable[[bytes], dict] | None:
    """A decoder of one protobuf schema (a FileDescriptorSet, as the foxglove-sdk's are)
    into plain dicts with the proto field names; None if the schema does not load."""
    from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
    from google.protobuf.message import DecodeError

    try:
        files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        pool = descriptor_pool.DescriptorPool()
        for file in files.file:
            pool.Add(file)
        message_class = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    except (TypeError, KeyError, ValueError, AttributeError):
        return None

    def decode(data: bytes) -> dict | None:
        try:
            message = message_class.FromString(data)
        except DecodeError:
            return None
        return json_format.MessageToDict(
            message, preserving_proto_field_name=True, always_print_fields_with_no_presence=True
        )

    return decode


def _decode(channel: _Channel) -> list[dict | None]:
    """The channel's messages as dicts (None for one that is not an object): JSON in one
    json.loads when they are all well formed; protobuf through the schema, with the log
    time as ``time_us``."""
    if channel.decode is not None:
        out: list[dict | None] = []
        for data, log_ns in zip(channel.data, channel.log_time_ns, strict=True):
            message = channel.decode(data)
            if message is not None:
                message["time_us"] = int(log_ns) // 1000
            out.append(message)
        return out
    try:
        messages = json.loads(b"[" + b",".join(channel.data) + b"]")
        if len(messages) == len(channel.data):
            return [m if isinstance(m, dict) else None for m in messages]
    except (UnicodeDecodeError, json.JSONDecodeError):
        pass
    out = []
    for data in channel.data:
        try:
            message = json.loads(data)
        except (UnicodeDecodeError, json.JSONDecodeError):
            message = None
        out.append(message if isinstance(message, dict) else None)
    return out


def _column(values: list) -> np.ndarray:
    """A field's values as one array (see the module docstring for the rules)."""
    first = next((v for v in values if v is not None), None)
    n = len(values)
    if first is None:
        return np.full(n, np.nan)
    if isinstance(first, bool):
        if all(isinstance(v, bool) for v in values):
            return np.array(values, dtype=bool)
        return np.array(values, dtype=object)
    if isinstance(first, int | float):
        try:
            return np.array(values, dtype=float)  # None becomes NaN
        except (TypeError, ValueError):
            return np.array(values, dtype=object)
    if isinstance(first, list):
        try:
            out = np.array(values, dtype=float)  # the common case: all the same length
            if out.ndim == 2:
                return out
        except (TypeError, ValueError):
            pass
        width = max((len(v) for v in values if isinstance(v, list)), default=0)
        out = np.full((n, width), np.nan)
        for i, v in enumerate(values):
            if isinstance(v, list) and v:
                try:
                    out[i, : len(v)] = np.array(v, dtype=float)
                except (TypeError, ValueError):
                    return np.array(values, dtype=object)
        return out
    return np.array(values, dtype=object)


def _arrays(channel: _Channel) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict, int]:
    messages = _decode(channel)
    log_ns = np.array(channel.log_time_ns, dtype=np.int64)
    pub_ns = np.array(channel.publish_time_ns, dtype=np.int64)
    keep = [i for i, m in enumerate(messages) if m is not None and _time_ok(m.get("time_us"))]
    bad = len(messages) - len(keep)
    if bad:
        messages = [messages[i] for i in keep]
        log_ns, pub_ns = log_ns[keep], pub_ns[keep]
    time_us = np.array([m["time_us"] for m in messages], dtype=np.int64)
    order = np.argsort(time_us, kind="stable")
    sorted_already = bool(np.all(order == np.arange(len(order))))
    names = dict.fromkeys(messages[0] if messages else ())
    names.update(dict.fromkeys(sorted(set().union(*messages) - names.keys())))
    names.pop("time_us", None)
    names.pop("schema", None)
    fields: dict[str, np.ndarray] = {}
    for name in names:
        column = _column([m.get(name) for m in messages])
        fields[name] = column if sorted_already else column[order]
    if not sorted_already:
        time_us, log_ns, pub_ns = time_us[order], log_ns[order], pub_ns[order]
    return time_us, log_ns, pub_ns, fields, bad


def _first_time_us(data: bytes) -> int | None:
    try:
        value = json.loads(data).get("time_us")
    except (UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return None
    return value if _time_ok(value) else None


def _time_ok(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def read_log(
    path: Path | str,
    *,
    topics: Iterable[str] | None = None,
    partial: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> FlightLog:
    """Read ``path`` into a FlightLog.

    topics: the topics to decode (``"truth"``, ``"sensors/imu"``, a channel name); None
        decodes every channel. Topics asked for but absent are simply not in the result.
    partial: accept a file that ends before its footer (see the module docstring).
    progress: called as ``progress(bytes_read, file_size)`` while reading.

    LogFileError (NotMcapError, EmptyLogError, TruncatedLogError) for a missing, non-MCAP,
    empty or (unless ``partial``) truncated file, each naming the file and the reason.
    """
    path = Path(path)
    check = check_mcap(path)
    wanted_set = None if topics is None else set(topics)

    def wanted(topic: str) -> bool:
        return wanted_set is None or topic in wanted_set

    scan = _Scan(wanted)
    complete, stopped_at = _scan_file(path, scan, check.size_bytes, progress)
    if not complete and not partial:
        raise TruncatedLogError(
            path,
            f"truncated: it ends before its footer ({stopped_at or 'no footer'}; "
            f"{scan.message_count} messages readable); `quad-logs recover` rewrites what "
            "is readable, --partial reviews it as it is",
        )
    if scan.message_count == 0:
        raise EmptyLogError(path, "no messages" + ("" if complete else f" ({stopped_at})"))
    return _build(path, scan, complete, stopped_at)


def _build(path: Path, scan: _Scan, complete: bool, stopped_at: str) -> FlightLog:
    merged: dict[str, list[_Channel]] = {}
    vehicles = []
    for channel in scan.channels.values():
        if channel.vehicle_id is not None:
            vehicles.append(channel.vehicle_id)
        if channel.wanted and channel.data:
            merged.setdefault(channel.topic, []).append(channel)
    raw: dict[str, tuple] = {}
    undecodable = 0
    for topic, channels in merged.items():
        if len(channels) > 1:  # the same key under two schemas: one topic
            joined = _Channel(topic, channels[0].vehicle_id, channels[0].schema, True)
            for c in channels:
                joined.data += c.data
                joined.log_time_ns += c.log_time_ns
                joined.publish_time_ns += c.publish_time_ns
            channels = [joined]
        time_us, log_ns, pub_ns, fields, bad = _arrays(channels[0])
        undecodable += bad
        raw[topic] = (channels[0].schema, time_us, log_ns, pub_ns, fields)
    starts = [int(v[1][0]) for v in raw.values() if len(v[1])]
    for channel in scan.channels.values():  # the same origin whatever topics were asked
        if channel.first is not None and channel.vehicle_id is not None:
            first = _first_time_us(channel.first)
            if first is not None:
                starts.append(first)
    t0_us = min(starts, default=0)
    topics = {
        topic: TopicData(
            name=topic,
            schema=schema,
            time_us=time_us,
            t_s=(time_us - t0_us) / 1e6,
            log_time_ns=log_ns,
            fields=MappingProxyType(fields),
            publish_time_ns=pub_ns,
        )
        for topic, (schema, time_us, log_ns, pub_ns, fields) in sorted(raw.items())
    }
    vehicle_id = max(set(vehicles), key=vehicles.count) if vehicles else None
    return FlightLog(
        path=path,
        vehicle_id=vehicle_id,
        topics=MappingProxyType(topics),
        metadata=MappingProxyType({k: MappingProxyType(v) for k, v in scan.metadata.items()}),
        t0_us=t0_us,
        complete=complete,
        stopped_at=stopped_at,
        message_count=scan.message_count,
        undecodable=undecodable,
        channels=tuple(sorted({c.topic for c in scan.channels.values()})),
    )
