"""quad-logs convert on inputs written here: a DataFlash log (tests/dataflash_writer.py),
a tlog with IMU messages, a EuRoC folder; and the bad inputs, each."""

from __future__ import annotations

import math
import struct
import subprocess
import sys

import numpy as np
import pytest
from dataflash_writer import rest_then_turn_log
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from logs.cli import main
from logs.reader import read_log
from logs.tlog import write_tlog


def _run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _gravity_in_ned(quat_wxyz, accel_body):
    """The specific force rotated into NED by the reference attitude."""
    q = np.asarray(quat_wxyz, float)
    return Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]])).apply(accel_body)


def test_dataflash_converts_with_ardupilot_units_and_frames(tmp_path, capsys):
    facts = rest_then_turn_log(tmp_path / "00000001.BIN")
    out = tmp_path / "flight.mcap"
    code, text, err = _run(["convert", tmp_path / "00000001.BIN", out], capsys)
    assert code == 0, err
    assert "from dataflash" in text
    log = read_log(out)
    imu = log.topic("sensors/imu")
    assert len(imu) == len(facts["imu"])
    assert imu.time_us[0] == facts["imu"][0][0]  # the log's TimeUS
    assert np.nanmean(imu["accel_mps2"][:, 2]) == pytest.approx(-9.81, abs=1e-5)
    assert imu["gyro_rad_s"][0] == pytest.approx(facts["bias"], abs=1e-6)
    assert imu["mag_gauss"][5] == pytest.approx([0.2, 0.01, 0.4])  # milligauss -> gauss
    gps = log.topic("sensors/gps")
    assert list(gps.time_us) == facts["gps"]
    assert gps["lat_deg"][0] == pytest.approx(facts["lat"], abs=1e-7)  # L: 1e-7 deg
    assert gps["eph_m"][0] == pytest.approx(0.8)  # HDop, no GPA
    baro = log.topic("sensors/baro")
    assert baro["pressure_hpa"][0] == pytest.approx(950.0)
    assert baro["pressure_alt_m"][0] == pytest.approx(540.0, abs=2.0)  # ISA at 950 hPa
    ref = log.topic("reference/attitude")
    assert set(ref["kind"]) == {"autopilot estimate"}
    assert ref["euler_deg"][0] == pytest.approx([1.0, -2.0, 30.0], abs=1e-6)
    assert log.topic("reference/position")["lat_deg"][0] == pytest.approx(facts["lat"])
    assert log.topic("actuators")["pulse_ms"][0] == pytest.approx([1.5, 1.51, 1.52, 1.53])
    mode = log.topic("mode")
    assert list(mode["mode"]) == ["loiter"] * 3
    assert list(mode["armed"]) == [False, True, True]
    assert list(mode["landed"]) == [True, True, False]
    assert log.topic("event")["text"][0] == "ArduCopter V4.5.7"
    assert "foxglove/gps" in log.channels


def _imu_tlog(path) -> dict:
    """A tlog of a vehicle at rest: RAW_IMU at 50 Hz (milli-g, mrad/s, mgauss, stamped
    with the vehicle's boot time), the radio adding 0-30 ms of delay to each record."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    t0, boot0 = 1_700_000_000_000_000, 5_000_000
    rng = np.random.default_rng(1)
    frames = []
    for k in range(250):
        boot = boot0 + k * 20_000
        delay = int(rng.integers(0, 30_000))
        if k % 50 == 0:
            hb = mavlink.MAVLink_heartbeat_message(2, 3, 1, 0, 4, 3)
            frames.append((t0 + boot + delay, hb.pack(mav)))
        raw = mavlink.MAVLink_raw_imu_message(boot, 0, 0, -1000, 10, -20, 5, 200, 10, 400)
        frames.append((t0 + boot + delay + 1, raw.pack(mav)))
        if k % 5 == 0:
            q = mavlink.MAVLink_attitude_quaternion_message(boot // 1000, 1.0, 0.0, 0.0, 0.0,
                                                            0, 0, 0)  # fmt: skip
            frames.append((t0 + boot + delay + 2, q.pack(mav)))
            p = mavlink.MAVLink_scaled_pressure_message(boot // 1000, 950.0, 0.0, 2150)
            frames.append((t0 + boot + delay + 3, p.pack(mav)))
    frames.sort(key=lambda f: f[0])
    write_tlog(path, frames)
    return {"boot0": boot0}


def test_tlog_imu_is_stamped_with_the_vehicles_clock(tmp_path, capsys):
    _imu_tlog(tmp_path / "rest.tlog")
    out = tmp_path / "rest.mcap"
    code, _, err = _run(["convert", tmp_path / "rest.tlog", out], capsys)
    assert code == 0, err
    log = read_log(out)
    imu = log.topic("sensors/imu")
    assert len(imu) == 250
    assert np.all(np.diff(imu.time_us) == 20_000)  # the vehicle's 50 Hz, not the radio's
    assert imu["accel_mps2"][0] == pytest.approx([0.0, 0.0, -9.80665])  # milli-g
    assert imu["gyro_rad_s"][0] == pytest.approx([0.01, -0.02, 0.005])  # mrad/s
    assert imu["mag_gauss"][0] == pytest.approx([0.2, 0.01, 0.4])  # mgauss
    assert log.topic("sensors/baro")["temperature_degc"][0] == pytest.approx(21.5)
    ref = log.topic("reference/attitude")
    assert ref["source"][0] == "MAVLink ATTITUDE_QUATERNION"
    # level reference: the accelerometer at rest lies along gravity
    g = _gravity_in_ned(ref["quat_wxyz"][:1], imu["accel_mps2"][:1])
    assert g[0] == pytest.approx([0, 0, -9.80665], abs=1e-6)


def _euroc(root, *, with_gt=True) -> Rotation:
    """A EuRoC MAV folder: the IMU at rest with its x axis up (EuRoC's S frame is not
    FRD), 200 Hz for 3 s; ground truth: the S -> R (z up) rotation that puts x up."""
    imu_dir = root / "mav0" / "imu0"
    gt_dir = root / "mav0" / "state_groundtruth_estimate0"
    imu_dir.mkdir(parents=True)
    q_rs = Rotation.from_euler("y", -90.0, degrees=True)  # S's x axis -> R's z (up)
    up_s = q_rs.inv().apply([0.0, 0.0, 9.81])  # specific force at rest, in S
    lines = ["#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
             "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"]  # fmt: skip
    t0 = 1_403_636_579_758_555_392
    for k in range(600):
        lines.append(f"{t0 + k * 5_000_000},0.001,0.002,-0.001,{up_s[0]},{up_s[1]},{up_s[2]}")
    (imu_dir / "data.csv").write_text("\n".join(lines) + "\n")
    if with_gt:
        gt_dir.mkdir(parents=True)
        x, y, z, w = q_rs.as_quat()
        rows = [
            "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], "
            "q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1]"
        ]
        for k in range(0, 600, 2):
            rows.append(f"{t0 + k * 5_000_000},1.0,2.0,3.0,{w},{x},{y},{z},0,0,0")
        (gt_dir / "data.csv").write_text("\n".join(rows) + "\n")
    return q_rs


def test_euroc_folder_is_levelled_into_frd_and_its_truth_follows(tmp_path, capsys):
    _euroc(tmp_path / "MH_01")
    out = tmp_path / "mh.mcap"
    code, text, err = _run(["convert", tmp_path / "MH_01", out], capsys)
    assert code == 0, err
    assert "levelled" in text
    log = read_log(out)
    imu, ref = log.topic("sensors/imu"), log.topic("reference/attitude")
    assert len(imu) == 600 and imu.time_us[1] - imu.time_us[0] == 5000  # ns -> us
    assert imu["accel_mps2"][0] == pytest.approx([0, 0, -9.81], abs=1e-9)
    assert set(ref["kind"]) == {"ground truth"}
    g = _gravity_in_ned(ref["quat_wxyz"], imu["accel_mps2"][::2][: len(ref)])
    assert g == pytest.approx(np.tile([0, 0, -9.81], (len(g), 1)), abs=1e-6)
    pos = log.topic("reference/position")["pos_ned_m"][0]
    assert pos == pytest.approx([1.0, -2.0, -3.0])  # z up -> down


def test_a_qdr_folder_with_a_given_mounting(tmp_path, capsys):
    folder = tmp_path / "path_1"
    folder.mkdir()
    rows = ["time,Euler_X,Euler_Y,Euler_Z,Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z"]
    rows += [f"{k / 120},0,0,0,0,0,9.81,0,0,{10 * math.sin(k / 20)}" for k in range(1200)]
    (folder / "IMU_1.csv").write_text("\n".join(rows) + "\n")
    gt = ["time,distance(meters),speed(m/s), compass_heading(degrees), pitch(degrees), "
          "roll(degrees),height_above_takeoff(meters),North,East,Down"]  # fmt: skip
    gt += [f"{k / 10},0,0,0,0,0,3,0,0,0" for k in range(100)]
    (folder / "GT.csv").write_text("\n".join(gt) + "\n")
    out = tmp_path / "qdr.mcap"
    code, text, err = _run(["convert", folder, out, "--imu-rotation", "180,0,0"], capsys)
    assert code == 0, err
    assert "mounting (roll, pitch, yaw) (180.0, 0.0, 0.0)" in text and "lag" in text
    imu = read_log(out).topic("sensors/imu")
    assert imu["accel_mps2"][0] == pytest.approx([0, 0, -9.81], abs=1e-9)  # z up -> FRD
    assert imu["gyro_rad_s"][30, 2] == pytest.approx(-math.radians(10 * math.sin(1.5)))


# ------------------------------------------------------------------------ bad input
def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _ulog_without_imu() -> bytes:
    """A valid ULog (header, flag bits, one info message) that logged no topic."""
    data = b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 1000)  # magic, version 1, start
    flags = bytes(40)  # compat[8], incompat[8], appended offsets 3 x uint64
    data += struct.pack("<HB", len(flags), ord("B")) + flags
    key = b"char[7] sys_name"
    body = bytes([len(key)]) + key + b"PX4_SIM"
    return data + struct.pack("<HB", len(body), ord("I")) + body


def test_bad_inputs_get_one_line_exit_2_and_leave_no_output(tmp_path, capsys):
    good = tmp_path / "good.bin"
    rest_then_turn_log(good)
    data = good.read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[: len(data) // 2 + 7])  # inside a record
    no_imu = tmp_path / "no_imu.bin"
    rest_then_turn_log(no_imu, imu=False)
    other = tmp_path / "notes.bin"
    other.write_bytes(b"PK\x03\x04 a zip file, say")
    folder = tmp_path / "path_2"
    folder.mkdir()
    (folder / "IMU_1.csv").write_text("time,Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z\n0,0,0,9.8,0,0,0\n")
    euroc = tmp_path / "V1_01"
    _euroc(euroc, with_gt=False)
    no_imu_csv = tmp_path / "path_4"
    no_imu_csv.mkdir()
    (no_imu_csv / "GT.csv").write_text("time,North\n0,0\n")
    ulog_no_imu = tmp_path / "no_imu.ulg"
    ulog_no_imu.write_bytes(_ulog_without_imu())
    cut_ulog = tmp_path / "cut.ulg"
    cut_ulog.write_bytes(_ulog_without_imu() + struct.pack("<HB", 100, ord("I")) + b"abc")
    header_only = tmp_path / "header.ulg"
    header_only.write_bytes(b"ULog\x01\x12\x35\x01")
    cases = [
        (cut_ulog, "truncated ULog: it ends inside a message"),
        (header_only, "truncated ULog: it ends inside its 16-byte header"),
        (ulog_no_imu, "no IMU samples (no sensor_combined)"),
        (no_imu_csv, "IMU_1.csv: missing"),
        (cut, "truncated DataFlash log"),
        (no_imu, "no IMU samples"),
        (other, "not a log this tool reads"),
        (folder, "GT.csv: missing"),
        (euroc, "data.csv: missing"),
        (tmp_path / "nothing.ulg", "no such file"),
    ]
    for source, words in cases:
        out = tmp_path / f"{source.name}.mcap"
        code, _, err = _run(["convert", source, out], capsys)
        line = _one_line(err)
        assert code == 2 and words in line and source.name in line, (source, err)
        assert not out.exists() and not list(tmp_path.glob(".*.part")), source


def test_partial_converts_what_reads_and_says_how_much(tmp_path, capsys):
    good = tmp_path / "good.bin"
    facts = rest_then_turn_log(good)
    data = good.read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[: len(data) // 2 + 7])
    out = tmp_path / "cut.mcap"
    code, text, err = _run(["convert", cut, out, "--partial"], capsys)
    assert code == 0, err
    assert "truncated: converted the" in text and f"of {len(data) // 2 + 7} bytes" in text
    n = len(read_log(out).topic("sensors/imu"))
    assert 0.3 * len(facts["imu"]) < n < 0.7 * len(facts["imu"])
    folder = tmp_path / "path_3"
    folder.mkdir()
    (folder / "IMU_1.csv").write_text("time,Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z\n0,0,0,9.8,0,0,0\n")
    code, text, err = _run(["convert", folder, tmp_path / "p3.mcap", "--partial"], capsys)
    assert code == 0 and "no reference: GT.csv missing" in text, err


def test_the_command_prints_no_traceback_for_an_output_that_exists(tmp_path):
    good = tmp_path / "good.bin"
    rest_then_turn_log(good)
    (tmp_path / "x.mcap").write_bytes(b"keep me")
    run = subprocess.run([sys.executable, "-m", "logs.cli", "convert", str(good),
                          str(tmp_path / "x.mcap")], capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 2 and "exists" in _one_line(run.stderr)
    assert (tmp_path / "x.mcap").read_bytes() == b"keep me"
