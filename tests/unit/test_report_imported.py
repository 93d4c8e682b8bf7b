"""quad-logs report on an imported log (a DataFlash log written by tests/dataflash_writer.py):
the companion's estimation against the log's reference, as quad-logs replay gives it."""

from __future__ import annotations

import numpy as np
import pytest
from dataflash_writer import rest_then_turn_log
from reference_checks import report_against_replay

from core.geodesy import geodetic2ned
from logs.cli import main


def test_the_report_of_an_imported_log_shows_ours_against_the_reference(tmp_path, capsys):
    facts = rest_then_turn_log(tmp_path / "flight.bin")
    path = tmp_path / "flight.mcap"
    assert main(["convert", str(tmp_path / "flight.bin"), str(path)]) == 0
    capsys.readouterr()
    result, numbers, log = report_against_replay(path, tmp_path / "report", capsys)
    ref = result.reference
    assert 'id="plot_reference_position_error"' in result.html_path.read_text()
    # the reference drawn is ATT as logged: roll 1, pitch -2, yaw 30 deg throughout
    assert ref.reference_euler_deg.values == pytest.approx(
        np.tile([1.0, -2.0, 30.0], (len(ref.reference_euler_deg.t_s), 1)), abs=1e-9
    )
    assert len(ref.ours_euler_deg.t_s) > 0.5 * len(facts["imu"])
    # the map is about home, the first fix; POS (the reference) is at the fixes' point
    assert result.metrics["home"]["source"] == "sensors/gps"
    pos_alt = float(np.float32(facts["alt"] + 0.2))  # POS Alt is a float32
    n, e, d = geodetic2ned(facts["lat"], facts["lon"], pos_alt,
                           facts["lat"], facts["lon"], facts["alt"])  # fmt: skip
    assert ref.reference_track.ned_m == pytest.approx(
        np.tile([n, e, d], (len(ref.reference_track), 1)), abs=1e-6
    )
    assert ref.gps_track is not None and ref.ours_track is not None
    assert np.hypot(*ref.ours_track.ned_m[0, :2]) < 1.0  # the filter starts on the first fix
    # raw GPS is on the reference; the filter drifts (report_against_replay checked
    # both series against replay's RMSEs over its window)
    assert ref.gps_h_error_m.values == pytest.approx(0.0, abs=1e-6)
    assert numbers["h_rmse_m"] > 1.0


def test_an_imported_log_without_an_imu_shows_its_reference_and_says_why_not_ours(tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from logs.report import write_report
    from logs.tlog import write_tlog

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    t0_us, boot0_us = 1_700_000_000_000_000, 5_000_000
    frames = []
    for k in range(50):  # ATTITUDE_QUATERNION at 10 Hz, level; the vehicle's HEARTBEAT
        boot_us = boot0_us + k * 100_000
        if k % 10 == 0:
            beat = mavlink.MAVLink_heartbeat_message(2, 3, 1, 0, 4, 3)
            frames.append((t0_us + boot_us, beat.pack(mav)))
        q = mavlink.MAVLink_attitude_quaternion_message(boot_us // 1000, 1.0, 0, 0, 0, 0, 0, 0)
        frames.append((t0_us + boot_us, q.pack(mav)))
    write_tlog(tmp_path / "att.tlog", frames)
    assert main(["convert", str(tmp_path / "att.tlog"), str(tmp_path / "att.mcap")]) == 0
    result = write_report(tmp_path / "att.mcap", tmp_path / "report")
    ref = result.reference
    assert result.metrics["replay"] is None and ref.ours_euler_deg is None
    assert ref.reference_euler_deg.values == pytest.approx(np.zeros((50, 3)), abs=1e-9)
    assert any("no sensors/imu" in note for note in ref.notes)
    page = result.html_path.read_text()
    assert 'id="plot_reference_attitude"' in page and "no sensors/imu" in page
