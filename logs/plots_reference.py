"""The report's figures of ours against the reference (logs/reference.py), for an
imported log: attitude, the map, and the position error over time. Each function takes
the review and the ``ReferenceReview`` and returns a Plotly figure, or None when the log
lacks what it shows (the page says why: ``ReferenceReview.notes``)."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from logs.plots import AXES, COLOURS, _every, _line, _time_figure, mode_bands
from logs.reference import ReferenceReview
from logs.review import FlightReview

OURS, REFERENCE = COLOURS["estimate"], COLOURS["truth"]


def attitude(review: FlightReview, ref: ReferenceReview) -> go.Figure | None:
    """Roll, pitch, yaw of ours and of the reference; then tilt and yaw errors."""
    errors = ref.tilt_error_deg is not None
    titles = (*AXES, "error: tilt, yaw (ours - reference)") if errors else AXES
    fig = _time_figure(len(titles), f"Attitude: the companion's estimate against "
                       f"{ref.reference} [deg]", titles)  # fmt: skip
    for k in range(3):
        show = k == 0
        fig.add_trace(_line(ref.reference_euler_deg.t_s, ref.reference_euler_deg.values[:, k],
                            "reference", REFERENCE, legendgroup="r", showlegend=show),
                      row=k + 1, col=1)  # fmt: skip
        if ref.ours_euler_deg is not None:
            fig.add_trace(_line(ref.ours_euler_deg.t_s, ref.ours_euler_deg.values[:, k],
                                "ours", OURS, legendgroup="o", showlegend=show),
                          row=k + 1, col=1)  # fmt: skip
    if errors:
        fig.add_trace(_line(ref.tilt_error_deg.t_s, ref.tilt_error_deg.values, "tilt error",
                            "#d62728"), row=4, col=1)  # fmt: skip
        fig.add_trace(_line(ref.yaw_error_deg.t_s, ref.yaw_error_deg.values, "yaw error",
                            "#9467bd"), row=4, col=1)  # fmt: skip
        offset = (ref.replay or {}).get("yaw_offset_deg")
        if offset is not None:
            fig.add_hline(y=offset, line_dash="dash", line_color="#9467bd", row=4, col=1,
                          annotation_text=f"constant yaw offset {offset:.1f} deg")  # fmt: skip
    mode_bands(fig, review)
    return fig


def track(review: FlightReview, ref: ReferenceReview) -> go.Figure | None:
    """Our GPS/INS filter, the reference and raw GPS on one map, north up."""
    tracks = ((ref.reference_track, "reference", REFERENCE), (ref.ours_track, "ours", OURS))
    if all(t is None for t, _, _ in tracks) and ref.gps_track is None:
        return None
    fig = go.Figure()
    if ref.gps_track is not None:
        s = _every(len(ref.gps_track))
        fig.add_trace(go.Scatter(x=ref.gps_track.ned_m[s, 1], y=ref.gps_track.ned_m[s, 0],
                                 mode="markers", name="raw GPS",
                                 marker={"size": 3, "color": COLOURS["gps"]}))  # fmt: skip
    for t, name, colour in tracks:
        if t is not None and len(t):
            s = _every(len(t))
            fig.add_trace(go.Scatter(x=t.ned_m[s, 1], y=t.ned_m[s, 0], name=name, mode="lines",
                                     line={"color": colour}, text=np.round(t.t_s[s], 2),
                                     hovertemplate="t %{text} s"))  # fmt: skip
    fig.update_layout(title=f"Map: ours against the reference ({ref.frame}, north up)",
                      height=650, xaxis_title="east [m]", yaxis_title="north [m]")  # fmt: skip
    fig.update_yaxes(scaleanchor="x", scaleratio=1)
    return fig


def position_error(review: FlightReview, ref: ReferenceReview) -> go.Figure | None:
    """Horizontal distance to the reference over time: our filter, raw GPS."""
    if ref.h_error_m is None and ref.gps_h_error_m is None:
        return None
    fig = _time_figure(1, "Horizontal position error against the reference [m]", height=420)
    if ref.gps_h_error_m is not None:
        e = ref.gps_h_error_m
        s = _every(len(e.t_s))
        fig.add_trace(go.Scatter(x=e.t_s[s], y=e.values[s], name="raw GPS", mode="markers",
                                 marker={"size": 3, "color": COLOURS["gps"]}))  # fmt: skip
    if ref.h_error_m is not None:
        fig.add_trace(_line(ref.h_error_m.t_s, ref.h_error_m.values, "ours (GPS/INS filter)",
                            OURS))  # fmt: skip
    mode_bands(fig, review)
    return fig


PLOTS = (
    ("reference_attitude", "Ours against the reference: attitude", attitude),
    ("reference_track", "Ours against the reference: map", track),
    ("reference_position_error", "Ours against the reference: position error", position_error),
)
