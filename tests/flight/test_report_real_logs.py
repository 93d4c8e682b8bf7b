"""quad-logs report on real logs converted from ../shared/data/real: a PX4 ULog and a qdr
Horizontal path. The page shows the companion's estimation against the log's reference
with the numbers of quad-logs replay, and the error series it draws give them."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHARED
from reference_checks import report_against_replay

from logs.cli import main

REAL = SHARED / "data" / "real"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason=f"no shared real data at {REAL}")


def _convert(source, out, capsys):
    assert main(["convert", str(source), str(out)]) == 0
    capsys.readouterr()


def test_the_report_of_a_px4_flight_shows_ours_against_px4s_estimate(tmp_path, capsys):
    path = tmp_path / "px4.mcap"
    _convert(REAL / "px4" / "quadrotor_local.ulg", path, capsys)
    result, numbers, _ = report_against_replay(path, tmp_path / "report", capsys)
    ref = result.reference
    assert numbers["reference"] == "PX4 vehicle_attitude"
    assert numbers["window"].startswith("airborne")  # PX4's land detector
    # vehicle_local_position without a global origin: drawn in its own frame; the
    # log's GPS never had a 3-D fix, so there is no filter track and no position error
    assert "own NED frame" in ref.frame and ref.ours_track is None and ref.h_error_m is None
    assert any("never started" in note for note in ref.notes)
    assert np.ptp(ref.reference_track.ned_m[:, :2], axis=0).max() > 10.0  # it flew
    # ours follows PX4 in roll and pitch: the same tilt as replay within the window
    assert numbers["tilt_rmse_deg"] < 5.0 and not numbers["diverged"]


def test_the_report_of_a_qdr_path_shows_ours_against_djis_attitude(tmp_path, capsys):
    path = tmp_path / "qdr.mcap"
    _convert(REAL / "qdr" / "Horizontal" / "path_1", path, capsys)
    result, numbers, _ = report_against_replay(path, tmp_path / "report", capsys)
    ref = result.reference
    assert numbers["reference_kind"] == "ground truth"
    # the importer writes the RTK track degraded to a GPS, and the RTK track itself
    # as the geodetic reference: all three tracks on one map, and both errors
    assert ref.frame == "metres about home (the first 3-D GPS fix)"
    assert all(t is not None for t in (ref.reference_track, ref.ours_track, ref.gps_track))
    assert ref.h_error_m is not None and 0.0 < numbers["gps_h_rmse_m"] < 5.0
    assert 'id="plot_reference_position_error"' in result.html_path.read_text()
