"""The attitude error metrics (companion/attitude/metrics.py): what bench/estimators.py's
figures rest on."""

import math

import numpy as np

from companion.attitude.metrics import Q_ENU_NED, errors, qconj, qmul
from companion.attitude.rotations import quat_exp, quat_from_euler


def _random_quats(n, seed):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_a_constant_heading_offset_is_removed_and_tilt_errors_are_measured():
    truth = np.array([quat_from_euler(0.3 * math.sin(k / 50), 0.2, k / 100) for k in range(2000)])
    offset = np.array(quat_exp(0.0, 0.0, 1.2))  # the estimator's north is elsewhere: no error
    est = qmul(offset, truth)
    e = errors(est, truth, np.ones(len(truth), bool), 0.01)
    assert e["tilt_rmse_deg"] < 1e-6 and e["heading_rmse_deg"] < 1e-6
    assert e["yaw_rmse_deg"] < 1e-6 and e["lag_s"] == 0.0
    tilted = qmul(np.array(quat_exp(math.radians(2.0), 0.0, 0.0)), est)  # 2 deg about north
    e = errors(tilted, truth, np.ones(len(truth), bool), 0.01)
    assert abs(e["tilt_rmse_deg"] - 2.0) < 1e-6
    assert e["heading_rmse_deg"] < 0.1


def test_enu_ned_half_turn_swaps_axes_and_flips_down():
    q = np.tile(Q_ENU_NED, (1, 1))
    v = np.array([0.0, 1.0, 2.0, 3.0])  # pure quaternion (x, y, z) = (1, 2, 3) in NED
    out = qmul(qmul(q, v[None]), qconj(q))[0]
    assert np.allclose(out[1:], [2.0, 1.0, -3.0])  # ENU: east, north, up


def test_estimates_only_count_where_the_reference_is_valid():
    truth = _random_quats(500, 1)
    est = truth.copy()
    truth[:100] = np.nan  # optical markers not seen
    est[:100] = quat_from_euler(1.0, 1.0, 1.0)  # garbage there does not count
    e = errors(est, truth, np.ones(500, bool), 0.01)
    assert e["tilt_rmse_deg"] < 1e-6
