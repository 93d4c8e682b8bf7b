"""``quad-logs report``: one flight log -> ``report.html``, ``metrics.json`` and PNG figures.

``report.html`` is interactive and self-contained: Plotly figures (logs/plots.py; zoom,
pan, hover) with plotly.js embedded once, so it opens offline; the summary, metrics,
waypoint arrivals, legs, software versions, parameters and events as tables. Plotly
rather than Bokeh (Flight Review's): one Python call gives a figure with hover and zoom
and its offline page, subplots share their time axis, and no server is needed. The
matplotlib PNGs (logs/figures.py) are written beside it, for documents.

metrics.json (``logs.review.flight_metrics``; NaN becomes null):
- ``attitude_rmse_deg``: roll/pitch/yaw RMSE of the estimate against truth (yaw wrapped),
  after the first ``settle_s`` of estimates;
- ``position_rmse_m``: ``kf_h_rmse_m``/``kf_v_rmse_m`` (GPS filter, valid samples),
  ``gps_h_rmse_m``/``gps_v_rmse_m`` (3-D fixes), against truth in NED about home;
- ``gps_innovations``: the fraction of innovations inside their 1-sigma bound per axis
  (about 0.68 for a consistent filter);
- ``legs``: per leg the item reached (null: interrupted), start, end, duration,
  cross-track RMSE and maximum (truth against the line from the previous item),
  waypoint error when reached;
- ``mission_time_s``, ``failsafes`` (time, name, text), ``waypoints``, ``home``,
  ``messages`` per topic, ``duration_s``, ``complete``;
- ``replay`` (an imported log, one with ``reference/attitude``): the companion's
  estimation against the log's reference, the object ``quad-logs replay --json`` prints
  (logs/reference.py), else null. Its figures (attitude, map, position error, ours
  against the reference) come first on the page.
"""

from __future__ import annotations

import html
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path

from logs.flight_log import FlightLog
from logs.reader import read_log
from logs.reference import TOPICS as REFERENCE_TOPICS
from logs.reference import ReferenceReview, compare_reference
from logs.review import REVIEW_TOPICS, FlightReview, flight_metrics, json_safe, review_flight

MAX_EVENT_ROWS = 1000


@dataclass(frozen=True)
class ReportResult:
    html_path: Path
    metrics_path: Path
    figures: tuple[Path, ...]
    metrics: dict
    elapsed_s: float
    reference: ReferenceReview | None = None  # ours against the reference (imported logs)


def write_report(
    path: Path,
    out_dir: Path,
    *,
    mission=None,
    mission_name: str = "",
    partial: bool = False,
    progress=None,
) -> ReportResult:
    """Read ``path``, review it and write the report into ``out_dir`` (created).

    progress: an object with ``stage(name)`` and ``update(done, total)``, or None.
    """
    start = time.perf_counter()
    if progress is not None:
        progress.stage("reading")
    topics = sorted({*REVIEW_TOPICS, *REFERENCE_TOPICS})
    log = read_log(path, topics=topics, partial=partial,
                   progress=None if progress is None else progress.update)  # fmt: skip
    if not any(len(t) for name, t in log.topics.items() if name not in ("meta",)):
        from core.errors import EmptyLogError

        raise EmptyLogError(Path(path), "no telemetry to review (no quad/<vehicle>/... messages)")
    review = review_flight(log, mission=mission, mission_name=mission_name)
    reference = compare_reference(log, review, progress=progress)
    metrics = flight_metrics(review)
    metrics["replay"] = None if reference is None else json_safe(reference.replay)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = _draw(review, out_dir, progress)
    metrics_path = out_dir / "metrics.json"
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    html_path = out_dir / "report.html"
    plots = _plots(review, reference, progress)
    html_path.write_text(_html(log, review, metrics, plots, reference))
    return ReportResult(
        html_path=html_path,
        metrics_path=metrics_path,
        figures=tuple(p for _, _, p, _ in figures),
        metrics=metrics,
        elapsed_s=time.perf_counter() - start,
        reference=reference,
    )


def _draw(review: FlightReview, out_dir: Path, progress) -> list[tuple[str, str, Path, bytes]]:
    import matplotlib.pyplot as plt

    from logs.figures import FIGURES

    drawn = []
    for i, (name, title, draw) in enumerate(FIGURES):
        if progress is not None:
            progress.stage(f"figure {name}")
            progress.update(i, len(FIGURES))
        fig = draw(review)
        if fig is None:
            continue
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=90)
        plt.close(fig)
        png = buffer.getvalue()
        target = out_dir / f"{name}.png"
        target.write_bytes(png)
        drawn.append((name, title, target, png))
    if progress is not None:
        progress.update(len(FIGURES), len(FIGURES))
    return drawn


def _plots(review: FlightReview, reference: ReferenceReview | None,
           progress) -> list[tuple[str, str, str]]:  # fmt: skip
    """(name, title, HTML div) of every interactive figure the log has data for; ours
    against the reference first (an imported log)."""
    from logs import plots_reference
    from logs.plots import PLOTS

    draws = [(n, t, lambda r, d=d: d(r, reference)) for n, t, d in plots_reference.PLOTS]
    out = []
    for name, title, draw in [*(draws if reference is not None else []), *PLOTS]:
        if progress is not None:
            progress.stage(f"plot {name}")
        fig = draw(review)
        if fig is not None:
            div = fig.to_html(full_html=False, include_plotlyjs=False, div_id=f"plot_{name}",
                              config={"displaylogo": False, "responsive": True})  # fmt: skip
            out.append((name, title, div))
    return out


def software_versions(log: FlightLog) -> list[list[str]]:
    """(record, software version) from the recorder's and each publisher's metadata."""
    return [[name, values["software_version"]] for name, values in log.metadata.items()
            if "software_version" in values]  # fmt: skip


def parameters(log: FlightLog) -> list[list[str]]:
    """(source, name, value) of every parameter the publishers announced (meta)."""
    rows = []
    for name, values in sorted(log.metadata.items()):
        for key, value in sorted(values.items()):
            if key.startswith("parameters."):
                rows.append([name.removeprefix("meta/"), key.removeprefix("parameters."), value])
    return rows


def _number(value, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return html.escape(str(value))


def _table(headers: list[str], rows: list[list]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{_number(v)}</td>" for v in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _replay_rows(replay: dict) -> list[list]:
    bias = ", ".join(f"{b:.3f}" for b in replay["gyro_bias_deg_s"])
    return [
        ["estimator (GPS profile)", f"{replay['estimator']} ({replay['gps_profile']})"],
        ["reference", f"{replay['reference']} ({replay['reference_kind']})"],
        ["compared", f"{replay['compared_samples']} reference times, {replay['window']}"],
        ["tilt RMSE [deg]", replay["tilt_rmse_deg"]],
        ["tilt RMSE after a constant alignment [deg]", replay.get("tilt_rmse_aligned_deg")],
        ["yaw RMSE [deg]", replay["yaw_rmse_deg"]],
        ["yaw RMSE, constant offset removed [deg]", replay["yaw_rmse_offset_removed_deg"]],
        ["constant yaw offset [deg]", replay["yaw_offset_deg"]],
        ["GPS/INS filter horizontal RMSE [m]", replay["h_rmse_m"]],
        ["raw GPS horizontal RMSE [m]", replay["gps_h_rmse_m"]],
        ["diverged", "yes" if replay["diverged"] else "no"],
        ["IMU samples", replay["imu_samples"]],
        ["gyro calibration bias [deg/s]", bias],
    ]


def _reference_section(reference: ReferenceReview | None) -> list[str]:
    if reference is None:
        return []
    esc = html.escape
    parts = ["<h2>Ours against the reference</h2>",
             "<p>The companion's estimation run over this log's sensors (its default "
             "estimator and settings), compared with the log's reference: the numbers of "
             "<code>quad-logs replay --json</code>; the figures below.</p>"]  # fmt: skip
    if reference.replay is not None:
        parts.append(_table(["", ""], _replay_rows(json_safe(reference.replay))))
    parts += [f"<p>{esc(note)}.</p>" for note in reference.notes]
    return parts


def _html(log: FlightLog, review: FlightReview, metrics: dict, plots,
          reference: ReferenceReview | None = None) -> str:  # fmt: skip
    from plotly.offline import get_plotlyjs

    esc = html.escape
    summary = [
        ["file", str(log.path)],
        ["vehicle", log.vehicle_id],
        ["duration [s]", metrics["duration_s"]],
        ["complete file", "yes" if log.complete else f"no ({log.stopped_at})"],
        ["home", "-" if review.home is None else
         f"{review.home[0]:.7f}, {review.home[1]:.7f}, {review.home[2]:.1f} m "
         f"({review.home_source})"],
        ["mission", review.mission_source or "none (give --mission FILE)"],
        ["mission time [s]", metrics["mission_time_s"]],
        ["failsafes", ", ".join(f["name"] for f in metrics["failsafes"]) or "none"],
    ]  # fmt: skip
    att = metrics.get("attitude_rmse_deg") or {}
    pos = metrics.get("position_rmse_m") or {}
    numbers = [
        ["attitude RMSE roll [deg]", att.get("roll_deg")],
        ["attitude RMSE pitch [deg]", att.get("pitch_deg")],
        ["attitude RMSE yaw [deg]", att.get("yaw_deg")],
        ["GPS filter horizontal RMSE [m]", pos.get("kf_h_rmse_m")],
        ["GPS filter vertical RMSE [m]", pos.get("kf_v_rmse_m")],
        ["raw GPS horizontal RMSE [m]", pos.get("gps_h_rmse_m")],
        ["raw GPS vertical RMSE [m]", pos.get("gps_v_rmse_m")],
    ]
    legs = [
        [
            leg["seq"] if leg["reached"] else "interrupted",
            leg["start_s"],
            leg["end_s"],
            leg["duration_s"],
            leg["cross_track_rmse_m"],
            leg["cross_track_max_m"],
            leg["waypoint_error_m"],
        ]
        for leg in metrics["legs"]
    ]
    events = [[e.t_s, e.severity, e.source, e.text] for e in review.events[:MAX_EVENT_ROWS]]
    arrivals = [[a["seq"], a["reached_s"], a["radius_m"], a["error_m"], a["horizontal_m"],
                 a["vertical_m"], a["estimate_distance_m"],
                 "-" if a["within"] is None else ("yes" if a["within"] else "no")]
                for a in metrics["waypoint_arrivals"]]  # fmt: skip
    modes = [[c.t_s, c.label, c.mode, "yes" if c.armed else "no"] for c in review.mode_changes]
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>Flight review: {esc(log.path.name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;"
        "padding:2px 8px;text-align:left}img{max-width:100%}"
        "details{margin:0.5em 0}</style>",
        f"<script type='text/javascript'>{get_plotlyjs()}</script></head><body>",
        f"<h1>Flight review: {esc(log.path.name)}</h1>",
        _table(["", ""], summary),
        "<p>Figures: " + " | ".join(f"<a href='#{n}'>{esc(t)}</a>" for n, t, _ in plots) + "</p>",
        "<h2>Software</h2>",
        _table(["record", "software version"], software_versions(log)),
        *_reference_section(reference),
        "<h2>Metrics</h2>",
        _table(["metric", "value"], numbers),
        "<h2>Legs</h2>",
        _table(
            ["item", "start [s]", "end [s]", "time [s]", "cross-track RMSE [m]",
             "cross-track max [m]", "waypoint error [m]"],
            legs,
        ) if legs else "<p>No legs (no mission mode or no \"reached item\" events).</p>",
        "<h2>Waypoint arrivals</h2>",
        "<p>True error: the true position when the autopilot said \"reached\", against the "
        "waypoint in the world; the autopilot tests its estimate's distance against the "
        "radius (within).</p>",
        _table(["item", "reached [s]", "radius [m]", "true error [m]", "horizontal [m]",
                "vertical [m]", "estimate's distance [m]", "within"], arrivals)
        if arrivals else "<p>No positioned waypoints.</p>",
        "<h2>Modes</h2>",
        _table(["t [s]", "mode (ground station)", "mode (companion)", "armed"], modes)
        if modes else "<p>No mode samples.</p>",
    ]  # fmt: skip
    for name, title, div in plots:
        parts.append(f"<h2 id='{name}'>{esc(title)}</h2>{div}")
    params = parameters(log)
    parts.append(f"<h2>Parameters</h2><details><summary>{len(params)} parameters</summary>"
                 + _table(["source", "name", "value"], params) + "</details>")  # fmt: skip
    parts.append("<h2>Events</h2>")
    parts.append(_table(["t [s]", "severity", "source", "text"], events) if events else
                 "<p>No events.</p>")  # fmt: skip
    if len(review.events) > MAX_EVENT_ROWS:
        parts.append(f"<p>... and {len(review.events) - MAX_EVENT_ROWS} more events.</p>")
    parts.append("<p>metrics.json beside this file has every number.</p></body></html>")
    return "\n".join(parts) + "\n"
