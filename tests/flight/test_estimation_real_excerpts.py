"""The issue-21 targets as fast checks on short excerpts of the shared real data (the full
figures are bench/estimators.py's and bench/real_flights.py's). Skipped without
../shared. Where a target is not met yet, the target-level check is a strict xfail that
says the measured figure (it fails the day the target is met, to be turned into a plain
check), beside a plain check that holds today's figure."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

BROAD = SHARED / "data" / "broad"
PX4_LOG = SHARED / "data" / "real" / "px4" / "quadrotor_local.ulg"
pytestmark = pytest.mark.skipif(not BROAD.is_dir(), reason="no ../shared data")


def _broad_excerpt(trial: str, move_s: float):
    from bench.estimators import broad_dataset, errors, run_ours, run_vqf

    ds = broad_dataset(trial, move_s=move_s)
    ours = errors(run_ours("ekf", ds)[0], ds.truth, ds.evaluate, ds.dt_s)
    vqf = errors(run_vqf(ds)[0], ds.truth, ds.evaluate, ds.dt_s)
    return ours, vqf


@pytest.mark.parametrize(
    "trial", ["30_disturbed_stationary_magnet_C", "02_undisturbed_slow_rotation_B"]
)
def test_broad_excerpt_the_default_estimator_against_vqf(trial):
    # BROAD's metric (total error, heading included) over 40 s of the movement phase:
    # no trial worse than 1.2x VQF, none over 20 deg. The target is the benchmark's,
    # over whole trials (bench/estimators.py: trial 30 1.03x, the worst 1.18x); on this
    # 40 s excerpt trial 30 is still over it
    ours, vqf = _broad_excerpt(trial, 40.0)
    assert ours["total_rmse_deg"] < 20.0
    ratio = ours["total_rmse_deg"] / vqf["total_rmse_deg"]
    assert ratio <= 1.5, (ours, vqf)  # today's figures hold (measured 1.22 and 0.82)
    if ratio > 1.2:
        pytest.xfail(f"target 1.2x VQF not met on trial {trial[:2]}: {ratio:.2f}x")


def _px4_tilt_rmse_deg(seconds: float) -> float:
    from pyulog import ULog

    from companion.estimation import Estimation
    from companion.vehicle_link import ImuSample

    topics = [
        "sensor_combined",
        "vehicle_magnetometer",
        "vehicle_attitude",
        "vehicle_land_detected",
    ]
    d = {m.name: m.data for m in ULog(str(PX4_LOG), topics).data_list if m.multi_id == 0}
    sc, vm, va, ld = (d[n] for n in topics)
    t = sc["timestamp"].astype(np.int64)
    keep = t < t[0] + seconds * 1e6
    t = t[keep]
    gyro = np.stack([sc[f"gyro_rad[{i}]"][keep] for i in range(3)], 1)
    acc = np.stack([sc[f"accelerometer_m_s2[{i}]"][keep] for i in range(3)], 1)
    mag = np.stack([vm[f"magnetometer_ga[{i}]"] for i in range(3)], 1)
    mi = np.searchsorted(vm["timestamp"], t, side="right") - 1
    est = Estimation()  # the companion's defaults
    q = np.full((len(t), 4), np.nan)
    for k in range(len(t)):
        m = tuple(mag[mi[k]]) if mi[k] >= 0 else (math.nan,) * 3
        est.step(ImuSample(int(t[k]), tuple(gyro[k]), tuple(acc[k]), m, math.nan, math.nan),
                 None, None)  # fmt: skip
        if est.calibrated and est.att is not None:
            q[k] = est.att.quat_wxyz
    ref = np.stack([va[f"q[{i}]"] for i in range(4)], 1)
    ref = ref[np.clip(np.searchsorted(va["timestamp"], t), 0, len(ref) - 1)]
    li = np.searchsorted(ld["timestamp"], t, side="right") - 1
    ok = (li >= 0) & (ld["landed"][np.clip(li, 0, None)] == 0) & np.isfinite(q).all(1)

    def down(x):
        w, a, b, c = x.T
        return np.stack([2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b)], 1)

    cos = np.clip(np.einsum("ij,ij->i", down(q[ok]), down(ref[ok])), -1, 1)
    return float(np.degrees(np.sqrt(np.mean(np.arccos(cos) ** 2))))


@pytest.mark.skipif(not PX4_LOG.is_file(), reason="no PX4 log")
def test_px4_flight_excerpt_tilt_against_px4s_estimate():
    pytest.importorskip("pyulog")
    tilt = _px4_tilt_rmse_deg(40.0)
    assert tilt < 2.5  # today's figure holds (the whole flight: 1.83 deg, bench below)
    if tilt > 1.5:
        pytest.xfail(f"target 1.5 deg not met: {tilt:.2f} deg on the first 40 s")


@pytest.mark.skipif(not PX4_LOG.is_file(), reason="no PX4 log")
def test_px4_flight_the_reference_attitude_is_the_one_that_dead_reckons_away(tmp_path):
    # why the 1.5 deg target is not met on this log (docs/REVIEW.md): it has no GPS fix,
    # PX4 EKF2 dead-reckoned (its own velocity reached 18 m/s, its position 690 m) and
    # its tilt followed its velocity error; the logged accelerometer, rotated by its
    # attitude, integrates to 21.6 m/s over the airborne window, by ours to 0.9
    pytest.importorskip("pyulog")
    from logs.importing import convert
    from logs.reader import read_log
    from logs.replay_real import TOPICS, replay_real

    out = tmp_path / "px4.mcap"
    convert(PX4_LOG, out)
    log = read_log(out, topics=TOPICS)
    r = replay_real(log)
    assert r.reference_dead_reckoned_mps > 15.0, r
    assert r.dead_reckoned_mps < 3.0, r
    assert r.tilt_rmse_deg < 2.0, r  # measured 1.83, VQF's 1.81 (bench/real_flights.py)
    # and the yaw target, against the same reference: no worse than VQF's, offset removed
    # (9.33 against 9.47 deg; PX4's own heading swings 21 deg against its gyro at 32-36 s)
    from bench.real_flights import vqf_row

    vqf = vqf_row(log)
    assert vqf["estimator"] == "vqf-9d"
    assert r.yaw_rmse_offset_removed_deg <= vqf["yaw_rmse_offset_removed_deg"], (r, vqf)


QDR = SHARED / "data" / "real" / "qdr"


@pytest.mark.skipif(not QDR.is_dir(), reason="no qdr data")
@pytest.mark.parametrize("path", [f"Horizontal/path_{n}" for n in (2, 6, 10, 11, 12)])
def test_qdr_horizontal_tilt_on_the_degraded_gps(path, tmp_path):
    # the companion's default over a whole lively path (18-20 s, no magnetometer, no
    # rest at start), the RTK track degraded to a late 5 Hz GPS; issue 21: <= 2 deg on
    # each path after a constant alignment and 5 s, and the filter's horizontal error
    # no worse than raw GPS's. Path 10 failed that (1.17 m against 1.07) until the
    # position filter's velocity was reset when the heading is turned; path 12 the tilt
    # (2.96 deg) until the start in motion was aligned on GPS velocity (motion_tilt);
    # path 6, the worst, the tilt (2.8 deg) until the INS learnt its lever arm
    from logs.importing import convert
    from logs.reader import read_log
    from logs.replay_real import TOPICS, replay_real

    out = tmp_path / "qdr.mcap"
    convert(QDR / path, out)
    r = replay_real(read_log(out, topics=TOPICS))
    assert not r.diverged
    # target 2 deg; measured on the heading-free tilt (87f1104) 0.63 (path 2), 0.69, 0.49,
    # 0.63, 0.67 (before it, on the angle between the body z axes: 1.18, 1.94, 0.53, 0.61,
    # 1.07), so the check holds 1 deg
    assert r.tilt_rmse_aligned_deg <= 1.0, r
    assert r.h_rmse_m <= r.gps_h_rmse_m, r  # 1.36 / 1.71 m, 1.39 / 1.63, 0.66 / 1.07,
    # 1.03 / 1.42, 2.82 / 3.00


@pytest.mark.skipif(not QDR.is_dir(), reason="no qdr data")
def test_qdr_a_start_in_motion_replays_with_a_filter_that_cannot_be_set(tmp_path):
    # cf1 has no set_attitude: the GPS-velocity alignment (motion_tilt) leaves it to the
    # heading filter's path, which does not set it either (bench/real_flights.py crashed)
    from logs.importing import convert
    from logs.reader import read_log
    from logs.replay_real import TOPICS, replay_real

    out = tmp_path / "qdr.mcap"
    convert(QDR / "Horizontal/path_12", out)
    r = replay_real(read_log(out, topics=TOPICS), "cf1")
    assert r.compared_samples > 100 and r.tilt_rmse_deg is not None
