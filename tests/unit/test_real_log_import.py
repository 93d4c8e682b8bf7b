"""The importers on the real files of ../shared/data/real (skipped without them): rates,
units and frames checked against the files themselves, read independently."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHARED
from scipy.spatial.transform import Rotation

from logs.importing import convert
from logs.reader import read_log

REAL = SHARED / "data" / "real"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason=f"no shared real data at {REAL}")


def _rotate(quat_wxyz, vectors):
    q = np.asarray(quat_wxyz, float)
    return Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]])).apply(vectors)


def _at(t_us, ref):
    """Rows of ``ref`` (a TopicData) last at or before each of ``t_us``."""
    return np.clip(np.searchsorted(ref.time_us, t_us, side="right") - 1, 0, len(ref) - 1)


@pytest.fixture(scope="module")
def px4(tmp_path_factory):
    out = tmp_path_factory.mktemp("px4") / "quadrotor_local.mcap"
    result = convert(REAL / "px4" / "quadrotor_local.ulg", out)
    return result, read_log(out)


def test_px4_imu_at_its_rate_in_frd_and_px4s_attitude_puts_it_on_gravity(px4):
    from pyulog import ULog

    _, log = px4
    imu, ref, mode = log.topic("sensors/imu"), log.topic("reference/attitude"), log.topic("mode")
    raw = next(d for d in ULog(str(REAL / "px4" / "quadrotor_local.ulg"), ["sensor_combined"])
               .data_list if d.name == "sensor_combined")  # fmt: skip
    assert len(imu) == len(raw.data["timestamp"])
    assert list(imu.time_us[:3]) == list(raw.data["timestamp"][:3])  # PX4's boot time
    rate_hz = 1e6 / np.median(np.diff(imu.time_us))
    assert 200 < rate_hz < 240  # about 219 Hz (README)
    # on the ground before take-off (PX4's land detector): level, about -9.8 on FRD z
    take_off = mode.time_us[np.flatnonzero(~np.asarray(mode["landed"], bool))[0]]
    ground = imu.time_us < take_off
    accel = imu["accel_mps2"][ground]
    assert np.mean(accel[:, 2]) == pytest.approx(-9.8, abs=0.3)
    in_ned = _rotate(ref["quat_wxyz"][_at(imu.time_us[ground], ref)], accel)
    assert np.mean(in_ned, axis=0) == pytest.approx([0, 0, -9.8], abs=0.25)
    assert set(ref["kind"]) == {"autopilot estimate"}
    # airborne 88 of 92 s (README)
    airborne_s = (mode.time_us[-2] - take_off) * 1e-6
    assert 85 < airborne_s < 89


def test_px4_gps_and_magnetometer_as_the_log_has_them(px4):
    from pyulog import ULog

    _, log = px4
    ulog = ULog(str(REAL / "px4" / "quadrotor_local.ulg"), ["vehicle_gps_position"])
    raw = ulog.data_list[0].data
    gps = log.topic("sensors/gps")
    assert list(gps.time_us) == list(raw["timestamp"])
    assert list(gps["fix_type"]) == list(raw["fix_type"])  # no usable fix in this log
    assert gps["lat_deg"] == pytest.approx(raw["latitude_deg"])
    mag = log.topic("sensors/imu")["mag_gauss"]
    field = np.linalg.norm(mag[np.isfinite(mag).all(axis=1)], axis=1)
    assert 0.2 < np.median(field) < 0.7  # the Earth's field, in gauss


def test_px4_handheld_board_old_log_layout(tmp_path):
    out = tmp_path / "sample.mcap"
    result = convert(REAL / "px4" / "pyulog_sample.ulg", out)
    assert "sensor_combined.magnetometer_ga" in result.notes[0]  # the old layout
    log = read_log(out)
    imu, ref = log.topic("sensors/imu"), log.topic("reference/attitude")
    assert 230 < 1e6 / np.median(np.diff(imu.time_us)) < 260  # about 248 Hz
    first = imu.time_us < imu.time_us[0] + 1_000_000  # at rest on the bench at the start
    in_ned = _rotate(ref["quat_wxyz"][_at(imu.time_us[first], ref)], imu["accel_mps2"][first])
    assert np.mean(in_ned, axis=0) == pytest.approx([0, 0, -9.8], abs=0.3)
    assert not log.has("sensors/gps")


@pytest.mark.parametrize("path", ["Horizontal/path_1", "Horizontal/path_13", "StraightLine/path_1"])
def test_qdr_mounting_and_lag_put_the_accelerometer_on_djis_gravity(path, tmp_path):
    out = tmp_path / "qdr.mcap"
    result = convert(REAL / "qdr" / path, out)
    lag_note = next(n for n in result.notes if "lag" in n)
    lag_s = float(lag_note.split("lag ")[1].split(" s")[0])
    assert 0.0 < lag_s < 0.75  # the README's 0.04-0.7 s per path
    log = read_log(out)
    imu, ref = log.topic("sensors/imu"), log.topic("reference/attitude")
    assert 115 < 1e6 / np.median(np.diff(imu.time_us)) < 125  # 120 Hz
    assert set(ref["kind"]) == {"ground truth"}
    inside = (imu.time_us >= ref.time_us[0]) & (imu.time_us <= ref.time_us[-1])
    in_ned = _rotate(ref["quat_wxyz"][_at(imu.time_us[inside], ref)], imu["accel_mps2"][inside])
    # a periodic or straight path: the mean specific force is gravity, within the
    # 1.5-2.4 deg constant tilt offset the README found (0.4 m/s^2)
    assert np.mean(in_ned, axis=0) == pytest.approx([0, 0, -9.8], abs=0.5)


def test_a_truncated_ulog_is_refused_and_converted_with_partial(tmp_path, capsys):
    from logs.cli import main

    data = (REAL / "px4" / "pyulog_sample.ulg").read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: len(data) // 3])
    out = tmp_path / "cut.mcap"
    assert main(["convert", str(cut), str(out)]) == 2  # bad input
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cut.ulg: truncated ULog" in err[0] and not out.exists()
    assert main(["convert", str(cut), str(out), "--partial"]) == 0
    text = capsys.readouterr().out
    assert "truncated: converted the first" in text and f"of {len(data) // 3} bytes" in text
    n = len(read_log(out).topic("sensors/imu"))
    assert 0.2 * 17070 < n < 0.45 * 17070  # about a third of the log's samples


def test_qdr_rtk_track_degraded_to_a_late_5hz_gps_as_said(tmp_path):
    from core.geodesy import geodetic2ned
    from logs.datasets import QDR_GPS_DELAY_S, QDR_ORIGIN
    from logs.replay_real import gps_delay_s

    out = tmp_path / "qdr.mcap"
    result = convert(REAL / "qdr" / "Horizontal/path_2", out)
    assert any("GPS fixes degraded from the RTK track" in n for n in result.notes)
    log = read_log(out)
    gps, ref = log.topic("sensors/gps"), log.topic("reference/position")
    assert 4.5 < 1e6 / np.median(np.diff(gps.time_us)) < 5.5  # 5 Hz
    assert gps_delay_s(log) == QDR_GPS_DELAY_S  # the meta tells the replay
    n, e, _ = geodetic2ned(gps["lat_deg"], gps["lon_deg"], gps["alt_msl_m"], *QDR_ORIGIN)
    # each fix is the track QDR_GPS_DELAY_S before it arrived, off by about a metre
    measured_us = gps.time_us - round(QDR_GPS_DELAY_S * 1e6)
    ref_ned = np.asarray(ref["pos_ned_m"], float)
    rn = np.interp(measured_us, ref.time_us, ref_ned[:, 0])
    re = np.interp(measured_us, ref.time_us, ref_ned[:, 1])
    err = np.hypot(np.asarray(n) - rn, np.asarray(e) - re)
    assert 0.3 < float(np.sqrt(np.mean(err**2))) < 4.0
    # and the reference positions are geodetic too, about the same origin
    rn2, re2, _ = geodetic2ned(ref["lat_deg"], ref["lon_deg"], ref["alt_msl_m"], *QDR_ORIGIN)
    assert np.asarray(rn2) == pytest.approx(ref_ned[:, 0], abs=1e-3)
    assert np.asarray(re2) == pytest.approx(ref_ned[:, 1], abs=1e-3)
    # reproducible: the same conversion gives the same fixes
    again = tmp_path / "again.mcap"
    convert(REAL / "qdr" / "Horizontal/path_2", again)
    assert read_log(again).topic("sensors/gps")["lat_deg"] == pytest.approx(gps["lat_deg"])
