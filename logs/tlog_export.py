"""``quad-logs export --tlog FILE``: the ``mavlink`` channel of a log as a telemetry log
(.tlog), the format MAVProxy and QGroundControl write and pymavlink, MAVExplorer and
UAVLogViewer read: each frame, as it went over the link (both directions), after its
time as 8 bytes big-endian, microseconds since the Unix epoch.

The time is when the recorder took the frame off the bus (the MCAP publish time, wall
clock), so the tlog is on the clock a ground station's own tlog would be on.
"""

from __future__ import annotations

import base64
import binascii
import struct
from pathlib import Path

import numpy as np

from core.errors import StorageError
from logs.flight_log import TopicData

_TIME = struct.Struct(">Q")


def write_tlog(topic: TopicData, path: Path) -> int:
    """Write the frames of ``topic`` (a ``mavlink`` topic) to ``path``, in time order;
    returns the number of frames. ValueError for a topic without frames."""
    if "data_b64" not in topic:
        raise ValueError(f"topic {topic.name!r} holds no MAVLink frames (no data_b64 field)")
    wall_ns = topic.publish_time_ns if topic.publish_time_ns is not None else topic.log_time_ns
    order = np.argsort(wall_ns, kind="stable")
    frames = 0
    try:
        with open(path, "wb") as out:
            for i in order:
                try:
                    frame = base64.b64decode(str(topic["data_b64"][i]), validate=True)
                except (binascii.Error, ValueError):
                    continue  # not a frame: left out, as a tlog holds only frames
                out.write(_TIME.pack(int(wall_ns[i]) // 1000) + frame)
                frames += 1
    except OSError as error:
        raise StorageError(path, error) from error
    return frames
