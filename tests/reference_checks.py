"""Checks shared by the tests of the report on imported logs (tests/unit and
tests/flight): the report's "ours against the reference" against quad-logs replay."""

from __future__ import annotations

import json

import numpy as np
import pytest

from companion.estimation import CONVERGE_S, GYRO_CAL_S
from logs.cli import main
from logs.flight_log import wrap_deg
from logs.reader import read_log
from logs.replay_real import airborne
from logs.report import write_report

PLOTS = ("plot_reference_attitude", "plot_reference_track")


def replay_json(path, capsys) -> dict:
    """What ``quad-logs replay FILE --json`` prints, without its run time."""
    code = main(["replay", str(path), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    result = json.loads(out.out)
    result.pop("elapsed_s")
    return result


def report_against_replay(path, out_dir, capsys):
    """Write the report of ``path`` and check it shows the replay's numbers, and that the
    error series it draws give those numbers over the window the replay compares."""
    result = write_report(path, out_dir)
    numbers = dict(result.metrics["replay"])
    numbers.pop("elapsed_s")
    assert numbers == replay_json(path, capsys)
    on_disk = json.loads(result.metrics_path.read_text())["replay"]
    assert {k: v for k, v in on_disk.items() if k != "elapsed_s"} == numbers
    page = result.html_path.read_text()
    assert "Ours against the reference" in page and f"{numbers['tilt_rmse_deg']:.3f}" in page
    assert all(f'id="{name}"' in page for name in PLOTS), "an attitude and a map figure"
    ref = result.reference
    log = read_log(path)
    t0_us = int(log.topic("sensors/imu").time_us[0])
    t_us = np.round(ref.tilt_error_deg.t_s * 1e6).astype(np.int64) + log.t0_us
    inside, _ = airborne(log, t_us)
    compared = inside & (t_us >= t0_us + round((GYRO_CAL_S + CONVERGE_S) * 1e6))
    assert compared.sum() == numbers["compared_samples"]
    tilt = ref.tilt_error_deg.values[compared]
    assert np.sqrt(np.mean(tilt**2)) == pytest.approx(numbers["tilt_rmse_deg"], rel=1e-9)
    yaw = ref.yaw_error_deg.values[compared]
    assert np.sqrt(np.mean(yaw**2)) == pytest.approx(numbers["yaw_rmse_deg"], rel=1e-9)
    without = wrap_deg(yaw - numbers["yaw_offset_deg"])
    assert np.sqrt(np.mean(without**2)) == pytest.approx(
        numbers["yaw_rmse_offset_removed_deg"], rel=1e-9
    )
    if numbers["h_rmse_m"] is not None:  # the filter and raw GPS over replay's window
        h = ref.h_error_m
        h_us = np.round(h.t_s * 1e6).astype(np.int64) + log.t0_us
        inside, _ = airborne(log, h_us)
        assert np.sqrt(np.mean(h.values[inside] ** 2)) == pytest.approx(
            numbers["h_rmse_m"], rel=1e-6
        )
        first, last = h.t_s[inside][[0, -1]]
        g = ref.gps_h_error_m
        within = (g.t_s >= first) & (g.t_s <= last)
        assert np.sqrt(np.mean(g.values[within] ** 2)) == pytest.approx(
            numbers["gps_h_rmse_m"], rel=1e-6, abs=1e-6
        )
    return result, numbers, log
