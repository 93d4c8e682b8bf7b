"""Tuning the filters against a reference angle (the report's potentiometer, 4.2, 4.3,
6.4; any ground truth will do).

- ``cf1_response`` / ``cf2_response``: the complementary filters on one angle, as the
  difference equations (4.7) and (4.16), run by scipy.signal.lfilter; the same transfer
  functions as the online filters (tests check this).
- ``lag_samples``: the lag that maximises the cross-correlation (4.21).
- ``tune_cf1`` / ``tune_cf2``: grid search on tau, or on (Kp, Ki) (Algorithms 1 and 2):
  filter, remove the lag found by cross-correlation, keep the smallest RMSE (4.20);
  optionally reject filters whose lag exceeds max_lag_s (the report's footnote to 4.3).
- ``fit_cf2_least_squares``: (Kp, Ki) by least squares, (4.18)-(4.19) corrected.
- ``tune_kalman``: a search on one Q parameter of a Kalman filter with R fixed (6.4,
  19.3: "it is the ratio Q/R that matters"), by golden-section search in log space.

Inputs per angle: theta_a (the accelerometer's or compass's angle), rate (the gyro's
Euler-angle rate for that angle, rad/s), reference (rad), all sampled every dt_s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.signal import correlate, lfilter

from companion.attitude.base import positive


def _signals(*arrays) -> list[np.ndarray]:
    out = [np.asarray(a, dtype=float) for a in arrays]
    n = len(out[0])
    for a in out:
        if a.ndim != 1 or len(a) != n:
            raise ValueError(
                f"signals must be 1-D and of equal length, got {[x.shape for x in out]}"
            )
        if not np.isfinite(a).all():
            raise ValueError("signals contain NaN or infinite values")
    if n < 10:
        raise ValueError(f"need at least 10 samples, got {n}")
    return out


def cf1_response(theta_a, rate, dt_s: float, tau_s: float) -> np.ndarray:
    """(4.7): (Ts + 2 tau) th[k] = Ts (a[k] + a[k-1]) + tau Ts (w[k] + w[k-1])
    - (Ts - 2 tau) th[k-1], from rest (zero initial state)."""
    den = [dt_s + 2 * tau_s, dt_s - 2 * tau_s]
    return lfilter([dt_s, dt_s], den, theta_a) + lfilter([tau_s * dt_s] * 2, den, rate)


def cf2_response(theta_a, rate, dt_s: float, kp: float, ki: float) -> np.ndarray:
    """(4.16) with eta = Ki Ts^2 + 2 Kp Ts, Gamma = Ki Ts^2 - 2 Kp Ts, xi = 2 Ki Ts^2."""
    eta = ki * dt_s * dt_s + 2 * kp * dt_s
    gamma = ki * dt_s * dt_s - 2 * kp * dt_s
    xi = 2 * ki * dt_s * dt_s
    den = [eta + 4, xi - 8, gamma + 4]
    return lfilter([eta, xi, gamma], den, theta_a) + lfilter([2 * dt_s, 0.0, -2 * dt_s], den, rate)


def lag_samples(estimate, reference, max_lag: int | None = None) -> int:
    """Samples by which estimate lags reference: the peak of their cross-correlation
    (4.21), taken on the signals with their means removed (positive: estimate late)."""
    e = np.asarray(estimate, dtype=float) - np.mean(estimate)
    r = np.asarray(reference, dtype=float) - np.mean(reference)
    c = correlate(e, r, mode="full", method="fft")
    lags = np.arange(-len(r) + 1, len(e))
    if max_lag is not None:
        keep = np.abs(lags) <= max_lag
        c, lags = c[keep], lags[keep]
    return int(lags[np.argmax(c)])


def rmse_after_lag(estimate, reference, lag: int) -> float:
    """RMSE (4.20) of the estimate shifted back by lag samples against the reference."""
    e = np.asarray(estimate, dtype=float)
    r = np.asarray(reference, dtype=float)
    if lag > 0:
        e, r = e[lag:], r[: len(r) - lag]
    elif lag < 0:
        e, r = e[: len(e) + lag], r[-lag:]
    return float(np.sqrt(np.mean((e - r) ** 2)))


@dataclass(frozen=True)
class GridResult:
    best: dict[str, float]  # the chosen parameters
    rmse: float  # at the best point, after lag removal (4.20)
    lag_s: float  # at the best point (4.21)
    grid: dict[str, np.ndarray]  # the parameter axes
    rmse_grid: np.ndarray  # RMSE at every grid point (NaN where the lag was too long)
    lag_grid_s: np.ndarray


def _score(theta_f, reference, skip, max_lag_samples, remove_lag, limit_samples):
    f, r = theta_f[skip:], reference[skip:]
    lag = lag_samples(f, r, limit_samples)
    if max_lag_samples is not None and abs(lag) > max_lag_samples:
        return math.nan, lag
    return rmse_after_lag(f, r, lag if remove_lag else 0), lag


def tune_cf1(
    theta_a,
    rate,
    reference,
    dt_s: float,
    *,
    taus_s: Sequence[float] | None = None,
    max_lag_s: float | None = None,
    remove_lag: bool = True,
    settle_s: float = 2.0,
) -> GridResult:
    """Grid search on the first-order filter's tau (Algorithm 1 with one parameter)."""
    positive("dt_s", dt_s)
    theta_a, rate, reference = _signals(theta_a, rate, reference)
    taus = np.geomspace(0.02, 5.0, 120) if taus_s is None else np.asarray(taus_s, dtype=float)
    skip = min(len(reference) // 2, int(settle_s / dt_s))
    max_lag = None if max_lag_s is None else int(round(max_lag_s / dt_s))
    limit = int(round(2.0 / dt_s))  # look for the correlation peak within +-2 s
    rmse, lag = np.empty(len(taus)), np.empty(len(taus))
    for i, tau in enumerate(taus):
        th = cf1_response(theta_a, rate, dt_s, tau)
        rmse[i], lag[i] = _score(th, reference, skip, max_lag, remove_lag, limit)
    if np.isnan(rmse).all():
        raise ValueError(f"no tau meets max_lag_s={max_lag_s}")
    i = int(np.nanargmin(rmse))
    return GridResult(
        best={"tau_s": float(taus[i])},
        rmse=float(rmse[i]),
        lag_s=float(lag[i] * dt_s),
        grid={"tau_s": taus},
        rmse_grid=rmse,
        lag_grid_s=lag * dt_s,
    )


def tune_cf2(
    theta_a,
    rate,
    reference,
    dt_s: float,
    *,
    kp_values: Sequence[float] | None = None,
    ki_values: Sequence[float] | None = None,
    max_lag_s: float | None = None,
    remove_lag: bool = True,
    settle_s: float = 2.0,
) -> GridResult:
    """Grid search on (Kp, Ki) (Algorithms 1 and 2, E.1.3): for each pair run (4.16),
    find the lag by cross-correlation (4.21), remove it, keep the smallest RMSE (4.20).
    Algorithm 2 uses a 1000 x 1000 linear grid up to 50; the default here is 40 x 40
    logarithmic from 0.05 to 50, which covers the same range."""
    positive("dt_s", dt_s)
    theta_a, rate, reference = _signals(theta_a, rate, reference)
    kps = np.geomspace(0.05, 50, 40) if kp_values is None else np.asarray(kp_values, float)
    kis = np.geomspace(0.05, 50, 40) if ki_values is None else np.asarray(ki_values, float)
    skip = min(len(reference) // 2, int(settle_s / dt_s))
    max_lag = None if max_lag_s is None else int(round(max_lag_s / dt_s))
    limit = int(round(2.0 / dt_s))
    rmse = np.empty((len(kps), len(kis)))
    lag = np.empty((len(kps), len(kis)))
    for i, kp in enumerate(kps):
        for j, ki in enumerate(kis):
            th = cf2_response(theta_a, rate, dt_s, kp, ki)
            rmse[i, j], lag[i, j] = _score(th, reference, skip, max_lag, remove_lag, limit)
    if np.isnan(rmse).all():
        raise ValueError(f"no (Kp, Ki) meets max_lag_s={max_lag_s}")
    i, j = np.unravel_index(int(np.nanargmin(rmse)), rmse.shape)
    return GridResult(
        best={"kp": float(kps[i]), "ki": float(kis[j])},
        rmse=float(rmse[i, j]),
        lag_s=float(lag[i, j] * dt_s),
        grid={"kp": kps, "ki": kis},
        rmse_grid=rmse,
        lag_grid_s=lag * dt_s,
    )


@dataclass(frozen=True)
class LeastSquaresFit:
    kp: float
    ki: float
    initial_integral: float  # the integral state at t = 0 (minus the initial gyro bias)
    residual_rms: float


def fit_cf2_least_squares(theta_a, rate, reference, dt_s: float) -> LeastSquaresFit:
    """(Kp, Ki) of d(theta)/dt = w + Kp e + Ki int(e) with theta = the reference
    (4.17, 4.18) and e = theta_a - theta_ref, by least squares (4.19).

    As printed, (4.18) writes A_f with (w_g - theta_p) and B_f = theta_p' - w_g with the
    wrong sign; docs/SEED_NOTES.md: A_f = [e, int e dt] and B_f = d(theta_p)/dt - w. The integral
    starts at an unknown value (the gyro bias at t = 0), so a constant column is added.
    The equation is taken between samples, as the trapezoidal rule (Tustin) does:
    (theta_p[k+1] - theta_p[k]) / Ts - mean(w) = Kp mean(e) + Ki mean(int e) + c, with the
    means over the two samples; a central-difference derivative against e[k] would
    halve Kp on noisy data (the noise in e is white, the derivative averages it).
    """
    positive("dt_s", dt_s)
    theta_a, rate, reference = _signals(theta_a, rate, reference)
    e = theta_a - reference
    integral = cumulative_trapezoid(e, dx=dt_s, initial=0.0)

    def mid(v):
        return 0.5 * (v[1:] + v[:-1])

    a_f = np.column_stack([mid(e), mid(integral), np.ones(len(e) - 1)])  # (4.18), fixed
    b_f = np.diff(reference) / dt_s - mid(rate)
    sol, *_ = np.linalg.lstsq(a_f, b_f, rcond=None)  # (4.19)
    res = b_f - a_f @ sol
    return LeastSquaresFit(
        float(sol[0]), float(sol[1]), float(sol[2]), float(np.sqrt(np.mean(res**2)))
    )


@dataclass(frozen=True)
class KalmanTuning:
    value: float  # the chosen parameter value
    rmse: float  # the objective there
    evaluated: list[tuple[float, float]]  # (value, objective) in the order tried


def tune_kalman(
    objective: Callable[[float], float], lo: float, hi: float, *, iterations: int = 14
) -> KalmanTuning:
    """Minimise objective(q) over lo <= q <= hi by golden-section search on log(q): the
    report's "binary search using the ratio Q/R" (6.4), R fixed at its measured value.

    objective(q) runs the filter with that Q parameter and returns an error against the
    reference (e.g. tilt RMSE); see ``kalman_objective``.
    """
    positive("lo", lo)
    positive("hi", hi)
    if not lo < hi:
        raise ValueError(f"need lo < hi, got {lo}, {hi}")
    evaluated: list[tuple[float, float]] = []
    cache: dict[float, float] = {}

    def f(x: float) -> float:
        if x not in cache:
            cache[x] = float(objective(math.exp(x)))
            evaluated.append((math.exp(x), cache[x]))
        return cache[x]

    a, b = math.log(lo), math.log(hi)
    invphi = (math.sqrt(5) - 1) / 2
    c, d = b - invphi * (b - a), a + invphi * (b - a)
    for _ in range(iterations):
        if f(c) < f(d):
            b, d = d, c
            c = b - invphi * (b - a)
        else:
            a, c = c, d
            d = a + invphi * (b - a)
    best = min(evaluated, key=lambda v: v[1])
    return KalmanTuning(best[0], best[1], evaluated)


def kalman_objective(
    make: Callable[[float], object],
    gyro,
    accel,
    reference_quat,
    dt_s: float,
    *,
    mag=None,
    settle_s: float = 2.0,
) -> Callable[[float], float]:
    """An objective for tune_kalman: build the estimator with make(q), run it over the
    recording and return the RMSE (deg) of its tilt against the reference quaternions
    (body -> NED)."""
    gyro = np.asarray(gyro, dtype=float)
    accel = np.asarray(accel, dtype=float)
    ref = np.asarray(reference_quat, dtype=float)
    skip = int(settle_s / dt_s)
    w, x, y, z = ref.T
    ref_down = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1)

    def run(q: float) -> float:
        est = make(q)
        downs = []
        for k in range(len(gyro)):
            m = None if mag is None else mag[k]
            o = est.update(gyro[k], accel[k], m, dt_s=dt_s)
            w, x, y, z = o.quat_wxyz
            downs.append((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))
        cos = np.clip(np.einsum("ij,ij->i", np.array(downs), ref_down), -1, 1)[skip:]
        return float(np.degrees(np.sqrt(np.mean(np.arccos(cos) ** 2))))

    return run
