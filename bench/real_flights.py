"""The companion's estimation on real data: every log in ../shared/data/real and the six
BROAD trials, each attitude estimator, through ``quad-logs convert`` and ``replay``.

    python bench/real_flights.py [--json FILE] [--estimators cf1,ekf,vqf] [--only TEXT]

Rows: one per (dataset, estimator) with the keys of ``quad-logs replay --json``
(logs/replay_real.py): tilt RMSE, yaw RMSE with and without the constant heading
offset, horizontal RMSE of the filter and of raw GPS (where there is GPS: ``gps h`` at
the time each fix arrived, ``gps h@m`` at the time it was measured, the receiver's own
error without its delay), the
horizontal speed the accelerometer dead-reckons to with the estimate's attitude and with
the reference's (``dr``, ``ref dr``: a hovering vehicle's attitude should give little),
diverged. ``vqf``: VQF with its defaults (9D where the log has a magnetometer), the
outside yardstick, scored by the same code (vqf_row).
Datasets:
- px4-*: the PX4 ULogs (reference: PX4 EKF2's own estimate, airborne by its land
  detector where the log has one);
- qdr-*: the qdr trajectory folders (Hurwitz and Klein 2023, CC BY 4.0; reference: the
  DJI flight controller's attitude, the documented mounting, the clock lag estimated);
- broad-*: BROAD (Laidig et al. 2021, CC BY 4.0), read by bench/estimators.py's
  broad_dataset, written as an imported log (gyro with the bias it removed put back, so
  the companion's calibration sees the raw gyro; magnetometer uT -> gauss; reference
  the optical truth, sensor -> NED), compared over the trial's movement phase.
The companion takes its gyro bias from the first 2 s only if they test as rest; the
qdr files start in flight, so it learns the bias there. The qdr logs carry the RTK
track degraded to a GPS (logs/datasets.py); ``tilt-al`` is the tilt after a constant
alignment of the sensor to the reference (the qdr target's metric).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench.estimators import BROAD_DIR, BROAD_TRIALS, SHARED, broad_dataset  # noqa: E402
from companion.attitude import DEFAULT_ESTIMATOR, ESTIMATORS  # noqa: E402
from companion.attitude.metrics import Q_ENU_NED, qmul  # noqa: E402
from logs.importing import GROUND_TRUTH, ImportWriter, attitude_reference, convert  # noqa: E402
from logs.reader import read_log  # noqa: E402
from logs.replay_real import TOPICS, attitude_metrics, replay_real  # noqa: E402

REAL_DIR = SHARED / "data" / "real"
KEYS = ("tilt_rmse_deg", "tilt_rmse_aligned_deg", "yaw_rmse_deg",
        "yaw_rmse_offset_removed_deg", "h_rmse_m", "gps_h_rmse_m", "gps_h_rmse_measured_m",
        "dead_reckoned_mps", "reference_dead_reckoned_mps")  # fmt: skip
WIDTHS = (8, 8, 8, 9, 8, 8, 8, 7, 7)


def real_sources() -> list[tuple[str, Path]]:
    """(dataset name, path) of every log and trajectory folder in ../shared/data/real."""
    found = [(f"px4-{p.stem}", p) for p in sorted((REAL_DIR / "px4").glob("*.ulg"))]
    for group in ("Horizontal", "StraightLine"):
        paths = sorted((REAL_DIR / "qdr" / group).glob("path_*"),
                       key=lambda p: int(p.name.split("_")[1]))  # fmt: skip
        found += [(f"qdr-{group.lower()}-{p.name.split('_')[1]}", p) for p in paths]
    return found


def write_broad(trial: str, out: Path) -> list[tuple[int, int]]:
    """BROAD ``trial`` as an imported log at ``out``; returns its movement window (us)."""
    ds = broad_dataset(trial)
    gyro = ds.gyro + np.array(ds.gyro_bias_rad_s)  # the raw gyro: the companion calibrates
    t_us = np.round(np.arange(len(gyro)) * ds.dt_s * 1e6).astype(np.int64)
    writer = ImportWriter(out, source=BROAD_DIR / f"{trial}.hdf5", kind="broad")
    try:
        writer.meta(0, {"dataset": "broad", "trial": trial,
                        "credit": "Laidig et al. 2021, CC BY 4.0"}, source="broad")  # fmt: skip
        for k in range(len(t_us)):
            writer.write("sensors/imu", t_us[k], {
                "gyro_rad_s": gyro[k].tolist(), "accel_mps2": ds.accel[k].tolist(),
                "mag_gauss": (ds.mag[k] * 0.01).tolist()})  # fmt: skip
            if k % 3 == 0 and np.isfinite(ds.truth[k]).all():  # about 95 Hz of reference
                writer.write("reference/attitude", t_us[k], attitude_reference(
                    GROUND_TRUTH, "BROAD optical truth", ds.truth[k]))  # fmt: skip
        writer.commit()
    except BaseException:
        writer.abandon()
        raise
    move = np.flatnonzero(ds.evaluate)
    return [(int(t_us[move[0]]), int(t_us[move[-1]]))] if len(move) else []


def vqf_row(log, window_us=None) -> dict:
    """VQF (Laidig and Seel 2023, defaults) over the log's IMU, 9D where the log has a
    magnetometer (a sample without a reading passes zeros, VQF's "none"), else 6D,
    compared as the companion's estimate is (logs/replay_real.attitude_metrics): the
    outside yardstick the targets name. VQF integrates each gyro sample over a fixed
    period; a log's periods vary (PX4's sensor_combined: 3-6 ms), so each sample is
    scaled to the period it covers, which keeps the rotation it describes."""
    import vqf

    imu = log.topic("sensors/imu")
    t_us = imu.time_us
    gyro = np.asarray(imu["gyro_rad_s"], float)
    accel = np.ascontiguousarray(imu["accel_mps2"], float)
    mag = imu.get("mag_gauss")
    mag = np.asarray(mag, float) if mag is not None and np.ndim(mag) == 2 else None
    nine = mag is not None and bool(np.isfinite(mag).all(axis=1).any())
    dt_s = np.diff(t_us, prepend=t_us[0] - np.median(np.diff(t_us))) * 1e-6
    ts_s = float(np.median(dt_s))
    gyro = np.ascontiguousarray(gyro * (dt_s / ts_s)[:, None])
    filt = vqf.VQF(ts_s)
    if nine:
        mag = np.ascontiguousarray(np.nan_to_num(mag, nan=0.0))
        quat = filt.updateBatch(gyro, accel, mag)["quat9D"]
    else:
        quat = filt.updateBatch(gyro, accel)["quat6D"]
    # its earth frame is z-up: the same rotation as for BROAD takes it to NED
    r = attitude_metrics(log, t_us, qmul(Q_ENU_NED, quat), window_us)
    r.update(estimator="vqf-9d" if nine else "vqf-6d", h_rmse_m=None, gps_h_rmse_m=None,
             gps_h_rmse_measured_m=None)  # fmt: skip
    return r


def target_lines(rows: list[dict], estimator: str = DEFAULT_ESTIMATOR) -> list[str]:
    """Issue 21's targets on these datasets, for the companion's default estimator (the
    BROAD ones are bench/estimators.py's, on BROAD's own metric)."""

    def pick(prefix):
        return [r for r in rows if r["dataset"].startswith(prefix)]

    lines = []
    qdr = [r for r in pick("qdr-horizontal-") if r["estimator"] == estimator]
    if qdr:
        tilt = [r["tilt_rmse_aligned_deg"] for r in qdr]
        lines.append(f"target qdr Horizontal {estimator} tilt after alignment: mean "
                     f"{np.mean(tilt):.2f} (<= 1.0), worst {max(tilt):.2f} (<= 2)")  # fmt: skip
    with_gps = [r for r in rows if r["estimator"] == estimator and r["h_rmse_m"] is not None]
    if with_gps:
        arrived = sum(r["h_rmse_m"] <= r["gps_h_rmse_m"] for r in with_gps)
        measured = sum(r["h_rmse_m"] <= r["gps_h_rmse_measured_m"] for r in with_gps)
        lines.append(f"target filter h <= raw GPS: {arrived} of {len(with_gps)} logs as the "
                     f"fixes arrived, {measured} at their measured times")  # fmt: skip
    flights = {r["dataset"] for r in pick("px4-") if r["window"].startswith("airborne")}
    for name in sorted(flights):  # the PX4 target is a flight's: its airborne window
        ours = next((r for r in rows if r["dataset"] == name and r["estimator"] == estimator),
                    None)  # fmt: skip
        vqf = next((r for r in rows if r["dataset"] == name and r["estimator"].startswith("vqf")),
                   None)  # fmt: skip
        if ours is None:
            continue
        text = f"target {name} {estimator}: tilt {ours['tilt_rmse_deg']:.2f} (<= 1.5)"
        if vqf is not None:
            text += (f", VQF {vqf['tilt_rmse_deg']:.2f}; yaw-off "
                     f"{ours['yaw_rmse_offset_removed_deg']:.2f} (<= VQF's "
                     f"{vqf['yaw_rmse_offset_removed_deg']:.2f})")  # fmt: skip
        lines.append(text)
    return lines


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the rows as JSON")
    ap.add_argument("--estimators", default=",".join((*ESTIMATORS, "vqf")),
                    help="comma-separated, of the companion's estimators and vqf "
                         "(default: all of them)")  # fmt: skip
    ap.add_argument("--only", metavar="TEXT", help="only datasets whose name contains TEXT")
    args = ap.parse_args(argv)
    if not REAL_DIR.is_dir() or not BROAD_DIR.is_dir():
        print(f"real_flights: skipped: the shared data is not at {REAL_DIR} and {BROAD_DIR} "
              "(a clone has no ../shared)", file=sys.stderr)  # fmt: skip
        return 0
    estimators = args.estimators.split(",")
    rows = []
    header = (f"{'dataset':<24}{'estimator':<14}{'tilt':>8}{'tilt-al':>8}{'yaw':>8}{'yaw-off':>9}"
              f"{'h':>8}{'gps h':>8}{'gps h@m':>8}{'dr':>7}{'ref dr':>7}  diverged")  # fmt: skip
    print("RMSE in deg (h in m) against the reference; gps h@m: raw GPS at each fix's "
          "measured time; dr: the horizontal speed (m/s) the accelerometer dead-reckons to, "
          "rotated by the estimate (ref dr: by the reference)\n" + header)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(name, path, None) for name, path in real_sources()]
        jobs += [(f"broad-{t[:2]}", None, t) for t in BROAD_TRIALS]
        for name, path, trial in jobs:
            if args.only and args.only not in name:
                continue
            out = Path(tmp) / f"{name}.mcap"
            window = None
            if trial is None:
                result = convert(path, out)
                notes = "; ".join(n for n in result.notes if "lag" in n)
            else:
                window, notes = write_broad(trial, out), "movement phase"
            log = read_log(out, topics=TOPICS)
            for est in estimators:
                if est == "vqf":
                    r = vqf_row(log, window)
                else:
                    r = replay_real(log, est, window_us=window).as_dict()
                row = {"dataset": name, **r, "notes": notes}
                rows.append(row)
                print(f"{name:<24}{r['estimator']:<14}" + "".join(
                    f"{_fmt(r[k]):>{w}}" for k, w in zip(KEYS, WIDTHS, strict=True))
                    + f"  {'yes' if r['diverged'] else 'no'}", flush=True)  # fmt: skip
    print("\nmean over the datasets of each group (deg):")
    groups = sorted({r["dataset"].rsplit("-", 1)[0] if "qdr" in r["dataset"] else
                     r["dataset"].split("-")[0] for r in rows})  # fmt: skip
    for group in groups:
        for est in estimators:
            sel = [r for r in rows if r["estimator"].split("-")[0] == est
                   and r["dataset"].startswith(group)]  # fmt: skip
            tilt = [r["tilt_rmse_deg"] for r in sel if r["tilt_rmse_deg"] is not None]
            tilt_al = [r["tilt_rmse_aligned_deg"] for r in sel
                       if r["tilt_rmse_aligned_deg"] is not None]  # fmt: skip
            yaw = [r["yaw_rmse_offset_removed_deg"] for r in sel
                   if r["yaw_rmse_offset_removed_deg"] is not None]  # fmt: skip
            div = sum(r["diverged"] for r in sel)
            print(
                f"{group:<24}{est:<14}tilt {np.mean(tilt) if tilt else math.nan:7.2f}  "
                f"aligned {np.mean(tilt_al) if tilt_al else math.nan:7.2f}  "
                f"yaw-off {np.mean(yaw) if yaw else math.nan:7.2f}  diverged {div}/{len(sel)}"
            )
    for line in target_lines(rows):
        print(line)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
