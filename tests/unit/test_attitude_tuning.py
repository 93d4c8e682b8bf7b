"""The tuners recover known parameters from synthetic data."""

import math

import numpy as np
import pytest

from companion.attitude import make_estimator
from companion.attitude.tuning import (
    cf1_response,
    cf2_response,
    fit_cf2_least_squares,
    kalman_objective,
    lag_samples,
    tune_cf1,
    tune_cf2,
    tune_kalman,
)


def angle_signals(seed=20, n=6000, dt=0.004):
    """A reference angle, the accelerometer's noisy view of it and a biased gyro."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    ref = 0.3 * np.sin(0.9 * t) + 0.15 * np.sin(2.3 * t + 1.0)
    rate = np.gradient(ref, dt) + 0.02 + 0.01 * rng.standard_normal(n)
    theta_a = ref + 0.05 * rng.standard_normal(n)
    return theta_a, rate, ref, dt


def test_lag_found_by_cross_correlation_4_21():
    rng = np.random.default_rng(21)
    x = np.convolve(rng.standard_normal(3000), np.ones(20) / 20, mode="same")
    assert lag_samples(np.roll(x, 7), x) == 7
    assert lag_samples(np.roll(x, -4), x) == -4


def test_tune_cf1_recovers_the_tau_that_made_the_reference():
    theta_a, rate, _, dt = angle_signals()
    reference = cf1_response(theta_a, rate, dt, 0.468)
    res = tune_cf1(theta_a, rate, reference, dt, taus_s=np.linspace(0.1, 1.0, 91))
    assert res.best["tau_s"] == pytest.approx(0.468, abs=0.006)
    assert res.rmse < 1e-3 and res.lag_s == 0.0


def test_tune_cf2_grid_recovers_kp_ki_and_respects_the_lag_limit():
    theta_a, rate, _, dt = angle_signals()
    reference = cf2_response(theta_a, rate, dt, 3.59, 2.05)
    kps = np.linspace(1.0, 6.0, 26)
    kis = np.linspace(0.5, 4.0, 36)
    res = tune_cf2(theta_a, rate, reference, dt, kp_values=kps, ki_values=kis)
    assert res.best["kp"] == pytest.approx(3.6, abs=0.2)
    assert res.best["ki"] == pytest.approx(2.1, abs=0.1)
    assert res.rmse_grid.shape == (26, 36)
    # an impossible lag constraint is reported, not silently ignored
    with pytest.raises(ValueError, match="max_lag_s"):
        tune_cf2(
            theta_a,
            np.roll(rate, 300),
            reference,
            dt,
            kp_values=[1.0],
            ki_values=[1.0],
            max_lag_s=0.0,
        )


def test_tune_cf1_against_truth_trades_noise_for_bias():
    theta_a, rate, ref, dt = angle_signals()
    res = tune_cf1(theta_a, rate, ref, dt)
    # with 0.05 rad accelerometer noise and a 0.02 rad/s gyro bias the optimum is a
    # compromise well inside the grid
    assert 0.1 < res.best["tau_s"] < 2.0
    assert res.rmse < 0.02


def test_least_squares_fit_recovers_kp_ki_4_19():
    theta_a, rate, _, dt = angle_signals(n=20000, dt=0.002)
    reference = cf2_response(theta_a, rate, dt, 3.59, 2.05)
    fit = fit_cf2_least_squares(theta_a, rate, reference, dt)
    assert fit.kp == pytest.approx(3.59, rel=0.02)
    assert fit.ki == pytest.approx(2.05, rel=0.02)


def test_golden_section_search_finds_the_minimum_in_log_space():
    res = tune_kalman(lambda q: (math.log10(q) + 3.2) ** 2, 1e-8, 1.0, iterations=30)
    assert res.value == pytest.approx(10**-3.2, rel=1e-3)
    with pytest.raises(ValueError):
        tune_kalman(lambda q: q, 1.0, 0.5)


def test_tune_kalman_recovers_the_process_noise_of_a_random_walk_world():
    """The body tilts by a random walk the gyro does not see (it reads only noise);
    the kinematic KF is then optimal when its random walk matches the world's."""
    q_true = 4e-3  # rad^2/s
    dt, n = 0.01, 4000
    rng = np.random.default_rng(22)
    angles = np.cumsum(math.sqrt(q_true * dt) * rng.standard_normal((n, 2)), axis=0) * 0.5
    roll, pitch = angles[:, 0], angles[:, 1]
    quat = np.stack(
        [
            np.cos(roll / 2) * np.cos(pitch / 2),
            np.sin(roll / 2) * np.cos(pitch / 2),
            np.cos(roll / 2) * np.sin(pitch / 2),
            -np.sin(roll / 2) * np.sin(pitch / 2),
        ],
        axis=1,
    )
    down = np.stack([-np.sin(pitch), np.cos(pitch) * np.sin(roll), np.cos(pitch) * np.cos(roll)], 1)
    accel_var = 1e-3
    accel = -9.81 * (down + math.sqrt(accel_var) * rng.standard_normal((n, 3)))
    gyro = 1e-4 * rng.standard_normal((n, 3))

    def make(q):
        return make_estimator(
            "kinematic_kf",
            tilt_noise_var_per_s=q,
            accel_var=(accel_var,) * 3,
            gyro_var_rad2_s2=(0.0,) * 3,
            accel_norm_sigma_mps2=100.0,
        )

    objective = kalman_objective(make, gyro, accel, quat, dt)
    res = tune_kalman(objective, 1e-6, 1.0, iterations=10)
    # each tilt component walks with variance q_true / 4 per second
    assert q_true / 4 / 3 < res.value < q_true / 4 * 3
    assert len(res.evaluated) <= 12
