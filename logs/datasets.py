"""Dataset folders -> the recorder's topics; the one place for their units and frames.

qdr ("Quadrotor Dead Reckoning with Multiple Inertial Sensors", Hurwitz and Klein 2023,
CC BY 4.0), one path folder:
- ``IMU_1.csv`` (Xsens DOT, 120 Hz): ``time`` s, ``Acc_X/Y/Z`` m/s^2, ``Gyr_X/Y/Z``
  deg/s in the sensor's frame (z up: +9.8 on z when level). Rotated into the DJI body
  frame (FRD) by the mounting ``imu_rotation_deg`` (roll, pitch, yaw: R = Rz Ry Rx,
  v_body = R v_sensor), default QDR_ROTATION_DEG, measured on every Horizontal path.
- ``GT.csv`` (10 Hz): the DJI flight controller's ``roll``, ``pitch``,
  ``compass_heading`` (deg) -> reference/attitude, and ``North, East, Down`` (m, RTK
  horizontally, ``Down`` the 0.1 m-quantised height) -> reference/position, both
  "ground truth". The two files' clocks differ by a lag per path (DJI at GT time t is
  the IMU at t + lag): estimated here by matching the rotation rate the DJI attitude
  shows over each 0.1 s to the gyro's over the same interval (the magnitude, which the
  mounting does not change; each gyro sample taken over the period that ends at its
  time, as the estimators integrate it), on a 5 ms grid over [-1, 1.5] s, then 1 ms
  about its best; GT times are moved by it, and the output states it. Measured
  0.054-0.681 s on the 13 Horizontal paths. A check that does not use it: the Xsens
  sensor's own orientation (``Euler_X/Y/Z``) comes closest to DJI's at this lag on every
  path (a 10 ms scan of +-0.1 s): 0.29 deg tilt RMSE mean after alignment and 5 s, 0.65
  at the 8 ms later lag that integrating each sample forward gave.
  The RTK position has a latency of its own: its horizontal acceleration (second
  difference) is matched to the accelerometer's, turned into NED by the DJI attitude
  and averaged over 0.1 s (correlation over a 5 ms grid of [-0.3, 0.3] s); measured
  0.04-0.075 s on the 13 Horizontal paths (correlation 0.89-0.96). The positions are
  moved by it as well, and the output states it.
- ``sensors/gps``: the files hold no GPS, so the RTK track is degraded to one, as
  issue 21 asks and the output says: 5 Hz (every second GT row); position plus a
  first-order Gauss-Markov error per horizontal axis (QDR_GPS_ERROR_M 1-sigma, time
  constant QDR_GPS_ERROR_TAU_S: the slow, correlated error of a single-frequency
  receiver) and white noise; velocity the central difference of the RTK track plus
  white noise QDR_GPS_VEL_NOISE_MPS (a Doppler velocity's accuracy); each fix written
  QDR_GPS_DELAY_S after the time it measured (a receiver's latency; the ``meta``
  topic's ``gps_delay_s`` tells the replay). The seed is fixed per path (its folder
  name), so a conversion is reproducible. Geodetic coordinates about QDR_ORIGIN (the
  flight area the paper gives); the reference positions get the same.

EuRoC MAV (ETH ASL), a folder holding ``mav0/``:
- ``imu0/data.csv``: ``#timestamp [ns]``, ``w_RS_S`` rad/s, ``a_RS_S`` m/s^2 in the IMU
  frame S (specific force: +g up at rest).
- ``state_groundtruth_estimate0/data.csv``: ``p_RS_R`` (m), ``q_RS`` (w, x, y, z: S ->
  R), ``v_RS_R`` in the world frame R (z up). R -> NED: a half turn about x (north is
  R's x, an arbitrary heading); S -> body FRD: ``imu_rotation_deg`` if given, else the
  smallest rotation that takes the mean specific force of the first second (the
  sequences start at rest) onto -z ("levelled", stated in the output). The reference
  attitude is q_NB = q_NR q_RS q_SB with the same body rotation, so the IMU and the
  reference stay consistent whatever the mounting.
"""

from __future__ import annotations

import csv
import math
import zlib
from pathlib import Path

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Rotation

from core.errors import LogFileError
from core.geodesy import ned2geodetic
from logs.importing import GROUND_TRUTH, attitude_reference, imu_payload, position_reference

QDR_ROTATION_DEG = (179.8, -1.4, -1.0)  # ../shared/data/real/README.md, Horizontal paths
QDR_ORIGIN = (32.826, 34.956, 0.0)  # near Haifa (the paper); lat, lon deg, alt m
QDR_GPS_EVERY = 2  # GT rows per fix: 10 Hz -> 5 Hz
QDR_GPS_ERROR_M = 1.0  # correlated horizontal error, 1 sigma per axis
QDR_GPS_ERROR_TAU_S = 20.0
QDR_GPS_WHITE_M = 0.3
QDR_GPS_VEL_NOISE_MPS = 0.1
QDR_GPS_DELAY_S = 0.1
# what the fix reports as eph: sqrt(var_n + var_e), as a receiver (and the simulator's
# profiles) define it, of both errors; 1 m per axis is 1.48 m of eph, not 1
QDR_GPS_EPH_M = math.sqrt(2.0 * (QDR_GPS_ERROR_M**2 + QDR_GPS_WHITE_M**2))
LAG_GRID_S = np.arange(-1.0, 1.5 + 1e-9, 0.005)
LAG_FINE_S = np.arange(-0.005, 0.005 + 1e-9, 0.001)  # about the coarse grid's best
EUROC_LEVEL_S = 1.0
R_NED_FROM_ZUP = Rotation.from_euler("x", 180.0, degrees=True)


def _table(path: Path, columns: list[str]) -> dict[str, np.ndarray]:
    """The named columns of a CSV (header names stripped, units in brackets ignored)."""
    if not path.is_file():
        raise LogFileError(path, "missing: the dataset folder needs this file")
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as error:
        raise LogFileError(path, f"cannot read ({error})") from None
    if len(rows) < 2:
        raise LogFileError(path, "no data rows")
    names = [h.strip().lstrip("#").split(" [")[0].split("(")[0].strip() for h in rows[0]]
    missing = [c for c in columns if c not in names]
    if missing:
        raise LogFileError(path, f"no column {', '.join(missing)} (it has {', '.join(names)})")
    body = [r for r in rows[1:] if r]
    out = {}
    try:  # EuRoC's nanosecond time stamps need all their 19 digits: integers
        for c in columns:
            i = names.index(c)
            kind = int if c == "timestamp" else float
            out[c] = np.array([kind(r[i]) for r in body], dtype=np.int64 if kind is int else float)
    except (ValueError, IndexError) as error:
        raise LogFileError(path, f"a row that is not numbers ({error})") from None
    return out


def mounting(imu_rotation_deg) -> Rotation:
    roll, pitch, yaw = imu_rotation_deg
    return Rotation.from_euler("ZYX", [yaw, pitch, roll], degrees=True)  # R = Rz Ry Rx


def estimate_lag_s(imu_t_s, gyro_rad_s, ref_t_s, ref_rot: Rotation) -> float:
    """The lag (s) with reference time t matching IMU time t + lag (see the docstring)."""
    steps = ref_rot[:-1].inv() * ref_rot[1:]
    dt = np.diff(ref_t_s)
    ok = dt > 1e-3
    rate_ref = steps.magnitude()[ok] / dt[ok]
    t0, t1 = ref_t_s[:-1][ok], ref_t_s[1:][ok]
    # the integral of the gyro, to average it over any interval by two interpolations;
    # each sample over the interval that ends at its time, as the estimators integrate it
    # (the sample before it would put the lag one IMU period, 8 ms at 120 Hz, late)
    cum = np.vstack([np.zeros(3), np.cumsum(gyro_rad_s[1:] * np.diff(imu_t_s)[:, None], 0)])

    def cost(lag: float) -> float:
        a, b = t0 + lag, t1 + lag
        inside = (a >= imu_t_s[0]) & (b <= imu_t_s[-1])
        if inside.sum() < 20:
            return math.inf
        delta = np.column_stack(
            [np.interp(b[inside], imu_t_s, cum[:, k]) - np.interp(a[inside], imu_t_s, cum[:, k])
             for k in range(3)]
        )  # fmt: skip
        rate = np.linalg.norm(delta, axis=1) / (b[inside] - a[inside])
        return float(np.mean((rate - rate_ref[inside]) ** 2))

    coarse = min(LAG_GRID_S, key=cost)
    return float(min(coarse + LAG_FINE_S, key=cost))


POSITION_LAG_GRID_S = np.arange(-0.3, 0.3 + 1e-9, 0.005)


def estimate_position_lag_s(imu_t_s, accel_body, ref_t_s, ref_rot: Rotation, ned) -> float:
    """The lag (s) with the position at reference time t matching the IMU at t + lag
    (see the module docstring); ``ref_t_s`` already on the IMU's clock."""
    track_accel = np.gradient(np.gradient(ned[:, :2], ref_t_s, axis=0), ref_t_s, axis=0)
    smooth = uniform_filter1d(accel_body, size=max(1, round(0.1 / np.median(np.diff(imu_t_s)))),
                              axis=0)  # fmt: skip
    at_ref = np.column_stack([np.interp(ref_t_s, imu_t_s, smooth[:, k]) for k in range(3)])
    imu_accel = ref_rot.apply(at_ref)[:, :2]
    best, best_corr = 0.0, -math.inf
    for lag in POSITION_LAG_GRID_S:
        moved = np.column_stack([np.interp(ref_t_s, ref_t_s + lag, track_accel[:, k])
                                 for k in range(2)])  # fmt: skip
        ok = (ref_t_s > ref_t_s[0] + 0.5 + abs(lag)) & (ref_t_s < ref_t_s[-1] - 0.5 - abs(lag))
        denom = math.sqrt(float(np.sum(moved[ok] ** 2) * np.sum(imu_accel[ok] ** 2)))
        corr = float(np.sum(moved[ok] * imu_accel[ok])) / denom if denom > 0 else -math.inf
        if corr > best_corr:
            best, best_corr = float(lag), corr
    return best


def _write_imu(writer, t_us, gyro, accel) -> int:
    last = -1
    n = 0
    for k in range(len(t_us)):
        if t_us[k] <= last:  # a repeated time stamp (qdr Horizontal path 13)
            continue
        last = int(t_us[k])
        writer.write("sensors/imu", last, imu_payload(gyro[k], accel[k]))
        n += 1
    return n


def import_qdr(folder: Path, writer, *, partial: bool, imu_rotation_deg=None) -> None:
    rotation_deg = tuple(imu_rotation_deg or QDR_ROTATION_DEG)
    imu_path, gt_path = folder / "IMU_1.csv", folder / "GT.csv"
    imu = _table(imu_path, ["time", "Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z"])
    try:
        gt = _table(gt_path, ["time", "roll", "pitch", "compass_heading", "North", "East",
                              "Down"])  # fmt: skip
    except LogFileError:
        if not partial:
            raise
        gt = None
    r_bs = mounting(rotation_deg)
    t_s = imu["time"]
    gyro = r_bs.apply(np.radians(np.column_stack([imu[f"Gyr_{a}"] for a in "XYZ"])))
    accel = r_bs.apply(np.column_stack([imu[f"Acc_{a}"] for a in "XYZ"]))
    t_us = np.round(t_s * 1e6).astype(np.int64)
    writer.meta(int(t_us[0]), {"dataset": "qdr", "folder": str(folder),
                               "imu_rotation_deg": list(rotation_deg),
                               "gps_delay_s": None if gt is None else QDR_GPS_DELAY_S,
                               "credit": "Hurwitz and Klein 2023, CC BY 4.0"},
                source="qdr")  # fmt: skip
    n = _write_imu(writer, t_us, gyro, accel)
    notes = writer.result.notes
    notes.append(f"{n} IMU samples, mounting (roll, pitch, yaw) {rotation_deg} deg")
    if gt is None:
        writer.result.complete = False
        notes.append(f"no reference: {gt_path.name} missing or unreadable (--partial)")
        return
    euler = np.column_stack([gt["compass_heading"], gt["pitch"], gt["roll"]])
    ref_rot = Rotation.from_euler("ZYX", euler, degrees=True)
    lag_s = estimate_lag_s(t_s, gyro, gt["time"], ref_rot)
    notes.append(f"GT clock lag {lag_s:+.3f} s estimated (GT time t = IMU time t + lag)")
    writer.file.add_metadata("qdr", {"gt_lag_s": lag_s, "imu_rotation_deg": list(rotation_deg)})
    # (the position lag is added below, in the notes: the metadata record is written once)
    q_xyzw = ref_rot.as_quat()
    ned = np.column_stack([gt["North"], gt["East"], gt["Down"]])
    lla = np.column_stack(ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], *QDR_ORIGIN))
    ref_t_us = np.round((gt["time"] + lag_s) * 1e6).astype(np.int64)
    pos_lag_s = estimate_position_lag_s(t_s, accel, gt["time"] + lag_s, ref_rot, ned)
    notes.append(f"RTK position lag {pos_lag_s:+.3f} s estimated against the accelerometer "
                 "(positions moved by it too)")  # fmt: skip
    pos_t_us = ref_t_us + round(pos_lag_s * 1e6)
    for k, t in enumerate(ref_t_us):
        if t < 0:
            continue
        q = (q_xyzw[k, 3], *q_xyzw[k, :3])
        writer.write("reference/attitude", t, attitude_reference(
            GROUND_TRUTH, "DJI flight controller attitude (qdr GT.csv)", q))  # fmt: skip
    for k, t in enumerate(pos_t_us):
        if t < 0:
            continue
        writer.write("reference/position", t, position_reference(
            GROUND_TRUTH, "RTK N/E, height above take-off (qdr GT.csv)", ned[k],
            lla=tuple(lla[k])))  # fmt: skip
    n_gps = _write_degraded_gps(writer, folder.name, pos_t_us, ned)
    notes.append(
        f"{n_gps} GPS fixes degraded from the RTK track: 5 Hz, {QDR_GPS_ERROR_M} m "
        f"correlated error (tau {QDR_GPS_ERROR_TAU_S} s), {QDR_GPS_DELAY_S} s late"
    )


def _write_degraded_gps(writer, name: str, ref_t_us, ned) -> int:
    """The RTK track as a receiver would give it (see the module docstring)."""
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    t_s = ref_t_us * 1e-6
    vel = np.gradient(ned, t_s, axis=0)
    pick = np.arange(0, len(t_s), QDR_GPS_EVERY)
    err = np.zeros(2)
    n, last_s = 0, None
    for k in pick:
        dt_s = 0.0 if last_s is None else t_s[k] - last_s
        last_s = t_s[k]
        phi = math.exp(-dt_s / QDR_GPS_ERROR_TAU_S)
        err = (rng.normal(0.0, QDR_GPS_ERROR_M, 2) if n == 0 else
               phi * err + rng.normal(0.0, QDR_GPS_ERROR_M * math.sqrt(1 - phi**2), 2))  # fmt: skip
        north, east = ned[k, :2] + err + rng.normal(0.0, QDR_GPS_WHITE_M, 2)
        lat, lon, alt = ned2geodetic(north, east, ned[k, 2], *QDR_ORIGIN)
        v = vel[k] + rng.normal(0.0, QDR_GPS_VEL_NOISE_MPS, 3)
        arrive_us = int(ref_t_us[k] + round(QDR_GPS_DELAY_S * 1e6))
        if arrive_us < 0:
            continue
        writer.write("sensors/gps", arrive_us, {
            "fix_type": 3, "lat_deg": float(lat), "lon_deg": float(lon),
            "alt_msl_m": float(alt), "vel_ned_mps": [float(x) for x in v],
            "eph_m": QDR_GPS_EPH_M, "epv_m": 3.0, "satellites_visible": 12,
            "speed_acc_mps": QDR_GPS_VEL_NOISE_MPS,
        })  # fmt: skip
        n += 1
    return n


def _euroc_root(folder: Path) -> Path:
    return folder / "mav0" if (folder / "mav0").is_dir() else folder


def import_euroc(folder: Path, writer, *, partial: bool, imu_rotation_deg=None) -> None:
    root = _euroc_root(folder)
    imu = _table(root / "imu0" / "data.csv", ["timestamp", *(f"w_RS_S_{a}" for a in "xyz"),
                                              *(f"a_RS_S_{a}" for a in "xyz")])  # fmt: skip
    gt_path = root / "state_groundtruth_estimate0" / "data.csv"
    columns = ["timestamp", *(f"p_RS_R_{a}" for a in "xyz"), *(f"q_RS_{a}" for a in "wxyz"),
               *(f"v_RS_R_{a}" for a in "xyz")]  # fmt: skip
    try:
        gt = _table(gt_path, columns)
    except LogFileError:
        if not partial:
            raise
        gt = None
    t_us = imu["timestamp"] // 1000  # ns -> us
    gyro_s = np.column_stack([imu[f"w_RS_S_{a}"] for a in "xyz"])
    accel_s = np.column_stack([imu[f"a_RS_S_{a}"] for a in "xyz"])
    if imu_rotation_deg is not None:
        r_bs, how = mounting(imu_rotation_deg), f"(roll, pitch, yaw) {tuple(imu_rotation_deg)}"
    else:
        first = (t_us - t_us[0]) <= EUROC_LEVEL_S * 1e6
        up = accel_s[first].mean(axis=0)
        r_bs = Rotation.align_vectors([[0.0, 0.0, -1.0]], [up / np.linalg.norm(up)])[0]
        rotvec_deg = tuple(round(float(v), 2) for v in np.degrees(r_bs.as_rotvec()))
        how = f"levelled from the first second (rotation vector {rotvec_deg} deg)"
    writer.meta(int(t_us[0]), {"dataset": "euroc", "folder": str(folder),
                               "imu_rotation": how}, source="euroc")  # fmt: skip
    n = _write_imu(writer, t_us, r_bs.apply(gyro_s), r_bs.apply(accel_s))
    notes = writer.result.notes
    notes.append(f"{n} IMU samples, mounting {how}")
    if gt is None:
        writer.result.complete = False
        notes.append(f"no reference: {gt_path} missing or unreadable (--partial)")
        return
    q_rs = Rotation.from_quat(np.column_stack([gt[f"q_RS_{a}"] for a in "xyzw"]))
    q_nb = (R_NED_FROM_ZUP * q_rs * r_bs.inv()).as_quat()
    pos = R_NED_FROM_ZUP.apply(np.column_stack([gt[f"p_RS_R_{a}"] for a in "xyz"]))
    vel = R_NED_FROM_ZUP.apply(np.column_stack([gt[f"v_RS_R_{a}"] for a in "xyz"]))
    for k, t in enumerate(gt["timestamp"] // 1000):
        q = (q_nb[k, 3], *q_nb[k, :3])
        writer.write("reference/attitude", t, attitude_reference(
            GROUND_TRUTH, "EuRoC state_groundtruth_estimate0", q))  # fmt: skip
        writer.write("reference/position", t, position_reference(
            GROUND_TRUTH, "EuRoC state_groundtruth_estimate0", pos[k], vel[k]))  # fmt: skip


def import_dataset(folder: Path, writer, *, partial: bool = False, imu_rotation_deg=None):
    from logs.importing import detect

    run = import_euroc if detect(folder) == "euroc" else import_qdr
    run(Path(folder), writer, partial=partial, imu_rotation_deg=imu_rotation_deg)
