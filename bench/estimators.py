"""Attitude estimator benchmark: the report's five estimators against VQF, Madgwick,
Mahony (ahrs) and imufusion, on simulated flights and on BROAD (real IMU, optical truth).

    python bench/estimators.py [--quick] [--json FILE] [--out DIR] [--no-figures]

Datasets
- sim-<profile>-<manoeuvre>: sitl/flights.py flights (seed and modern sensor profiles,
  fixed seeds), each preceded by a rest period on the ground recorded from a vehicle of
  the same profile (the companion's boot: the gyro bias is calibrated from it,
  calibration.gyro_bias_from_rest, and every estimator, ours and the references, is
  given the same bias-corrected gyro). The magnetometer's hard iron is calibrated from
  the flight's own turns (calibration.mag_hard_iron with tilt from a 6D EKF run) and
  removed for every estimator alike. Errors are taken while airborne, from 5 s after
  take-off.
Our estimators run with the companion's settings (companion/attitude/settings.py, one
set for every dataset), not the report's defaults.
- broad-<trial>: the six BROAD trials in ../shared/data/broad (CC-BY-4.0, Laidig et al.
  2021), errors over the trial's movement phase; the gyro bias from the rest before it.

Metrics (degrees), as the VQF paper and BROAD do: the error quaternion in the reference
frame, q_est q_ref^-1, with its mean heading (circular mean over the evaluation phase)
removed; total = the whole error angle 2 acos(|w|) (BROAD's "total", heading included),
tilt = the inclination error 2 acos(sqrt(w^2 + z^2)), heading = 2 atan(|z/w|);
roll, pitch, yaw = the wrapped differences of the Euler angles (3.13) after the heading
offset is removed; lag_s = the cross-correlation peak (4.21) of estimated against true
pitch; update_us = the median wall time of one update call, per sample, from Python.

Figures (chapter 8, into --out): tau sweep of cf1 (8.1), Q/R sweep of the kinematic KF
(8.2) and the cross-correlation of its pitch error (8.3), on the seed-profile flight.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from companion.attitude import ESTIMATORS, make_estimator  # noqa: E402
from companion.attitude.calibration import gyro_bias_from_rest, mag_hard_iron  # noqa: E402
from companion.attitude.metrics import Q_ENU_NED, errors, euler, qmul  # noqa: E402
from companion.attitude.rotations import expm_s, expm_s_series  # noqa: E402
from companion.attitude.settings import CALIBRATED_BIAS_VAR, SETTINGS  # noqa: E402

SHARED = REPO.parent / "shared"
BROAD_DIR = SHARED / "data" / "broad"
BROAD_TRIALS = (
    "02_undisturbed_slow_rotation_B",
    "07_undisturbed_fast_rotation_B",
    "10_undisturbed_slow_translation_A",
    "15_undisturbed_fast_translation_A",
    "24_disturbed_tapping_A",
    "30_disturbed_stationary_magnet_C",
)
# (sensor profile, manoeuvre, seed, duration_s)
SIM_FLIGHTS = (
    ("seed", "survey", 1, 90.0),
    ("seed", "aggressive", 2, 60.0),
    ("modern", "survey", 3, 90.0),
    ("modern", "aggressive", 4, 60.0),
)
REST_S = 10.0  # the rest on the ground before take-off
# ENU <-> NED: a half turn about (1, 1, 0)/sqrt(2); its own inverse up to sign
REFERENCES = ("vqf", "madgwick", "mahony", "imufusion")


@dataclass
class Dataset:
    name: str
    dt_s: float
    gyro: np.ndarray  # (N, 3) rad/s, bias-calibrated
    accel: np.ndarray  # (N, 3) m/s^2
    mag: np.ndarray | None  # (N, 3), hard iron removed
    truth: np.ndarray  # (N, 4) body -> NED, NaN where unknown
    evaluate: np.ndarray  # (N,) bool
    motor_input: np.ndarray | None  # (N, 3) commanded torques, N m
    gyro_bias_rad_s: tuple[float, float, float]  # what the rest calibration removed
    gyro_var: tuple[float, float, float]


# -- datasets ---------------------------------------------------------------------------
def _rest_samples(profile: str, seed: int, n: int):
    from sim.vehicle import Vehicle, VehicleConfig

    veh = Vehicle(VehicleConfig(seed=seed + 1000, sensor_profile=profile, gps_profile=profile))
    g, a, m = [], [], []
    for _ in range(n):
        s = veh.step(None)
        g.append(s.gyro_rad_s)
        a.append(s.accel_mps2)
        m.append(s.mag_gauss)
    return np.array(g), np.array(a), np.array(m)


def sim_dataset(profile: str, manoeuvre: str, seed: int, duration_s: float) -> Dataset:
    from sitl.flights import fly

    f = fly(
        sensor_profile=profile,
        gps_profile=profile,
        seed=seed,
        manoeuvre=manoeuvre,
        duration_s=duration_s,
    )
    dt = 1.0 / f.imu_hz
    n_rest = int(REST_S / dt)
    rg, ra, rm = _rest_samples(profile, seed, n_rest)
    cal = gyro_bias_from_rest(rg)
    bias = np.array(cal.bias_rad_s)
    gyro = np.vstack([rg, f.gyro_rad_s]) - bias
    accel = np.vstack([ra, f.accel_mps2])
    mag = np.vstack([rm, f.mag_gauss])
    level = np.tile([1.0, 0.0, 0.0, 0.0], (n_rest, 1))  # rest: level, facing north
    truth = np.vstack([level, f.quat_wxyz])
    airborne = np.concatenate([np.zeros(n_rest, bool), ~f.on_ground])
    takeoff = int(np.argmax(airborne)) if airborne.any() else len(airborne)
    evaluate = airborne & (np.arange(len(airborne)) > takeoff + int(5.0 / dt))
    torque = np.vstack([np.zeros((n_rest, 3)), f.torque_cmd_nm])
    # hard iron from the flight's turns, tilt from a magnetometer-free EKF
    est = make_estimator("ekf")
    outs = [est.update(gyro[k], accel[k], None, dt_s=dt) for k in range(len(gyro))]
    rp = np.array([(o.roll_rad, o.pitch_rad) for o in outs])
    fit = mag_hard_iron(mag[n_rest:], roll_rad=rp[n_rest:, 0], pitch_rad=rp[n_rest:, 1])
    mag = mag - np.array(fit.offset)
    return Dataset(
        name=f"sim-{profile}-{manoeuvre}",
        dt_s=dt,
        gyro=gyro,
        accel=accel,
        mag=mag,
        truth=truth,
        evaluate=evaluate,
        motor_input=torque,
        gyro_bias_rad_s=cal.bias_rad_s,
        gyro_var=cal.variance_rad2_s2,
    )


def broad_dataset(trial: str, move_s: float | None = None) -> Dataset:
    """One BROAD trial; move_s keeps only that much of the movement phase (--quick)."""
    import h5py

    with h5py.File(BROAD_DIR / f"{trial}.hdf5", "r") as h:
        rate = float(h.attrs["sampling_rate"])
        gyro = np.array(h["imu_gyr"], float)
        accel = np.array(h["imu_acc"], float)
        mag = np.array(h["imu_mag"], float)
        opt = np.array(h["opt_quat"], float)
        movement = np.array(h["movement"], bool).ravel()
    first_move = int(np.argmax(movement)) if movement.any() else len(movement)
    if move_s is not None:
        n = first_move + int(move_s * rate)
        gyro, accel, mag, opt, movement = gyro[:n], accel[:n], mag[:n], opt[:n], movement[:n]
    rest = gyro[: max(first_move - int(0.5 * rate), 10)]
    cal = gyro_bias_from_rest(rest, max_std_rad_s=math.radians(3.0))
    truth = qmul(Q_ENU_NED, opt)  # sensor -> ENU, to sensor -> NED
    return Dataset(
        name=f"broad-{trial[:2]}",
        dt_s=1.0 / rate,
        gyro=gyro - np.array(cal.bias_rad_s),
        accel=accel,
        mag=mag,
        truth=truth,
        evaluate=movement,
        motor_input=None,
        gyro_bias_rad_s=cal.bias_rad_s,
        gyro_var=cal.variance_rad2_s2,
    )


# -- estimators -------------------------------------------------------------------------
OURS = tuple(ESTIMATORS)


def our_params(name: str, ds: Dataset) -> tuple[str, dict]:
    """Estimator and parameters: the companion's one setting (companion/attitude/
    settings.py), plus what its start-up measures: the rest calibration (the rest-period
    gyro variance as the gyro's R/Q, 6.3; for the EKF the calibrated bias variance) and
    the sample period for the static KF's design."""
    params = SETTINGS.changed(name)
    if name in ("ekf", "ins", "kinematic_kf"):
        params["gyro_var_rad2_s2"] = ds.gyro_var
    if name in ("ekf", "ins"):
        params["initial_bias_var"] = CALIBRATED_BIAS_VAR
    if name == "static_kf":
        params["dt_s"] = ds.dt_s
    return name, params


def run_ours(name: str, ds: Dataset) -> tuple[np.ndarray, float]:
    base, params = our_params(name, ds)
    est = make_estimator(base, **params)
    n = len(ds.gyro)
    out = np.empty((n, 4))
    times = np.empty(n)
    clock = time.perf_counter_ns
    gyro, accel = ds.gyro.tolist(), ds.accel.tolist()
    mag = ds.mag.tolist() if ds.mag is not None else [None] * n
    u = ds.motor_input.tolist() if (ds.motor_input is not None and name == "static_kf") else None
    dt = ds.dt_s
    for k in range(n):
        t0 = clock()
        o = est.update(gyro[k], accel[k], mag[k], dt_s=dt, motor_input=None if u is None else u[k])
        times[k] = clock() - t0
        out[k] = o.quat_wxyz
    return out, float(np.median(times)) / 1000.0


def _timed(step: Callable[[int], object], n: int) -> float:
    clock = time.perf_counter_ns
    times = np.empty(n)
    for k in range(n):
        t0 = clock()
        step(k)
        times[k] = clock() - t0
    return float(np.median(times)) / 1000.0


def run_vqf(ds: Dataset) -> tuple[np.ndarray, float]:
    import vqf

    g = np.ascontiguousarray(ds.gyro)
    a = np.ascontiguousarray(ds.accel)
    m = np.ascontiguousarray(ds.mag) if ds.mag is not None else None
    filt = vqf.VQF(ds.dt_s)
    out = filt.updateBatch(g, a, m) if m is not None else filt.updateBatch(g, a)
    q = out["quat9D"] if m is not None else out["quat6D"]
    probe = vqf.VQF(ds.dt_s)
    n = min(3000, len(g))
    if m is not None:
        us = _timed(lambda k: probe.update(g[k], a[k], m[k]), n)
    else:
        us = _timed(lambda k: probe.update(g[k], a[k]), n)
    return qmul(Q_ENU_NED, q), us  # VQF's reference frame is z-up


def _run_ahrs(cls, ds: Dataset, **kw) -> tuple[np.ndarray, float]:
    from ahrs.common.orientation import acc2q

    filt = cls(frequency=1.0 / ds.dt_s, **kw)
    g, a = ds.gyro, ds.accel
    m = ds.mag * 100.0 if ds.mag is not None else None  # ahrs wants nT or uT: scale only
    n = len(g)
    q = np.empty((n, 4))
    q[0] = acc2q(a[0])
    clock = time.perf_counter_ns
    times = np.empty(n - 1)
    for k in range(1, n):
        t0 = clock()
        if m is not None:
            q[k] = filt.updateMARG(q[k - 1], g[k], a[k], m[k])
        else:
            q[k] = filt.updateIMU(q[k - 1], g[k], a[k])
        times[k - 1] = clock() - t0
    return qmul(Q_ENU_NED, q), float(np.median(times)) / 1000.0


def run_madgwick(ds: Dataset):
    from ahrs.filters import Madgwick

    return _run_ahrs(Madgwick, ds)


def run_mahony(ds: Dataset):
    from ahrs.filters import Mahony

    return _run_ahrs(Mahony, ds)


def run_imufusion(ds: Dataset):
    import imufusion

    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(
            convention=imufusion.CONVENTION_NED,
            gain=0.5,
            gyroscope_range=2000.0,
            acceleration_rejection=10.0,
            magnetic_rejection=10.0,
            rejection_timeout=int(5.0 / ds.dt_s),
            sample_rate=1.0 / ds.dt_s,
        )
    )
    g = np.degrees(ds.gyro)
    # imufusion's NED convention takes the accelerometer in g with +1 g on the axis that
    # points down at rest, i.e. minus the specific force
    a = -ds.accel / 9.81
    m = ds.mag
    n = len(g)
    q = np.empty((n, 4))
    clock = time.perf_counter_ns
    times = np.empty(n)
    for k in range(n):
        t0 = clock()
        if m is not None:
            ahrs.update(g[k], a[k], m[k])
        else:
            ahrs.update_no_magnetometer(g[k], a[k])
        times[k] = clock() - t0
        q[k] = ahrs.get_quaternion()
    return q, float(np.median(times)) / 1000.0


RUNNERS = {
    "vqf": run_vqf,
    "madgwick": run_madgwick,
    "mahony": run_mahony,
    "imufusion": run_imufusion,
}


# -- figures (chapter 8) ------------------------------------------------------------------
def chapter8_figures(ds: Dataset, out_dir: Path) -> list[Path]:
    """8.1 tau sweep of cf1, 8.2 Q/R sweep of the kinematic KF, 8.3 cross-correlation of
    its pitch error; pitch against the truth on a 20 s window of a flight."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from companion.attitude.rotations import euler_rates, tilt_from_accel
    from companion.attitude.tuning import cf1_response, tune_cf1

    out_dir.mkdir(parents=True, exist_ok=True)
    ev = np.flatnonzero(ds.evaluate)
    start = ev[0]
    n = min(len(ev), int(20.0 / ds.dt_s))
    sl = slice(start, start + n)
    t = np.arange(n) * ds.dt_s
    truth = euler(ds.truth[sl])
    pitch_true = np.degrees(truth[:, 1])
    accel = ds.accel[sl]
    pitch_a = np.array([tilt_from_accel(*a)[1] for a in accel])
    rate = np.array(
        [euler_rates(r, p, *w)[1] for (r, p, _), w in zip(truth, ds.gyro[sl], strict=True)]
    )
    paths = []

    # 8.1: the effect of tau
    taus = np.geomspace(0.02, 50.0, 100)
    grid = tune_cf1(pitch_a, rate, np.radians(pitch_true), ds.dt_s, taus_s=taus, remove_lag=False)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7))
    ax1.plot(t, pitch_true, "k", lw=1.5, label="truth")
    for tau in (0.05, 0.468, 3.0):
        est = np.degrees(cf1_response(pitch_a, rate, ds.dt_s, tau) + 0)
        ax1.plot(t, est, lw=0.8, label=f"tau = {tau} s")
    ax1.set(xlabel="time (s)", ylabel="pitch (deg)", title=f"8.1: tau of cf1 ({ds.name})")
    ax1.legend(fontsize=8)
    ax2.semilogx(grid.grid["tau_s"], np.degrees(grid.rmse_grid))
    ax2.axvline(0.468, color="grey", ls="--", label="report: 0.468 s")
    ax2.axvline(grid.best["tau_s"], color="r", ls=":", label=f"best {grid.best['tau_s']:.3f} s")
    ax2.set(xlabel="tau (s)", ylabel="pitch RMSE (deg)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out_dir / "fig_8_1_tau_sweep.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # 8.2: the effect of Q/R on the kinematic KF (R fixed at its rest value)
    ratios = np.geomspace(1e-6, 1e2, 17)
    base_q = 2e-4  # KinematicKfParams.tilt_noise_var_per_s
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7))
    ax1.plot(t, pitch_true, "k", lw=1.5, label="truth")
    rmses, pitch_errors = [], {}
    for ratio in ratios:
        est = make_estimator("kinematic_kf", tilt_noise_var_per_s=base_q * ratio)
        p = np.array(
            [
                est.update(ds.gyro[k], ds.accel[k], None, dt_s=ds.dt_s).pitch_rad
                for k in range(start - int(5 / ds.dt_s), start + n)
            ]
        )[-n:]
        err = np.degrees(p) - pitch_true
        rmses.append(np.sqrt(np.mean(err**2)))
        pitch_errors[ratio] = err
        if ratio in (ratios[0], ratios[8], ratios[-1]):
            ax1.plot(t, np.degrees(p), lw=0.8, label=f"Q/Q0 = {ratio:g}")
    ax1.set(
        xlabel="time (s)", ylabel="pitch (deg)", title=f"8.2: Q/R of the kinematic KF ({ds.name})"
    )
    ax1.legend(fontsize=8)
    ax2.loglog(ratios, rmses, "o-")
    ax2.set(xlabel="Q / Q0 (R fixed)", ylabel="pitch RMSE (deg)")
    fig.tight_layout()
    paths.append(out_dir / "fig_8_2_q_over_r_sweep.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # 8.3: cross-correlation of the pitch error (normalised; white error = a spike at 0)
    best = ratios[int(np.argmin(rmses))]
    err = pitch_errors[best] - np.mean(pitch_errors[best])
    c = np.correlate(err, err, mode="full") / np.dot(err, err)
    lags = (np.arange(len(c)) - (len(err) - 1)) * ds.dt_s
    keep = np.abs(lags) <= 3.0
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(lags[keep], c[keep])
    ax.set(
        xlabel="lag (s)",
        ylabel="normalised cross-correlation",
        title=f"8.3: cross-correlation of the pitch error (kinematic KF, Q/Q0 = {best:g})",
    )
    fig.tight_layout()
    paths.append(out_dir / "fig_8_3_pitch_error_xcorr.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


# -- main -------------------------------------------------------------------------------
def datasets(quick: bool):
    if quick:
        yield sim_dataset("seed", "aggressive", 2, 25.0)
        yield sim_dataset("modern", "survey", 3, 25.0)
        yield broad_dataset(BROAD_TRIALS[3], move_s=30.0)
        return
    for profile, manoeuvre, seed, duration in SIM_FLIGHTS:
        yield sim_dataset(profile, manoeuvre, seed, duration)
    for trial in BROAD_TRIALS:
        yield broad_dataset(trial)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short flights, one BROAD excerpt")
    ap.add_argument("--json", type=Path, help="write the rows as JSON")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "out", help="figure directory")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--estimators", default=",".join([*OURS, *REFERENCES]))
    args = ap.parse_args(argv)
    names = [n for n in args.estimators.split(",") if n]
    unknown = [n for n in names if n not in OURS and n not in REFERENCES]
    if unknown:
        print(f"estimators: unknown {unknown}", file=sys.stderr)
        return 2
    if not BROAD_DIR.is_dir():
        print(f"estimators: BROAD data not found at {BROAD_DIR}", file=sys.stderr)
        return 2
    rows = []
    header = (
        f"{'dataset':<24}{'estimator':<14}{'total':>7}{'head':>7}{'tilt':>7}{'roll':>7}"
        f"{'pitch':>7}{'yaw':>7}{'lag_s':>7}{'us':>7}"
    )
    print(header)
    print("-" * len(header))
    figure_ds = None
    for ds in datasets(args.quick):
        for name in names:
            if name in OURS:
                q, us = run_ours(name, ds)
            else:
                try:
                    q, us = RUNNERS[name](ds)
                except ImportError:
                    continue  # imufusion is optional
            metrics = errors(q, ds.truth, ds.evaluate, ds.dt_s)
            row = {"dataset": ds.name, "estimator": name, **metrics, "update_us": us}
            rows.append(row)
            print(
                f"{ds.name:<24}{name:<14}{row['total_rmse_deg']:7.3f}"
                f"{row['heading_rmse_deg']:7.3f}{row['tilt_rmse_deg']:7.3f}{row['roll_rmse_deg']:7.3f}"
                f"{row['pitch_rmse_deg']:7.3f}{row['yaw_rmse_deg']:7.2f}{row['lag_s']:7.3f}"
                f"{us:7.1f}",
                flush=True,
            )
        if figure_ds is None and ds.name.startswith("sim-seed"):
            figure_ds = ds
    print()
    broad: dict[str, dict[str, dict]] = {}  # estimator -> dataset -> row
    for ds_name in dict.fromkeys(r["dataset"] for r in rows):
        here = {r["estimator"]: r for r in rows if r["dataset"] == ds_name}
        if "vqf" not in here:
            continue
        ours = [here[n] for n in OURS if n in here]
        if ours:
            best = min(ours, key=lambda r: r["tilt_rmse_deg"])
            ratio = best["tilt_rmse_deg"] / here["vqf"]["tilt_rmse_deg"]
            print(f"{ds_name:<24} best ours: {best['estimator']:<13} tilt / VQF = {ratio:.2f}")
        if ds_name.startswith("broad"):
            for n, r in here.items():
                broad.setdefault(n, {})[ds_name] = r
    if broad:
        # BROAD's own metric: total error (heading included), mean over the trials, and
        # the worst trial against VQF on the same trial
        print("\nBROAD, mean RMSE over the trials (deg): total, heading, inclination")
        vqf_rows = broad.get("vqf", {})

        def mean(n, key):
            return float(np.mean([r[key] for r in broad[n].values()]))

        for n in sorted(broad, key=lambda n: mean(n, "total_rmse_deg")):
            worst = max(
                (r["total_rmse_deg"] / vqf_rows[d]["total_rmse_deg"] for d, r in broad[n].items()
                 if d in vqf_rows),
                default=math.nan,
            )  # fmt: skip
            vqf_mean = mean("vqf", "total_rmse_deg") if vqf_rows else math.nan
            print(
                f"  {n:<14} total {mean(n, 'total_rmse_deg'):6.3f}  heading "
                f"{mean(n, 'heading_rmse_deg'):6.3f}  inclination {mean(n, 'tilt_rmse_deg'):6.3f}"
                f"   x VQF {mean(n, 'total_rmse_deg') / vqf_mean:5.2f}  worst trial x VQF"
                f" {worst:5.2f}"
            )
    print("\nkinematic KF transition, max |truncated series (6.2) - expm(S(w) Ts)|:")
    for label, rate, ts in (("30 ms (report)", 3.0, 0.03), ("250 Hz", 3.0, 0.004)):
        w = (rate / math.sqrt(3),) * 3
        exact = expm_s(*w, ts)
        errs = [float(np.abs(expm_s_series(*w, ts, n) - exact).max()) for n in (2, 3, 6)]
        print(
            f"  |w| = {rate} rad/s, Ts {label:<15} terms 2: {errs[0]:.1e}  "
            f"3: {errs[1]:.1e}  6: {errs[2]:.1e}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    if figure_ds is not None and not args.no_figures:
        for path in chapter8_figures(figure_ds, args.out):
            print(f"figure: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
