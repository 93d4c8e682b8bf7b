"""quad-logs replay on an imported log gives what a direct run of the companion's
estimation stage (companion/estimation.py) gives on the same samples."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import SHARED
from dataflash_writer import rest_then_turn_log
from scipy.spatial.transform import Rotation

from companion.attitude import DEFAULT_ESTIMATOR
from companion.estimation import CONVERGE_S, GYRO_CAL_S, Estimation
from companion.pipeline import PipelineConfig
from companion.vehicle_link import GpsReading, ImuSample
from core.geodesy import geodetic2ned
from logs.cli import main
from logs.importing import isa_altitude_m

REAL = SHARED / "data" / "real"


def _replay_json(path, capsys, *extra) -> dict:
    code = main(["replay", str(path), "--json", *extra])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def _tilt_deg(q_est_wxyz, q_ref_wxyz) -> np.ndarray:
    """Angle between the vertical as each attitude puts it in the body frame (heading-free
    tilt), from scipy's rotations (an independent oracle)."""

    def z_axis(q):
        q = np.atleast_2d(q)
        rot = Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]]))
        return rot.inv().apply([0, 0, 1.0])

    cos = np.einsum("ij,ij->i", z_axis(q_est_wxyz), z_axis(q_ref_wxyz))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_replay_of_a_dataflash_log_equals_the_estimation_run_directly(tmp_path, capsys):
    facts = rest_then_turn_log(tmp_path / "flight.bin", seconds=20.0)
    assert main(["convert", str(tmp_path / "flight.bin"), str(tmp_path / "f.mcap")]) == 0
    capsys.readouterr()
    result = _replay_json(tmp_path / "f.mcap", capsys)
    assert result["estimator"] == DEFAULT_ESTIMATOR  # the companion's default
    assert result["gps_profile"] == PipelineConfig().gps_profile
    # the same samples, straight from what the log was written from
    est = Estimation(DEFAULT_ESTIMATOR, PipelineConfig().gps_profile)
    alt = isa_altitude_m(950.0)
    quats, positions = {}, {}
    gps_at = set(facts["gps"])
    for k, (t, gyro, accel) in enumerate(facts["imu"]):
        mag = (math.nan,) * 3 if k == 0 else (0.2, 0.01, 0.4)  # MAG logged after IMU 0
        gps = None
        if t in gps_at:
            gps = GpsReading(t, 3, facts["lat"], facts["lon"], facts["alt"], (0.0, 0.0, 0.0),
                             0.0, 0.0, 0.8, 1.6, 12)  # fmt: skip
        due = est.step(ImuSample(t, gyro, accel, mag, alt, 950.0), gps, None)
        if est.calibrated and est.att is not None:
            quats[t] = est.att.quat_wxyz
        if due and est.kf.initialised:
            positions[t] = est.kf.x[:2].copy()
    # compared: ATT (10 Hz) after calibration + convergence, airborne (EV 28 at 4 s)
    t0 = facts["imu"][0][0]
    times = [t for t, *_ in facts["imu"][::10] if t >= t0 + (GYRO_CAL_S + CONVERGE_S) * 1e6]
    ref = Rotation.from_euler("ZYX", [30.0, -2.0, 1.0], degrees=True).as_quat()
    ref_wxyz = np.tile([ref[3], *ref[:3]], (len(times), 1))
    tilt = _tilt_deg(np.array([quats[t] for t in times]), ref_wxyz)
    assert result["compared_samples"] == len(times)
    assert result["tilt_rmse_deg"] == pytest.approx(math.sqrt(np.mean(tilt**2)), rel=1e-9)
    assert result["tilt_rmse_deg"] > 1.0  # the roll wave: not a trivially level run
    assert result["gyro_bias_deg_s"] == pytest.approx(np.degrees(est.gyro_bias), rel=1e-12)
    # POS (5 Hz) is at the fixes' point: raw GPS is on it, the filter where it has gone
    # (the test's accelerometer stays level while the gyro rolls: it drifts)
    n0, e0, _ = geodetic2ned(facts["lat"], facts["lon"], facts["alt"] + 0.2, *est.kf.origin)
    pos_times = [t for t in facts["gps"] if t >= t0 + 4.0e6 and t >= min(positions)]
    filt = np.array([positions[max(p for p in positions if p <= t)] for t in pos_times])
    h = np.hypot(filt[:, 0] - n0, filt[:, 1] - e0)
    assert result["h_rmse_m"] == pytest.approx(math.sqrt(np.mean(h**2)), rel=1e-9)
    assert result["gps_h_rmse_m"] == pytest.approx(0.0, abs=1e-6)
    assert result["diverged"] == bool((tilt > 30.0).any() or (h > 100.0).any())


@pytest.mark.skipif(not REAL.is_dir(), reason=f"no shared real data at {REAL}")
def test_replay_of_a_px4_log_equals_the_estimation_fed_from_pyulog(tmp_path, capsys):
    from pyulog import ULog

    src = REAL / "px4" / "pyulog_sample.ulg"
    assert main(["convert", str(src), str(tmp_path / "s.mcap")]) == 0
    capsys.readouterr()
    result = _replay_json(tmp_path / "s.mcap", capsys, "--estimator", "ekf")
    ulog = ULog(str(src), ["sensor_combined", "vehicle_attitude"])
    sc = next(d.data for d in ulog.data_list if d.name == "sensor_combined")
    va = next(d.data for d in ulog.data_list if d.name == "vehicle_attitude")
    t = sc["timestamp"].astype(np.int64)
    gyro = np.column_stack([sc[f"gyro_rad[{k}]"] for k in range(3)])
    accel = np.column_stack([sc[f"accelerometer_m_s2[{k}]"] for k in range(3)])
    mag = np.column_stack([sc[f"magnetometer_ga[{k}]"] for k in range(3)])
    mag_t = t + sc["magnetometer_timestamp_relative"].astype(np.int64)
    order = np.argsort(mag_t, kind="stable")
    est = Estimation("ekf", PipelineConfig().gps_profile)
    q_at, last = [], None
    j = -1
    for k in range(len(t)):
        while j + 1 < len(order) and mag_t[order[j + 1]] <= t[k]:
            j += 1
        m = tuple(mag[order[j]]) if j >= 0 and t[k] - mag_t[order[j]] <= 1e6 else (math.nan,) * 3
        est.step(ImuSample(int(t[k]), tuple(gyro[k]), tuple(accel[k]), m, math.nan, math.nan),
                 None, None)  # fmt: skip
        q_at.append(est.att.quat_wxyz if est.calibrated and est.att is not None else last)
        last = q_at[-1]
    ref_t = va["timestamp"].astype(np.int64)  # this old log has no timestamp_sample
    keep = ref_t >= t[0] + (GYRO_CAL_S + CONVERGE_S) * 1e6
    idx = np.searchsorted(t, ref_t[keep], side="right") - 1
    ours = np.array([q_at[i] for i in idx], float)
    ref = np.column_stack([va[f"q[{k}]"] for k in range(4)])[keep]
    tilt = _tilt_deg(ours, ref)
    assert result["compared_samples"] == int(keep.sum())
    assert result["tilt_rmse_deg"] == pytest.approx(math.sqrt(np.mean(tilt**2)), rel=1e-6)
    assert result["h_rmse_m"] is None and result["gps_h_rmse_m"] is None  # no GPS
