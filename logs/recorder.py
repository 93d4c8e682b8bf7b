"""The flight recorder: subscribes to ``quad/**`` and writes one MCAP file per flight.

Each vehicle gets its own file, ``<vehicle>_<UTC start>.mcap``; a vehicle silent for
``split_after_silence_s`` has its file finished, and its next message starts a new flight.
Every bus key becomes a channel (JSON messages, with the topic's JSON Schema), ``meta``
messages also become MCAP metadata records, and Foxglove-ready messages are derived
where a well-known schema fits (``logs.foxglove``).

Times: a message's MCAP log time is the sample's own ``time_us`` (simulated time for the
simulator, the flight stack's sensor clock for the companion: one time line, in lockstep
as in real time), its publish time the wall clock when the recorder took it off the bus
(Unix ns). Files are named, split by silence and flushed by the wall clock. Samples wait
in a Zenoh FIFO; the writing happens in ``poll``. Chunks are flushed to the
OS at least every ``flush_interval_s``, so a killed recorder loses at most that much plus
what is still queued.
"""

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import zenoh

from core import bus, schemas
from logs import foxglove
from logs.flight_file import (
    COMPRESSIONS,
    FlightFile,
    FlightFileSummary,
    SchemaSpec,
    foxglove_spec,
)

_BATCH = 1000  # samples written between checks of the flush clock
_IDLE_SLEEP_S = 0.002  # wait between looks at an empty queue


def software_version() -> str:
    try:
        return version("quadstack")
    except PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class RecorderConfig:
    out_dir: Path
    vehicle_id: str | None = None  # None: every vehicle (quad/**)
    flush_interval_s: float = 0.5
    chunk_size_bytes: int = 1 << 20
    compression: str = "zstd"
    split_after_silence_s: float = 30.0
    metadata: Mapping[str, str] = field(default_factory=dict)  # added to every file
    foxglove: bool = True
    # per derived pose and estimate channel, in simulated time (the same file at any speed);
    # GPS fixes and logs are never thinned
    foxglove_max_rate_hz: float = 50.0
    queue_capacity: int = 500_000  # samples (about 20 s at 25 000 messages/s)

    def __post_init__(self) -> None:
        if self.vehicle_id is not None:
            bus.check_vehicle_id(self.vehicle_id)
        if not 0 < self.flush_interval_s <= 10:
            raise ValueError(f"flush_interval_s must be in (0, 10], got {self.flush_interval_s}")
        if self.chunk_size_bytes < 1024:
            raise ValueError(f"chunk_size_bytes must be >= 1024, got {self.chunk_size_bytes}")
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"compression {self.compression!r} not in {sorted(COMPRESSIONS)}")
        if not self.foxglove_max_rate_hz > 0:
            raise ValueError(f"foxglove_max_rate_hz must be > 0, got {self.foxglove_max_rate_hz}")
        if self.queue_capacity < 1:
            raise ValueError(f"queue_capacity must be >= 1, got {self.queue_capacity}")
        if not self.split_after_silence_s > 0:
            raise ValueError(f"split_after_silence_s must be > 0, got {self.split_after_silence_s}")

    @property
    def key_expr(self) -> str:
        return bus.subscription_key(self.vehicle_id)


@dataclass(frozen=True)
class RecordingSummary:
    files: tuple[FlightFileSummary, ...]
    received: int
    rejected: int  # samples that were not telemetry messages (bad key or payload)


def flight_file_name(vehicle_id: str, start_ns: int) -> str:
    start = datetime.fromtimestamp(start_ns / 1e9, tz=UTC)
    return f"{vehicle_id}_{start:%Y%m%dT%H%M%SZ}.mcap"


def sample_time_ns(message: Mapping, fallback_ns: int) -> int:
    """The message's own time (``time_us``) in ns, the MCAP log time; ``fallback_ns`` for a
    message without a usable one."""
    time_us = message.get("time_us")
    if isinstance(time_us, int) and not isinstance(time_us, bool) and time_us >= 0:
        return time_us * 1000
    return fallback_ns


def _schema_spec(schema_id: str) -> SchemaSpec:
    topic_schema = schemas.SCHEMAS_BY_ID.get(schema_id)
    if topic_schema is None:
        return SchemaSpec(name=schema_id, data=b"")  # recorded as schemaless JSON
    return SchemaSpec(name=schema_id, data=topic_schema.json_schema_bytes())


@dataclass
class _Vehicle:
    file: FlightFile
    deriver: foxglove.FoxgloveDeriver
    meta: dict[str, dict] = field(default_factory=dict)  # metadata written, by name


class Recorder:
    """``start()`` subscribes; ``poll()`` writes what arrived; ``close()`` finishes the files.

    Write errors surface as ``core.errors.StorageError`` from ``poll``/``record``.
    """

    def __init__(
        self,
        *,
        session: zenoh.Session,
        config: RecorderConfig,
        clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.config = config
        self._session = session
        self._clock_ns = clock_ns
        self._subscriber = None
        self._handler = None
        self._vehicles: dict[str, _Vehicle] = {}
        self._finished: list[FlightFileSummary] = []
        self._schema_specs: dict[str, SchemaSpec] = {}
        self._fox_specs = {name: foxglove_spec(name) for name in foxglove.FOXGLOVE_TYPES}
        self._next_flush_ns = 0
        self.received = 0
        self.rejected = 0

    # -- input -------------------------------------------------------------------------

    def start(self) -> str:
        """Create the output directory and subscribe; returns the key expression.

        Samples wait in a Zenoh FIFO (filled by Zenoh's own threads, no Python involved),
        so a burst never stalls the network; a FIFO full for long pushes back on the
        publishers, whose congestion control then drops."""
        self.config.out_dir.mkdir(parents=True, exist_ok=True)
        self._subscriber = self._session.declare_subscriber(
            self.config.key_expr, zenoh.handlers.FifoChannel(self.config.queue_capacity)
        )
        self._handler = self._subscriber.handler
        return self.config.key_expr

    def stop_input(self) -> None:
        """Undeclare the subscription; what it had queued can still be written by ``poll``."""
        if self._subscriber is not None:
            self._subscriber.undeclare()
            self._subscriber = None

    # -- writing -----------------------------------------------------------------------

    def poll(self, timeout_s: float = 0.1) -> int:
        """Write samples for about ``timeout_s`` (returning early only when the queue is
        empty at the deadline), flush chunks when due and finish the files of silent
        vehicles. Returns the number of samples written."""
        return self._pump(deadline=time.monotonic() + timeout_s, drain=False)

    def _pump(self, *, deadline: float, drain: bool) -> int:
        handled = 0
        while self._handler is not None:
            try:
                sample = self._handler.try_recv()
            except zenoh.ZError:  # undeclared and empty
                self._handler = None
                break
            if sample is None:
                if drain or time.monotonic() >= deadline:
                    break
                time.sleep(_IDLE_SLEEP_S)
                continue
            self.record(str(sample.key_expr), sample.payload.to_bytes(), self._clock_ns())
            handled += 1
            if handled % _BATCH == 0:
                self._maybe_flush()
                if not drain and time.monotonic() >= deadline:
                    break
        self._maybe_flush()
        return handled

    def record(self, key: str, payload: bytes, arrival_ns: int) -> None:
        """Write one sample (the subscriber's path, also usable directly); ``arrival_ns``
        is the wall clock (the publish time; the log time is the message's ``time_us``)."""
        self.received += 1
        try:
            vehicle_id, topic = bus.parse_key(key)
            message = bus.decode_message(payload)
        except ValueError:
            self.rejected += 1
            return
        log_time_ns = sample_time_ns(message, arrival_ns)
        vehicle = self._vehicle(vehicle_id, arrival_ns)
        schema_id = message["schema"]
        spec = self._schema_specs.get(schema_id)
        if spec is None:
            spec = self._schema_specs[schema_id] = _schema_spec(schema_id)
        vehicle.file.write(key, spec, payload, log_time_ns, arrival_ns)
        if topic == "meta":
            values = {k: v for k, v in message.items() if k not in ("schema", "time_us")}
            name = f"meta/{values.get('source') or 'unknown'}"
            if vehicle.meta.get(name) != values:  # a repeated announcement adds nothing
                vehicle.meta[name] = values
                vehicle.file.add_metadata(name, values)
        if self.config.foxglove:
            for derived in vehicle.deriver.derive(topic, message, log_time_ns):
                data = derived.message.encode()
                spec = self._fox_specs[derived.schema_name]
                vehicle.file.write(derived.topic, spec, data, log_time_ns, arrival_ns)

    def _vehicle(self, vehicle_id: str, arrival_ns: int) -> _Vehicle:
        vehicle = self._vehicles.get(vehicle_id)
        if vehicle is not None:
            last_ns = vehicle.file.last_publish_time_ns or arrival_ns
            if arrival_ns - last_ns <= self.config.split_after_silence_s * 1e9:
                return vehicle
            self._finish(vehicle_id)
        deriver = foxglove.FoxgloveDeriver(
            min_interval_ns=int(1e9 / self.config.foxglove_max_rate_hz)
        )
        vehicle = _Vehicle(self._open_file(vehicle_id, arrival_ns), deriver)
        self._vehicles[vehicle_id] = vehicle
        return vehicle

    def _open_file(self, vehicle_id: str, start_ns: int) -> FlightFile:
        name = flight_file_name(vehicle_id, start_ns)
        path = self.config.out_dir / name
        suffix = 1
        while path.exists():
            path = self.config.out_dir / name.replace(".mcap", f"-{suffix}.mcap")
            suffix += 1
        flight = FlightFile(
            path=path,
            vehicle_id=vehicle_id,
            chunk_size_bytes=self.config.chunk_size_bytes,
            compression=self.config.compression,
            library=f"quadstack {software_version()}",
        )
        flight.add_metadata(
            "recorder",
            {
                "vehicle": vehicle_id,
                "key_expr": self.config.key_expr,
                "software_version": software_version(),
                "started_utc": datetime.fromtimestamp(start_ns / 1e9, tz=UTC).isoformat(),
                **self.config.metadata,
            },
        )
        return flight

    def _maybe_flush(self) -> None:
        now_ns = self._clock_ns()
        if now_ns < self._next_flush_ns:
            return
        self._next_flush_ns = now_ns + int(self.config.flush_interval_s * 1e9)
        silence_ns = self.config.split_after_silence_s * 1e9
        for vehicle_id, vehicle in list(self._vehicles.items()):
            last_ns = vehicle.file.last_publish_time_ns
            if last_ns is not None and now_ns - last_ns > silence_ns:
                self._finish(vehicle_id)
            else:
                vehicle.file.flush()

    def _finish(self, vehicle_id: str) -> None:
        flight = self._vehicles.pop(vehicle_id).file
        try:
            flight.close()
        finally:
            self._finished.append(flight.summary())

    @property
    def open_files(self) -> list[Path]:
        return [vehicle.file.path for vehicle in self._vehicles.values()]

    def close(self) -> RecordingSummary:
        """Stop the subscription, write what it had queued, finish every file.

        After a StorageError the queued samples are dropped and every file is closed (the
        broken one without a summary); the first error met while finishing is raised.
        """
        first_error: Exception | None = None
        self.stop_input()
        try:
            self._pump(deadline=0.0, drain=True)  # what was queued
        except OSError as error:
            first_error = error
        for vehicle_id in list(self._vehicles):
            try:
                self._finish(vehicle_id)
            except OSError as error:
                first_error = first_error or error
        summary = RecordingSummary(
            files=tuple(self._finished), received=self.received, rejected=self.rejected
        )
        if first_error is not None:
            raise first_error
        return summary
