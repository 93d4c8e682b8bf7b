"""The report's interactive figures (Plotly): zoom, pan, hover, legend toggles, in one
self-contained page that opens offline (plotly.js is embedded once, no map tiles).

Flight Review's set where the log has the data: the map (metres about home, north up),
attitude against truth and set point, angular rates, the accelerometer and gyro spectra
(vibration), GPS accuracy and satellites, the filter's innovations, altitude from every
source, thrust and motor outputs, battery (SYS_STATUS on the MAVLink channel), and the
modes (as the ground station names them) and events, labelled. Each function returns a
``plotly.graph_objects.Figure`` or None when the log lacks what it shows. Long flights are
decimated to ``MAX_POINTS`` per line; statistics come from every sample (logs.review).
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from logs import metrics
from logs.review import FlightReview, attitude_comparison, gps_innovations, mavlink_messages

MAX_POINTS = 3000  # SVG traces: a browser keeps only about 16 WebGL contexts per page
AXES = ("roll", "pitch", "yaw")
NED = ("north", "east", "down")
COLOURS = {"truth": "#000000", "estimate": "#1f77b4", "setpoint": "#2ca02c", "gps": "#ff7f0e"}
SEVERITY_COLOURS = {"emergency": "#8b0000", "alert": "#8b0000", "critical": "#d62728",
                    "error": "#d62728", "warning": "#ff7f0e", "notice": "#1f77b4",
                    "info": "#7f7f7f", "debug": "#c7c7c7"}  # fmt: skip
MODE_PALETTE = ("#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2",
                "#dbdb8d", "#9edae5")  # fmt: skip


def _every(n: int) -> slice:
    return slice(None, None, max(1, -(-n // MAX_POINTS)))


def _line(x, y, name: str, colour: str | None = None, **kw) -> go.Scatter:
    s = _every(len(x))
    return go.Scatter(x=np.asarray(x)[s], y=np.asarray(y)[s], name=name, mode="lines",
                        line={"color": colour, "width": kw.pop("width", 1.2)}, **kw)  # fmt: skip


def _time_figure(rows: int, title: str, titles=None, height: int | None = None) -> go.Figure:
    fig = make_subplots(rows=rows, cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=titles)  # fmt: skip
    fig.update_layout(title=title, height=height or 220 + 180 * rows, hovermode="x unified",
                      margin={"l": 60, "r": 20, "t": 60, "b": 40})  # fmt: skip
    fig.update_xaxes(title_text="time [s]", row=rows, col=1)
    return fig


def mode_bands(fig: go.Figure, review: FlightReview) -> None:
    """Shade each mode's span (as Flight Review does), its name on the band."""
    changes = review.mode_changes
    colours = _mode_colours(review)
    for i, change in enumerate(changes):
        end = changes[i + 1].t_s if i + 1 < len(changes) else review.log.duration_s
        fig.add_vrect(x0=change.t_s, x1=end, fillcolor=colours[change.label], opacity=0.18,
                      line_width=0, layer="below")  # fmt: skip


def _mode_colours(review: FlightReview) -> dict[str, str]:
    names = sorted({c.label for c in review.mode_changes})
    return {n: MODE_PALETTE[i % len(MODE_PALETTE)] for i, n in enumerate(names)}


# ---------------------------------------------------------------------------- figures
def trajectory(review: FlightReview) -> go.Figure | None:
    """Truth, the filter's estimate, raw GPS and the waypoints, north up (metres)."""
    tracks = [(review.truth, "truth"), (review.estimate, "estimate")]
    if all(t is None for t, _ in tracks) and review.gps is None:
        return None
    fig = go.Figure()
    if review.gps is not None and len(review.gps):
        s = _every(len(review.gps))
        fig.add_trace(go.Scatter(x=review.gps.ned_m[s, 1], y=review.gps.ned_m[s, 0],
                                   mode="markers", name="GPS", marker={"size": 3,
                                   "color": COLOURS["gps"]}))  # fmt: skip
    for track, name in tracks:
        if track is not None and len(track):
            s = _every(len(track))
            fig.add_trace(go.Scatter(x=track.ned_m[s, 1], y=track.ned_m[s, 0], name=name,
                                       mode="lines", line={"color": COLOURS[name]},
                                       text=np.round(track.t_s[s], 2),
                                       hovertemplate="t %{text} s"))  # fmt: skip
    points = [w for w in review.waypoints if w.ned_m is not None]
    if points:
        fig.add_trace(go.Scatter(x=[w.ned_m[1] for w in points], y=[w.ned_m[0] for w in points],
                                 mode="markers+lines+text", name="waypoints",
                                 text=[f"{w.seq} {w.kind}" for w in points],
                                 textposition="top right", line={"dash": "dash", "width": 1},
                                 marker={"symbol": "square-open", "size": 10,
                                         "color": COLOURS["setpoint"]}))  # fmt: skip
    track = review.truth if review.truth is not None else review.estimate
    if track is not None and len(track) and review.mode_changes:
        at = track.at(np.array([c.t_s for c in review.mode_changes]))
        ok = np.isfinite(at).all(axis=1)
        labels = [c.label for c, k in zip(review.mode_changes, ok, strict=True) if k]
        fig.add_trace(go.Scatter(x=at[ok, 1], y=at[ok, 0], mode="markers+text", text=labels,
                                 name="mode changes", textposition="bottom right",
                                 marker={"color": "#d62728", "size": 7}))  # fmt: skip
    fig.update_layout(title="Map: metres about home (north up)", height=650,
                      xaxis_title="east [m]", yaxis_title="north [m]")  # fmt: skip
    fig.update_yaxes(scaleanchor="x", scaleratio=1)
    return fig


def attitude(review: FlightReview) -> go.Figure | None:
    """Roll, pitch, yaw: estimate, truth and the controller's set point."""
    log = review.log
    if not log.has("estimate/attitude") or "euler_deg" not in log.topic("estimate/attitude"):
        return None
    att = log.topic("estimate/attitude")
    comparison = attitude_comparison(log)
    fig = _time_figure(3, "Attitude: estimate, truth, set point [deg]", AXES)
    sp = log.topic("setpoint") if log.has("setpoint") else None
    for k in range(3):
        show = k == 0
        if comparison is not None:
            t, _, ref = comparison
            fig.add_trace(_line(t, ref[:, k], "truth", COLOURS["truth"], legendgroup="truth",
                                showlegend=show), row=k + 1, col=1)  # fmt: skip
        fig.add_trace(_line(att.t_s, att["euler_deg"][:, k], "estimate", COLOURS["estimate"],
                            legendgroup="estimate", showlegend=show), row=k + 1, col=1)  # fmt: skip
        if sp is not None and np.ndim(sp.get("euler_deg")) == 2:
            fig.add_trace(_line(sp.t_s, sp["euler_deg"][:, k], "set point", COLOURS["setpoint"],
                                legendgroup="sp", showlegend=show), row=k + 1, col=1)  # fmt: skip
    mode_bands(fig, review)
    return fig


def rates(review: FlightReview) -> go.Figure | None:
    """Body rates p, q, r: the estimator's (bias removed) against truth. The log has no
    rate set point (the companion publishes the attitude set point only)."""
    log = review.log
    if not log.has("estimate/attitude") or "rates_rad_s" not in log.topic("estimate/attitude"):
        return None
    att = log.topic("estimate/attitude")
    fig = _time_figure(3, "Angular rates [deg/s] (no rate set point in this log)",
                       ("roll rate p", "pitch rate q", "yaw rate r"))  # fmt: skip
    truth = log.topic("truth") if log.has("truth") and "rates_rad_s" in log.topic("truth") else None
    for k in range(3):
        show = k == 0
        if truth is not None:
            fig.add_trace(_line(truth.t_s, np.degrees(truth["rates_rad_s"][:, k]), "truth",
                                COLOURS["truth"], legendgroup="t", showlegend=show),
                          row=k + 1, col=1)  # fmt: skip
        fig.add_trace(_line(att.t_s, np.degrees(att["rates_rad_s"][:, k]), "estimate",
                            COLOURS["estimate"], legendgroup="e", showlegend=show),
                      row=k + 1, col=1)  # fmt: skip
    mode_bands(fig, review)
    return fig


def vibration(review: FlightReview) -> go.Figure | None:
    """Power spectral density (Welch) of the accelerometer and the gyro per body axis:
    vibration shows as peaks (Flight Review's "Acceleration Power Spectral Density")."""
    from scipy.signal import welch

    log = review.log
    if not log.has("sensors/imu") or len(log.topic("sensors/imu")) < 64:
        return None
    imu = log.topic("sensors/imu")
    dt_s = float(np.median(np.diff(imu.t_s)))
    if not dt_s > 0:
        return None
    fig = make_subplots(rows=2, cols=1, subplot_titles=(
        "accelerometer [(m/s^2)^2/Hz]", "gyro [(rad/s)^2/Hz]"))  # fmt: skip
    for row, (field, colours) in enumerate(
        (
            ("accel_mps2", ("#1f77b4", "#ff7f0e", "#2ca02c")),
            ("gyro_rad_s", ("#1f77b4", "#ff7f0e", "#2ca02c")),
        )
    ):
        data = np.asarray(imu[field], dtype=float)
        for k, axis in enumerate("xyz"):
            x = data[:, k][np.isfinite(data[:, k])]
            freq_hz, psd = welch(x - x.mean(), fs=1.0 / dt_s, nperseg=min(256, len(x)))
            fig.add_trace(go.Scatter(x=freq_hz, y=psd, name=f"{field} {axis}",
                                     line={"color": colours[k], "width": 1.2}),
                          row=row + 1, col=1)  # fmt: skip
    fig.update_yaxes(type="log")
    fig.update_xaxes(title_text="frequency [Hz]", row=2, col=1)
    fig.update_layout(title=f"Vibration: IMU spectra (IMU at {1 / dt_s:.0f} Hz)", height=600)
    return fig


def gps_quality(review: FlightReview) -> go.Figure | None:
    """GPS accuracy (eph, epv, 1 sigma), satellites used and the fix type."""
    log = review.log
    if not log.has("sensors/gps"):
        return None
    g = log.topic("sensors/gps")
    fig = _time_figure(2, "GPS accuracy and satellites", ("accuracy [m]", "satellites, fix"))
    for name, colour in (("eph_m", "#1f77b4"), ("epv_m", "#ff7f0e")):
        if name in g:
            fig.add_trace(_line(g.t_s, g[name], name, colour), row=1, col=1)
    for name, colour in (("satellites_visible", "#2ca02c"), ("fix_type", "#7f7f7f")):
        if name in g:
            fig.add_trace(_line(g.t_s, g[name], name, colour, line_shape="hv"), row=2, col=1)
    mode_bands(fig, review)
    return fig


def innovations(review: FlightReview) -> go.Figure | None:
    """GPS fix minus the filter's prior, with the 1-sigma bound sqrt(P + R)."""
    result = gps_innovations(review)
    if result is None or len(result[0]) == 0:
        return None
    t, y, sigma = result
    fig = _time_figure(3, "GPS filter innovations (fix - prior) and 1-sigma bounds [m]", NED)
    for k in range(3):
        show = k == 0
        fig.add_trace(go.Scatter(x=t, y=y[:, k], mode="markers", marker={"size": 3},
                                   name="innovation", legendgroup="i", showlegend=show,
                                   marker_color=COLOURS["estimate"]), row=k + 1, col=1)  # fmt: skip
        for sign in (1, -1):
            fig.add_trace(_line(t, sign * sigma[:, k], "1 sigma", "#d62728", legendgroup="s",
                                showlegend=show and sign == 1), row=k + 1, col=1)  # fmt: skip
    mode_bands(fig, review)
    return fig


def altitude(review: FlightReview) -> go.Figure | None:
    """Height above home from every source, and the set point."""
    log = review.log
    fig = _time_figure(1, "Altitude above home [m]", height=420)
    drawn = 0
    for track, name in ((review.truth, "truth"), (review.estimate, "estimate"),
                        (review.gps, "gps")):  # fmt: skip
        if track is not None and len(track):
            fig.add_trace(_line(track.t_s, -track.ned_m[:, 2], name, COLOURS[name]))
            drawn += 1
    if log.has("sensors/baro") and "pressure_alt_m" in log.topic("sensors/baro"):
        b = log.topic("sensors/baro")
        alt = np.asarray(b["pressure_alt_m"], dtype=float)
        first = alt[np.isfinite(alt)][:1]
        if len(first):
            fig.add_trace(_line(b.t_s, alt - first[0], "baro (change)", "#9467bd"))
            drawn += 1
    if log.has("setpoint") and np.ndim(log.topic("setpoint").get("pos_ned_m")) == 2:
        sp = log.topic("setpoint")
        fig.add_trace(_line(sp.t_s, -sp["pos_ned_m"][:, 2], "set point", COLOURS["setpoint"],
                            line_dash="dash"))  # fmt: skip
        drawn += 1
    if not drawn:
        return None
    mode_bands(fig, review)
    return fig


def thrust_and_motors(review: FlightReview) -> go.Figure | None:
    """Motor outputs (ESC pulses, motors 1-4: front, left, back, right) and the
    collective thrust set point."""
    log = review.log
    if not log.has("actuators") or "pulse_ms" not in log.topic("actuators"):
        return None
    act = log.topic("actuators")
    fig = _time_figure(2, "Thrust and motor outputs", ("motor pulses [ms]", "thrust set point [N]"))
    pulses = np.asarray(act["pulse_ms"], dtype=float)
    for k, name in enumerate(("1 front", "2 left", "3 back", "4 right")[: pulses.shape[1]]):
        fig.add_trace(_line(act.t_s, pulses[:, k], f"motor {name}", width=1.0), row=1, col=1)
    if log.has("setpoint") and "thrust_n" in log.topic("setpoint"):
        sp = log.topic("setpoint")
        fig.add_trace(_line(sp.t_s, sp["thrust_n"], "thrust set point", COLOURS["setpoint"]),
                      row=2, col=1)  # fmt: skip
    mode_bands(fig, review)
    return fig


def battery(review: FlightReview) -> go.Figure | None:
    """Battery voltage, current and remaining charge from the vehicle's SYS_STATUS."""
    status = [(t, m) for t, d, m in mavlink_messages(review.log, {"SYS_STATUS"}) if d != "rx"]
    if not status:
        return None
    t = np.array([s[0] for s in status])
    volts = np.array([m.voltage_battery / 1000.0 if m.voltage_battery != 65535 else np.nan
                      for _, m in status])  # fmt: skip
    amps = np.array([m.current_battery / 100.0 if m.current_battery >= 0 else np.nan
                     for _, m in status])  # fmt: skip
    remaining = np.array([m.battery_remaining if m.battery_remaining >= 0 else np.nan
                          for _, m in status])  # fmt: skip
    fig = _time_figure(3, "Battery (SYS_STATUS)", ("voltage [V]", "current [A]", "remaining [%]"))
    fig.add_trace(_line(t, volts, "voltage", "#1f77b4"), row=1, col=1)
    fig.add_trace(_line(t, amps, "current", "#ff7f0e"), row=2, col=1)
    fig.add_trace(_line(t, remaining, "remaining", "#2ca02c"), row=3, col=1)
    mode_bands(fig, review)
    return fig


def attitude_error_correlation(review: FlightReview) -> go.Figure | None:
    """The attitude error's normalised autocorrelation with the 95 % white-noise band
    (report fig. 8.3)."""
    comparison = attitude_comparison(review.log)
    if comparison is None or len(comparison[0]) < 4:
        return None
    t, est, ref = comparison
    err = metrics.attitude_errors_deg(est, ref)
    dt_s = float(np.median(np.diff(t)))
    if not dt_s > 0:
        return None
    max_lag = int(min(5.0 / dt_s, len(t) // 2))
    fig = _time_figure(3, "Attitude error: normalised cross-correlation (fig. 8.3)", AXES)
    for k in range(3):
        lags, rho = metrics.error_autocorrelation(err[:, k], max_lag)
        band = 1.96 / np.sqrt(max(int(np.isfinite(err[:, k]).sum()), 1))
        fig.add_trace(_line(lags * dt_s, rho, f"{AXES[k]} error", "#9467bd"), row=k + 1, col=1)
        fig.add_hrect(y0=-band, y1=band, fillcolor="#2ca02c", opacity=0.2, line_width=0,
                      row=k + 1, col=1)  # fmt: skip
    fig.update_xaxes(title_text="lag [s]", row=3, col=1)
    return fig


def timeline(review: FlightReview) -> go.Figure | None:
    """Modes as the ground station names them (hatched: disarmed) and every event,
    labelled, coloured by severity; hover for the text."""
    if not review.mode_changes and not review.events:
        return None
    fig = go.Figure()
    colours = _mode_colours(review)
    changes = review.mode_changes
    seen = set()
    for i, c in enumerate(changes):
        end = changes[i + 1].t_s if i + 1 < len(changes) else review.log.duration_s
        name = c.label + ("" if c.armed else " (disarmed)")
        fig.add_trace(go.Bar(x=[end - c.t_s], y=["mode"], base=[c.t_s], orientation="h",
                             name=c.label, legendgroup=c.label, showlegend=c.label not in seen,
                             marker={"color": colours[c.label],
                                     "pattern": {"shape": "" if c.armed else "/"}},
                             hovertext=f"{name}: {c.t_s:.2f} - {end:.2f} s ({c.mode})",
                             hoverinfo="text", text=c.label, textposition="inside"))  # fmt: skip
        seen.add(c.label)
    events = review.events
    if events:
        fig.add_trace(go.Scatter(
            x=[e.t_s for e in events], y=["events"] * len(events), mode="markers+text",
            text=[e.text[:24] for e in events], textposition="top center",
            textfont={"size": 9}, name="events",
            marker={"color": [SEVERITY_COLOURS.get(e.severity, "#000") for e in events],
                    "symbol": "line-ns-open", "size": 16, "line": {"width": 2}},
            hovertext=[f"{e.t_s:.2f} s {e.severity} [{e.source}]: {e.text}" for e in events],
            hoverinfo="text"))  # fmt: skip
    fig.update_layout(title="Modes (as the ground station names them) and events", height=330,
                      barmode="overlay", xaxis_title="time [s]")  # fmt: skip
    return fig


PLOTS = (
    ("trajectory", "Map", trajectory),
    ("timeline", "Modes and events", timeline),
    ("attitude", "Attitude", attitude),
    ("rates", "Angular rates", rates),
    ("vibration", "Vibration (IMU spectra)", vibration),
    ("thrust_motors", "Thrust and motor outputs", thrust_and_motors),
    ("altitude", "Altitude", altitude),
    ("gps_quality", "GPS accuracy and satellites", gps_quality),
    ("gps_innovations", "GPS filter innovations", innovations),
    ("battery", "Battery", battery),
    ("attitude_error_xcorr", "Attitude error cross-correlation (fig. 8.3)",
     attitude_error_correlation),
)  # fmt: skip
