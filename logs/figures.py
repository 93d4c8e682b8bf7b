"""The report's figures, one function per figure, each returning a matplotlib Figure (or
None when the log lacks what it shows). Drawn with the Agg backend, no display needed.

Long flights are decimated to at most ``MAX_POINTS`` points per line (every k-th
sample); statistics are computed on every sample before that (logs.review).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from logs import metrics  # noqa: E402
from logs.review import (  # noqa: E402
    ATTITUDE_SETTLE_S,
    FlightReview,
    Track,
    attitude_comparison,
    gps_innovations,
)

MAX_POINTS = 4000
AXES = ("roll", "pitch", "yaw")
NED = ("north", "east", "down")
XCORR_MAX_LAG_S = 5.0
_SEVERITY_COLOURS = {
    "emergency": "darkred",
    "alert": "darkred",
    "critical": "red",
    "error": "red",
    "warning": "orange",
    "notice": "tab:blue",
    "info": "tab:gray",
    "debug": "lightgray",
}


def decimate(n: int, max_points: int = MAX_POINTS) -> slice:
    """A stride that keeps at most ``max_points`` of ``n`` samples."""
    return slice(None, None, max(1, -(-n // max_points)))


def _mode_lines(ax, review: FlightReview) -> None:
    for change in review.mode_changes[1:]:
        ax.axvline(change.t_s, color="0.8", lw=0.8, zorder=0)


def _figure(rows: int, cols: int, height: float, title: str) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(rows, cols, figsize=(11, height), squeeze=False, sharex="col")
    fig.suptitle(title)
    return fig, axes


def trajectory(review: FlightReview) -> Figure | None:
    """The map, north up, east right (metres about home): truth, the GPS filter's
    estimate, raw GPS fixes, the waypoints and where the mode changed."""
    estimate = review.estimate
    if estimate is not None and review.estimate_valid is not None:  # valid estimates only
        estimate = Track(estimate.t_s[review.estimate_valid], estimate.ned_m[review.estimate_valid])
    tracks = [(review.truth, "truth", "k", 1.4), (estimate, "GPS filter", "tab:blue", 1.0)]
    if all(t is None for t, *_ in tracks) and review.gps is None:
        return None
    fig, ax = plt.subplots(figsize=(9, 8))
    if review.gps is not None and len(review.gps):
        s = decimate(len(review.gps))
        ax.plot(review.gps.ned_m[s, 1], review.gps.ned_m[s, 0], ".", ms=2.5, color="tab:orange",
                label="raw GPS", alpha=0.6)  # fmt: skip
    for track, label, colour, lw in tracks:
        if track is not None and len(track):
            s = decimate(len(track))
            ax.plot(track.ned_m[s, 1], track.ned_m[s, 0], color=colour, lw=lw, label=label)
    points = [w for w in review.waypoints if w.ned_m is not None]
    if points:
        ax.plot([w.ned_m[1] for w in points], [w.ned_m[0] for w in points], "s--",
                color="tab:green", ms=7, mfc="none", lw=0.8, label="waypoints")  # fmt: skip
        for w in points:
            ax.annotate(str(w.seq), (w.ned_m[1], w.ned_m[0]), textcoords="offset points",
                        xytext=(6, 6), color="tab:green")  # fmt: skip
    ax.plot([0], [0], "k^", ms=8, label="home")
    track = review.truth if review.truth is not None else review.estimate
    if track is not None and len(track) and review.mode_changes:
        times = np.array([c.t_s for c in review.mode_changes])
        at = track.at(times)
        ok = np.isfinite(at).all(axis=1)
        ax.plot(at[ok, 1], at[ok, 0], "o", color="tab:red", ms=5, label="mode change")
        kept = [c for c, keep in zip(review.mode_changes, ok, strict=True) if keep]
        for change, p in zip(kept, at[ok], strict=True):
            ax.annotate(change.mode, (p[1], p[0]), textcoords="offset points", xytext=(5, -12),
                        fontsize=8, color="tab:red")  # fmt: skip
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Trajectory (NED about home)")
    return fig


def attitude(review: FlightReview) -> Figure | None:
    """Estimated attitude against truth per axis, and the error (estimate - truth,
    yaw wrapped)."""
    comparison = attitude_comparison(review.log)
    if comparison is None:
        return _attitude_only(review)
    t, est, ref = comparison
    err = metrics.attitude_errors_deg(est, ref)
    fig, axes = _figure(3, 2, 8, "Attitude: estimate against truth")
    s = decimate(len(t))
    for k, name in enumerate(AXES):
        ax = axes[k, 0]
        ax.plot(t[s], ref[s, k], "k", lw=1.0, label="truth")
        ax.plot(t[s], est[s, k], color="tab:blue", lw=0.8, label="estimate")
        ax.set_ylabel(f"{name} [deg]")
        ax = axes[k, 1]
        ax.plot(t[s], err[s, k], color="tab:red", lw=0.7)
        ax.set_ylabel(f"{name} error [deg]")
        settled = err[t >= t[0] + ATTITUDE_SETTLE_S, k]
        ax.set_title(f"RMSE {metrics.rmse(settled):.3f} deg (after {ATTITUDE_SETTLE_S:g} s)",
                     fontsize=9)  # fmt: skip
        for a in axes[k]:
            _mode_lines(a, review)
            a.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def _attitude_only(review: FlightReview) -> Figure | None:
    log = review.log
    if not log.has("estimate/attitude") or "euler_deg" not in log.topic("estimate/attitude"):
        return None
    att = log.topic("estimate/attitude")
    fig, axes = _figure(3, 1, 7, "Attitude estimate (no truth in this log)")
    s = decimate(len(att))
    for k, name in enumerate(AXES):
        axes[k, 0].plot(att.t_s[s], att["euler_deg"][s, k], color="tab:blue", lw=0.8)
        axes[k, 0].set_ylabel(f"{name} [deg]")
        axes[k, 0].grid(True, alpha=0.3)
        _mode_lines(axes[k, 0], review)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def attitude_error_correlation(review: FlightReview) -> Figure | None:
    """The attitude error's cross-correlation with itself, normalised to 1 at lag 0
    (report fig. 8.3): white, uncorrelated errors stay inside the 95 % band
    +-1.96/sqrt(N) everywhere but the centre."""
    comparison = attitude_comparison(review.log)
    if comparison is None or len(comparison[0]) < 4:
        return None
    t, est, ref = comparison
    err = metrics.attitude_errors_deg(est, ref)
    dt_s = float(np.median(np.diff(t)))
    if not dt_s > 0:
        return None
    max_lag = int(min(XCORR_MAX_LAG_S / dt_s, len(t) // 2))
    fig, axes = _figure(3, 1, 7, "Attitude error: normalised cross-correlation (fig. 8.3)")
    for k, name in enumerate(AXES):
        lags, rho = metrics.error_autocorrelation(err[:, k], max_lag)
        n = int(np.isfinite(err[:, k]).sum())
        ax = axes[k, 0]
        ax.plot(lags * dt_s, rho, color="tab:purple", lw=0.9)
        band = 1.96 / np.sqrt(max(n, 1))
        ax.axhspan(-band, band, color="tab:green", alpha=0.2, label="95 % white-noise band")
        ax.set_ylabel(f"{name}")
        ax.set_ylim(-1.05, 1.05)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("lag [s]")
    return fig


def innovations(review: FlightReview) -> Figure | None:
    """GPS fix minus the filter's prior estimate per NED axis, with the 1-sigma bound
    sqrt(P + R) (logs.review.gps_innovations)."""
    result = gps_innovations(review)
    if result is None or len(result[0]) == 0:
        return None
    t, y, sigma = result
    fig, axes = _figure(3, 1, 7, "GPS filter innovations (fix - prior) and 1-sigma bounds")
    s = decimate(len(t))
    for k, name in enumerate(NED):
        ax = axes[k, 0]
        ax.plot(t[s], y[s, k], ".", ms=2.5, color="tab:blue", label="innovation")
        ax.plot(t[s], sigma[s, k], color="tab:red", lw=0.8, label="+-1 sigma")
        ax.plot(t[s], -sigma[s, k], color="tab:red", lw=0.8)
        inside = np.abs(y[:, k]) <= sigma[:, k]
        known = np.isfinite(sigma[:, k])
        if known.any():
            ax.set_title(f"{100 * inside[known].mean():.0f} % inside 1 sigma", fontsize=9)
        ax.set_ylabel(f"{name} [m]")
        ax.grid(True, alpha=0.3)
        _mode_lines(ax, review)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def tracking(review: FlightReview) -> Figure | None:
    """Set points against the estimates the controller saw: position and attitude."""
    log = review.log
    if not log.has("setpoint"):
        return None
    sp = log.topic("setpoint")
    fig, axes = _figure(3, 2, 8, "Set-point tracking")
    s = decimate(len(sp))
    pos = sp.get("pos_ned_m")
    euler = sp.get("euler_deg")
    for k, name in enumerate(NED):
        ax = axes[k, 0]
        if pos is not None and np.ndim(pos) == 2:
            ax.plot(sp.t_s[s], pos[s, k], color="tab:green", lw=1.0, label="set point")
        if review.estimate is not None:
            e = decimate(len(review.estimate))
            ax.plot(review.estimate.t_s[e], review.estimate.ned_m[e, k], color="tab:blue",
                    lw=0.8, label="estimate")  # fmt: skip
        ax.set_ylabel(f"{name} [m]")
    if log.has("estimate/attitude") and "euler_deg" in log.topic("estimate/attitude"):
        att = log.topic("estimate/attitude")
        a = decimate(len(att))
        for k in range(len(AXES)):
            axes[k, 1].plot(att.t_s[a], att["euler_deg"][a, k], color="tab:blue", lw=0.8,
                            label="estimate")  # fmt: skip
    for k, name in enumerate(AXES):
        if euler is not None and np.ndim(euler) == 2:
            axes[k, 1].plot(sp.t_s[s], euler[s, k], color="tab:green", lw=1.0, label="set point")
        axes[k, 1].set_ylabel(f"{name} [deg]")
    for a in axes.ravel():
        a.grid(True, alpha=0.3)
        _mode_lines(a, review)
    axes[0, 0].legend(fontsize=8)
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def altitude(review: FlightReview) -> Figure | None:
    """Height above home from every source: truth, filter, GPS, barometer (its change
    since the first sample), sonar (range), set point."""
    log = review.log
    fig, ax = plt.subplots(figsize=(11, 4.5))
    drawn = 0
    for track, label, style in (
        (review.truth, "truth", dict(color="k", lw=1.3)),
        (review.estimate, "GPS filter", dict(color="tab:blue", lw=0.9)),
        (review.gps, "GPS", dict(color="tab:orange", ls="none", marker=".", ms=2.5)),
    ):
        if track is not None and len(track):
            s = decimate(len(track))
            ax.plot(track.t_s[s], -track.ned_m[s, 2], label=label, **style)
            drawn += 1
    if log.has("sensors/baro") and "pressure_alt_m" in log.topic("sensors/baro"):
        b = log.topic("sensors/baro")
        alt = np.asarray(b["pressure_alt_m"], dtype=float)
        first = alt[np.isfinite(alt)][:1]
        if len(first):
            s = decimate(len(b))
            ax.plot(b.t_s[s], alt[s] - first[0], color="tab:purple", lw=0.7, label="baro (change)")
            drawn += 1
    if log.has("sensors/sonar") and "distance_m" in log.topic("sensors/sonar"):
        so = log.topic("sensors/sonar")
        s = decimate(len(so))
        ax.plot(so.t_s[s], so["distance_m"][s], ".", ms=2, color="tab:brown", label="sonar")
        drawn += 1
    if log.has("setpoint"):
        sp = log.topic("setpoint")
        pos = sp.get("pos_ned_m")
        if pos is not None and np.ndim(pos) == 2:
            s = decimate(len(sp))
            ax.plot(sp.t_s[s], -pos[s, 2], color="tab:green", lw=1.0, ls="--", label="set point")
            drawn += 1
    if not drawn:
        plt.close(fig)
        return None
    _mode_lines(ax, review)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("height above home [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    ax.set_title("Altitude")
    return fig


def motors(review: FlightReview) -> Figure | None:
    """ESC pulse widths of motors 1-4 (front, left, back, right)."""
    log = review.log
    if not log.has("actuators") or "pulse_ms" not in log.topic("actuators"):
        return None
    act = log.topic("actuators")
    pulses = np.asarray(act["pulse_ms"], dtype=float)
    fig, ax = plt.subplots(figsize=(11, 4))
    s = decimate(len(act))
    for k, name in enumerate(("1 front", "2 left", "3 back", "4 right")[: pulses.shape[1]]):
        ax.plot(act.t_s[s], pulses[s, k], lw=0.7, label=f"motor {name}")
    _mode_lines(ax, review)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pulse [ms]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title("Motor pulses")
    return fig


def timeline(review: FlightReview) -> Figure | None:
    """Modes (coloured spans, hatched when disarmed) and events (ticks by severity)."""
    if not review.mode_changes and not review.events:
        return None
    fig, ax = plt.subplots(figsize=(11, 2.8))
    end = max(review.log.duration_s, 1e-3)
    names = sorted({c.mode for c in review.mode_changes})
    colours = {n: plt.get_cmap("tab10")(i % 10) for i, n in enumerate(names)}
    for i, change in enumerate(review.mode_changes):
        stop = review.mode_changes[i + 1].t_s if i + 1 < len(review.mode_changes) else end
        ax.barh(1, stop - change.t_s, left=change.t_s, height=0.6, color=colours[change.mode],
                hatch="" if change.armed else "//", edgecolor="white", lw=0)  # fmt: skip
    for n in names:
        ax.barh(1, 0, color=colours[n], label=n)
    for e in review.events:
        ax.plot([e.t_s, e.t_s], [-0.3, 0.3], color=_SEVERITY_COLOURS.get(e.severity, "k"), lw=1)
    ax.set_yticks([0, 1], ["events", "mode"])
    ax.set_ylim(-0.6, 1.6)
    ax.set_xlim(0, end)
    ax.set_xlabel("time [s]")
    if names:
        ax.legend(fontsize=8, ncol=min(len(names), 6), loc="upper right")
    ax.set_title("Modes (hatched: disarmed) and events")
    fig.tight_layout()
    return fig


FIGURES = (
    ("trajectory", "Trajectory", trajectory),
    ("attitude", "Attitude against truth", attitude),
    ("attitude_error_xcorr", "Attitude error cross-correlation (fig. 8.3)",
     attitude_error_correlation),
    ("gps_innovations", "GPS filter innovations", innovations),
    ("tracking", "Set-point tracking", tracking),
    ("altitude", "Altitude", altitude),
    ("motors", "Motor pulses", motors),
    ("timeline", "Modes and events", timeline),
)  # fmt: skip
