"""The flight-log model: one ``TopicData`` of numpy arrays per topic, on one time line.

``logs.reader.read_log`` builds a ``FlightLog`` from an MCAP file; this module is what the
review, replay, export and the SITL summary work on. Times: ``time_us`` is each message's
own field, ``t_s`` seconds since the earliest ``time_us`` in the file (the same origin for
every topic).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from core.errors import LogError

FIELD_ALIASES = {"alt_m": "alt_msl_m"}  # what the publishers write -> the schema's name


class UnknownTopicError(LogError, ValueError):
    """A topic the log does not hold; the message lists those it does."""

    def __init__(self, topic: str, known: Iterable[str], path: Path | None = None) -> None:
        self.topic = topic
        self.known = sorted(known)
        where = f" in {path}" if path is not None else ""
        super().__init__(f"no topic {topic!r}{where}; the log has: {', '.join(self.known)}")


class UnknownFieldError(LogError, KeyError, ValueError):
    """A field a topic does not have (a KeyError, and a ValueError for the CLI)."""

    def __init__(self, topic: str, name: str, known: Iterable[str]) -> None:
        self.topic = topic
        self.field = name
        super().__init__(f"topic {topic!r} has no field {name!r}; it has: {', '.join(known)}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


@dataclass(frozen=True)
class TopicData:
    """One topic's messages as arrays; ``data["euler_deg"]`` is an (N, 3) array."""

    name: str
    schema: str
    time_us: np.ndarray  # int64, the messages' own time_us, sorted
    t_s: np.ndarray  # seconds since the log's t0_us
    log_time_ns: np.ndarray  # int64, the MCAP log time: time_us in ns (older files: arrival)
    fields: Mapping[str, np.ndarray]
    publish_time_ns: np.ndarray | None = None  # int64, the recorder's arrival (Unix ns)

    def __len__(self) -> int:
        return len(self.time_us)

    def _resolve(self, name: object) -> object:
        if name not in self.fields:
            for written, schema_name in FIELD_ALIASES.items():
                if name == schema_name and written in self.fields:
                    return written
        return name

    def __contains__(self, name: object) -> bool:
        return self._resolve(name) in self.fields

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[self._resolve(name)]
        except KeyError:
            raise UnknownFieldError(self.name, name, self.fields) from None

    def get(self, name: str, default: Any = None) -> Any:
        return self.fields.get(self._resolve(name), default)

    def select(self, mask: np.ndarray) -> TopicData:
        """The messages where ``mask`` is true (a boolean array of length N)."""
        return TopicData(
            name=self.name,
            schema=self.schema,
            time_us=self.time_us[mask],
            t_s=self.t_s[mask],
            log_time_ns=self.log_time_ns[mask],
            fields=MappingProxyType({k: v[mask] for k, v in self.fields.items()}),
            publish_time_ns=None if self.publish_time_ns is None else self.publish_time_ns[mask],
        )


@dataclass(frozen=True)
class FlightLog:
    path: Path
    vehicle_id: str | None  # from the quad/<vehicle>/... keys; None if there are none
    topics: Mapping[str, TopicData]
    metadata: Mapping[str, Mapping[str, str]]  # MCAP metadata records by name
    t0_us: int  # the origin of every t_s
    complete: bool  # the footer was reached
    stopped_at: str  # why reading stopped early ("" when complete)
    message_count: int  # messages read (all channels, decoded or not)
    undecodable: int = 0  # messages of the topics asked for that were not JSON objects
    channels: tuple[str, ...] = field(default=())  # every channel's topic in the file

    def topic(self, name: str) -> TopicData:
        """The topic ``name`` (``sensors/imu`` or its full key); UnknownTopicError if absent."""
        data = self.topics.get(name)
        if data is None and self.vehicle_id is not None:
            prefix = f"quad/{self.vehicle_id}/"
            if name.startswith(prefix):
                data = self.topics.get(name[len(prefix) :])
        if data is None:
            raise UnknownTopicError(name, set(self.topics) | set(self.channels), self.path)
        return data

    def has(self, name: str) -> bool:
        """Whether the log holds at least one message of topic ``name``."""
        data = self.topics.get(name)
        return data is not None and len(data) > 0

    @property
    def duration_s(self) -> float:
        ends = [float(t.t_s[-1]) for t in self.topics.values() if len(t)]
        return max(ends, default=0.0)


def topic_of_channel(channel_topic: str) -> tuple[str | None, str]:
    """``(vehicle_id, topic)`` of a channel: ``quad/1/truth`` -> ``("1", "truth")``;
    channels outside ``quad/`` keep their name, with no vehicle."""
    parts = channel_topic.split("/", 2)
    if len(parts) == 3 and parts[0] == "quad" and parts[1] and parts[2]:
        return parts[1], parts[2]
    return None, channel_topic


# ------------------------------------------------------------------------ angles, time
def wrap_deg(angle_deg) -> np.ndarray:
    """Angles in degrees wrapped to (-180, 180]."""
    a = np.asarray(angle_deg, dtype=float)
    wrapped = np.mod(a + 180.0, 360.0) - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


def angle_error_deg(estimate_deg, reference_deg) -> np.ndarray:
    """estimate - reference, wrapped to (-180, 180]: 179 - (-179) is -2, not 358."""
    return wrap_deg(np.asarray(estimate_deg, dtype=float) - np.asarray(reference_deg, dtype=float))


def interp(t_s, t_ref_s, values) -> np.ndarray:
    """``values`` (sampled at the increasing times ``t_ref_s``; (M,) or (M, k)) linearly
    interpolated at ``t_s``; NaN outside [t_ref_s[0], t_ref_s[-1]] (no extrapolation)."""
    t = np.asarray(t_s, dtype=float)
    tr = np.asarray(t_ref_s, dtype=float)
    v = np.asarray(values, dtype=float)
    if v.shape[:1] != tr.shape:
        raise ValueError(f"values of shape {v.shape} do not match {tr.shape[0]} times")
    if len(tr) == 0:
        return np.full(t.shape + v.shape[1:], np.nan)
    if v.ndim == 1:
        return np.interp(t, tr, v, left=np.nan, right=np.nan)
    flat = v.reshape(len(tr), -1)
    out = np.stack(
        [np.interp(t, tr, flat[:, j], left=np.nan, right=np.nan) for j in range(flat.shape[1])],
        axis=-1,
    )
    return out.reshape(t.shape + v.shape[1:])


def interp_angle_deg(t_s, t_ref_s, angles_deg) -> np.ndarray:
    """Angles (degrees) interpolated through the wrap: 179 then -179 passes 180, not 0.
    Unwrapped per column, interpolated, wrapped back to (-180, 180]."""
    a = np.asarray(angles_deg, dtype=float)
    unwrapped = a.copy()
    finite = np.isfinite(a) if a.ndim == 1 else np.isfinite(a).all(axis=1)
    if finite.any():
        unwrapped[finite] = np.unwrap(a[finite], period=360.0, axis=0)
    return wrap_deg(interp(t_s, t_ref_s, unwrapped))


# ---------------------------------------------------------------------------- reading
