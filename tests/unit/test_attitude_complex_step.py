"""Complex-step Jacobians (5.26) against analytic derivatives, to 1e-12."""

import cmath
import math

import numpy as np
import pytest

from companion.attitude.complex_step import atan2_cs, complex_step_jacobian
from companion.attitude.ekf import (
    attitude_error_after_step,
    attitude_error_from_bias,
    field_azimuth,
    gravity_direction,
    process_jacobian,
)
from companion.attitude.rotations import (
    down_in_body,
    expm_s,
    quat_exp,
    quat_from_euler,
    quat_to_rotmat,
)


def test_complex_step_jacobian_matches_analytic_derivatives():
    def f(x):
        return [cmath.sin(x[0]) * x[1] ** 2, cmath.exp(x[2]) / x[0], cmath.sqrt(x[0] * x[1])]

    x = np.array([0.7, 1.3, -0.4])
    x0, x1, x2 = x
    analytic = np.array(
        [
            [math.cos(x0) * x1**2, 2 * math.sin(x0) * x1, 0.0],
            [-math.exp(x2) / x0**2, 0.0, math.exp(x2) / x0],
            [0.5 * x1 / math.sqrt(x0 * x1), 0.5 * x0 / math.sqrt(x0 * x1), 0.0],
        ]
    )
    assert np.allclose(complex_step_jacobian(f, x), analytic, atol=1e-12, rtol=0)


def test_complex_step_beats_a_central_difference():
    def f(x):
        return [cmath.exp(x[0]) * cmath.sin(3 * x[0])]

    x0 = 0.8
    exact = math.exp(x0) * (math.sin(3 * x0) + 3 * math.cos(3 * x0))
    cs = complex_step_jacobian(f, [x0])[0, 0]
    h = 1e-6
    fd = (f([x0 + h])[0].real - f([x0 - h])[0].real) / (2 * h)
    assert abs(cs - exact) < 1e-13
    assert abs(fd - exact) > abs(cs - exact)


def test_complex_step_columns_not_asked_for_are_zero():
    def f(x):
        return [x[0] * x[1], x[1] ** 2]

    j = complex_step_jacobian(f, [2.0, 3.0], columns=(1,))
    assert np.array_equal(j, np.array([[0.0, 2.0], [0.0, 6.0]]))


def test_complex_step_rejects_a_bad_step():
    with pytest.raises(ValueError, match="step"):
        complex_step_jacobian(lambda x: x, [1.0], step=0.0)


@pytest.mark.parametrize("angle", np.linspace(-math.pi + 0.01, math.pi, 17))
def test_atan2_cs_value_and_derivative_in_every_quadrant(angle):
    r = 1.7
    y0, x0 = r * math.sin(angle), r * math.cos(angle)
    jac = complex_step_jacobian(lambda v: [atan2_cs(v[0], v[1])], [y0, x0])
    assert atan2_cs(y0, x0).real == pytest.approx(math.atan2(y0, x0), abs=1e-15)
    assert np.allclose(jac, [[x0 / r**2, -y0 / r**2]], atol=1e-12, rtol=0)


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def test_ekf_process_jacobian_matches_analytic_rotation_and_right_jacobian():
    w, dt = np.array([1.2, -0.7, 2.5]), 0.004
    u = w * dt
    a = process_jacobian(quat_exp(*u), tuple(u), dt)
    assert np.allclose(a[:3, :3], expm_s(*w, dt), atol=1e-12, rtol=0)  # Exp(u)^T
    ang = np.linalg.norm(u)
    s = _skew(u)
    right_jacobian = (
        np.eye(3) - (1 - math.cos(ang)) / ang**2 * s + (ang - math.sin(ang)) / ang**3 * s @ s
    )
    assert np.allclose(a[:3, 3:], -right_jacobian * dt, atol=1e-12, rtol=0)
    assert np.array_equal(a[3:, 3:], np.eye(3)) and not a[3:, :3].any()


@pytest.mark.parametrize("rate_rad_s", [(1.2, -0.7, 2.5), (1e-7, 2e-7, -1e-7), (30.0, 5.0, -12.0)])
def test_ekf_process_jacobian_in_closed_form_equals_the_reports_complex_step(rate_rad_s):
    # the report's way (5.20, 5.26): complex step of the attitude error after one step
    dt = 0.004
    u = tuple(np.array(rate_rad_s) * dt)
    rot_u = quat_exp(*u)
    zero = (0.0, 0.0, 0.0)
    a = process_jacobian(rot_u, u, dt)
    by_step = complex_step_jacobian(lambda e: attitude_error_after_step(e, rot_u), zero)
    from_bias = complex_step_jacobian(lambda e: attitude_error_from_bias(e, rot_u, u, dt), zero)
    assert np.allclose(a[:3, :3], by_step, atol=1e-12, rtol=0)
    assert np.allclose(a[:3, 3:], from_bias, atol=1e-12, rtol=0)


def test_ekf_accelerometer_jacobian_is_minus_skew_of_the_down_axis():
    q = quat_from_euler(0.4, -0.3, 2.0)
    h = complex_step_jacobian(lambda e: gravity_direction(e, q), (0.0,) * 6, columns=(0, 1, 2))
    d = np.array(down_in_body(q))
    # h = -Exp(dtheta)^T d = -d - [d]x dtheta to first order
    assert np.allclose(h[:, :3], -_skew(d), atol=1e-12, rtol=0)
    assert not h[:, 3:].any()


def test_ekf_heading_jacobian_is_the_derivative_of_the_field_azimuth():
    roll, pitch, yaw = 0.4, -0.3, 3.1  # near the +-180 degree wrap
    q = quat_from_euler(roll, pitch, yaw)
    m = np.array([0.15, -0.05, 0.43])  # gauss, in the body
    h = complex_step_jacobian(lambda e: field_azimuth(e, q, m), (0.0, 0.0, 0.0))
    # n = Rot Exp(dtheta) m = Rot (m + dtheta x m) to first order, so dn/d(dtheta) =
    # -Rot [m]x; azimuth = atan2(n_E, n_N), d azimuth = (n_N dn_E - n_E dn_N) / |n_h|^2
    rot = quat_to_rotmat(q)
    n = rot @ m
    dn = -rot @ _skew(m)
    expected = (n[0] * dn[1] - n[1] * dn[0]) / (n[0] ** 2 + n[1] ** 2)
    assert np.allclose(h[0], expected, atol=1e-12, rtol=0)
    assert field_azimuth((0.0, 0.0, 0.0), q, m)[0].real == pytest.approx(math.atan2(n[1], n[0]))
    # a turn s about the vertical (the body's down axis) moves the azimuth by exactly s
    assert float(h[0] @ np.array(down_in_body(q))) == pytest.approx(1.0, abs=1e-12)
