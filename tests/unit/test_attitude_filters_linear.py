"""The filters against the report's difference equations and scipy's own solutions."""

import math

import numpy as np
import pytest
from attitude_streams import make_stream, run, tilt_error_deg
from scipy.signal import cont2discrete, lfilter

from companion.attitude import make_estimator
from companion.attitude.static_kf import StaticKfParams, axis_model


def pitch_only_inputs(n=3000, dt=0.004, seed=0):
    """A pitch-only signal: accelerometer tilt theta_a and pitch gyro w, zero for the
    first 100 samples (so that lfilter's zero initial state is the filter's too)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    theta_a = 0.3 * np.sin(1.3 * t) + 0.02 * rng.standard_normal(n)
    w = 0.39 * np.cos(1.3 * t) + 0.03 + 0.01 * rng.standard_normal(n)
    theta_a[:100] = 0.0
    w[:100] = 0.0
    accel = np.stack([9.81 * np.sin(theta_a), 0 * t, -9.81 * np.cos(theta_a)], axis=1)
    gyro = np.stack([0 * t, w, 0 * t], axis=1)
    return theta_a, w, accel, gyro


def test_first_order_filter_is_the_tustin_difference_equation_4_7():
    dt, tau = 0.004, 0.468
    theta_a, w, accel, gyro = pitch_only_inputs(dt=dt)
    # (4.7) corrected (docs/SEED_NOTES.md): (Ts + 2 tau) th[k] = Ts (a[k] + a[k-1])
    #   + tau Ts (w[k] + w[k-1]) - (Ts - 2 tau) th[k-1]
    den = [dt + 2 * tau, dt - 2 * tau]
    expected = lfilter([dt, dt], den, theta_a) + lfilter([tau * dt, tau * dt], den, w)
    est = make_estimator("cf1", tau_s=tau)
    got = [est.update(g, a, None, dt_s=dt).pitch_rad for g, a in zip(gyro, accel, strict=True)]
    assert np.allclose(got, expected, atol=1e-12, rtol=0)


def test_second_order_filter_is_the_tustin_difference_equation_4_16():
    dt, kp, ki = 0.004, 3.5902, 2.0522
    theta_a, w, accel, gyro = pitch_only_inputs(dt=dt)
    eta = ki * dt**2 + 2 * kp * dt  # (4.14)-(4.16)
    gamma = ki * dt**2 - 2 * kp * dt
    xi = 2 * ki * dt**2
    den = [eta + 4, xi - 8, gamma + 4]
    expected = lfilter([eta, xi, gamma], den, theta_a) + lfilter([2 * dt, 0, -2 * dt], den, w)
    est = make_estimator("cf2", kp=kp, ki=ki)
    got = [est.update(g, a, None, dt_s=dt).pitch_rad for g, a in zip(gyro, accel, strict=True)]
    assert np.allclose(got, expected, atol=1e-12, rtol=0)


def test_second_order_gains_from_natural_frequency_and_damping_4_9():
    from companion.attitude.cf2 import Cf2Params

    kp, ki = Cf2Params.gains_from_natural_frequency(2.0, 0.8)
    p = Cf2Params(kp=kp, ki=ki)
    assert p.natural_frequency_rad_s == pytest.approx(2.0)
    assert p.damping == pytest.approx(0.8)


@pytest.mark.parametrize("tau_m", [0.0, 0.07])
def test_static_kf_discretisation_matches_cont2discrete(tau_m):
    params = StaticKfParams(motor_time_constant_s=tau_m)
    m = axis_model(params, 1, 0.004)
    inertia, beta = params.inertia_kgm2[1], params.damping_nms[1]
    if tau_m:
        a = [[0, 1, 0, 0], [0, -beta / inertia, 1 / inertia, 0], [0, 0, -1 / tau_m, 0], [0] * 4]
        b = [[0], [0], [1 / tau_m], [0]]
    else:
        a = [[0, 1, 0], [0, -beta / inertia, 0], [0, 0, 0]]
        b = [[0], [1 / inertia], [0]]
    n = len(a)
    phi, bd, *_ = cont2discrete((np.array(a), np.array(b), np.eye(n), np.zeros((n, 1))), 0.004)
    assert np.allclose(m.phi, phi, atol=1e-14)
    assert np.allclose(m.b, bd[:, 0], atol=1e-14)


def test_static_kf_gain_is_the_limit_of_the_report_loop_e_2_1():
    params = StaticKfParams()
    m = axis_model(params, 0, 0.004)
    n = m.phi.shape[0]
    # Q as the model builds it: recover it from the Riccati solution's definition
    from companion.attitude import static_kf

    qd = _discrete_q(params, 0, 0.004, static_kf)
    r = np.diag([params.angle_var[0], params.rate_var[0]])
    p = 100 * np.eye(n)  # E.2.1 line 24
    for _ in range(20000):
        p_star = m.phi @ p @ m.phi.T + qd  # (5.9)
        k = p_star @ m.c.T @ np.linalg.inv(m.c @ p_star @ m.c.T + r)  # (5.10)
        p = (np.eye(n) - k @ m.c) @ p_star  # (5.11)
    assert np.allclose(k, m.k, atol=1e-9, rtol=1e-6)
    assert np.allclose(p, m.p, atol=1e-12, rtol=1e-6)


def _discrete_q(params, axis, dt, module):
    """Q of the Van Loan step, computed independently by numerical quadrature of
    int_0^dt expm(A s) Qc expm(A s)^T ds."""
    from scipy.integrate import quad_vec
    from scipy.linalg import expm

    m = module.axis_model(params, axis, dt)
    n = m.phi.shape[0]
    a = np.asarray(module.axis_model.__globals__["np"].zeros((n, n)))
    inertia, beta, tau_m = (
        params.inertia_kgm2[axis],
        params.damping_nms[axis],
        params.motor_time_constant_s,
    )
    a[0, 1] = 1.0
    a[1, 1] = -beta / inertia
    if tau_m:
        a[1, 2] = 1 / inertia
        a[2, 2] = -1 / tau_m
    qc = np.zeros((n, n))
    qc[0, 0], qc[1, 1], qc[n - 1, n - 1] = params.angle_psd, params.accel_psd, params.bias_psd
    val, _ = quad_vec(lambda s: expm(a * s) @ qc @ expm(a * s).T, 0, dt)
    return val


def test_static_kf_uses_the_commanded_torque():
    """Driven by a torque the filter knows about, the estimate lags less than without."""
    dt, inertia = 0.004, 0.1221
    t = np.arange(5000) * dt
    torque = 0.5 * np.sign(np.sin(2.0 * t))  # N m, square wave on pitch
    rate = np.cumsum(torque / inertia) * dt  # ignoring damping in the truth is fine here
    rate -= rate.mean()
    pitch = np.cumsum(rate) * dt
    pitch -= pitch.mean()
    rng = np.random.default_rng(8)
    accel = np.stack([9.81 * np.sin(pitch), 0 * t, -9.81 * np.cos(pitch)], axis=1)
    accel += 0.15 * rng.standard_normal(accel.shape)
    gyro = np.stack([0 * t, rate, 0 * t], axis=1) + 0.05 * rng.standard_normal(accel.shape)
    errs = {}
    for with_u in (True, False):
        est = make_estimator(
            "static_kf", rate_var=(2.5e-3,) * 3, accel_psd=0.01, motor_time_constant_s=0.0
        )
        out = []
        for k in range(len(t)):
            u = (0.0, torque[k], 0.0) if with_u else None
            out.append(est.update(gyro[k], accel[k], None, dt_s=dt, motor_input=u).rates_rad_s[1])
        errs[with_u] = np.sqrt(np.mean((np.array(out[500:]) - rate[500:]) ** 2))
    assert errs[True] < 0.8 * errs[False]


def test_kinematic_kf_truncated_series_is_worse_than_the_exact_exponential():
    def spin(t):
        return (6.0, -4.0, 8.0)  # fast tumbling, 11 rad/s

    stream = make_stream(
        seed=9, duration_s=6, rate_hz=33.3, omega=spin, gyro_sigma=0.0, accel_sigma=0.0
    )
    rms = {}
    for terms in (0, 2, 3):
        est = make_estimator(
            "kinematic_kf", tilt_noise_var_per_s=0.0, expm_terms=terms, accel_var=(1.0,) * 3
        )
        outs = run(est, stream, with_mag=False)
        rms[terms] = np.sqrt(
            np.mean(
                [
                    tilt_error_deg(o.quat_wxyz, q) ** 2
                    for o, q in zip(outs, stream.quat, strict=True)
                ]
            )
        )
    assert rms[0] < 0.1
    assert rms[2] > rms[3] > 3 * rms[0]
    assert not math.isnan(rms[3])
