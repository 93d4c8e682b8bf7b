"""``quad-logs export``: one topic of a log as CSV, vector fields flattened to columns.

Columns: ``time_us`` (the message's own), ``t_s`` (seconds since the log's first
message), ``publish_time_ns`` (arrival at the recorder, Unix ns; the MCAP log time is
``time_us`` itself), then each field in the order the
messages give them. A vector field becomes one column per component, named
``field.component``: ``quat_wxyz.w .x .y .z``, ``euler_deg.roll .pitch .yaw``,
``*_ned_*.n .e .d``, ``pulse_ms.1``..``.4`` (motors), other 3-vectors ``.x .y .z`` (body
FRD), anything else ``.0``, ``.1``... Empty cells are nulls (NaN); booleans are
``true``/``false``; objects are JSON text.
"""

from __future__ import annotations

import csv
import json
import math
from typing import TextIO

import numpy as np

from logs.flight_log import TopicData


def component_names(field: str, width: int) -> list[str]:
    """The column suffixes of a ``width``-long vector field (see the module docstring)."""
    if field.startswith("quat_wxyz") and width == 4:
        names = ["w", "x", "y", "z"]
    elif field.startswith("euler") and width == 3:
        names = ["roll", "pitch", "yaw"]
    elif "_ned" in field and width == 3:
        names = ["n", "e", "d"]
    elif field == "pulse_ms":
        names = [str(k + 1) for k in range(width)]
    elif width == 3:
        names = ["x", "y", "z"]
    else:
        names = [str(k) for k in range(width)]
    return [f"{field}.{n}" for n in names]


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(value) else repr(float(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, dict | list):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def export_csv(topic: TopicData, out: TextIO, *, progress=None) -> int:
    """Write ``topic`` as CSV to ``out``; returns the number of data rows."""
    header = ["time_us", "t_s", "publish_time_ns"]
    arrival = topic.publish_time_ns if topic.publish_time_ns is not None else topic.log_time_ns
    columns: list[np.ndarray] = [topic.time_us, topic.t_s, arrival]
    for name, values in topic.fields.items():
        if values.ndim == 2:
            header += component_names(name, values.shape[1])
            columns += [values[:, k] for k in range(values.shape[1])]
        else:
            header.append(name)
            columns.append(values)
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    text_columns = [[_cell(v) for v in column.tolist()] for column in columns]
    n = len(topic)
    step = max(1, n // 100)
    for i in range(0, n, step):
        writer.writerows(zip(*(c[i : i + step] for c in text_columns), strict=True))
        if progress is not None:
            progress(min(n, i + step), n)
    return n
