"""The GPS-velocity heading (companion.attitude.yaw_gsf) and the EKF's set_heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.attitude import ESTIMATORS, SETTINGS
from companion.attitude.rotations import down_in_body, euler_from_quat, quat_from_euler
from companion.attitude.yaw_gsf import YawGsf


def _fly(true_yaw_rad: float, seconds: float, *, seed: int = 0, accel_amp_mps2: float = 3.0):
    """A vehicle at a fixed heading weaving in the horizontal plane: the level-frame
    velocity increments per 20 ms (with 0.5 m/s^2 of noise, a tilt error's worth) and
    5 Hz GPS velocities (0.1 m/s noise) of the true motion."""
    rng = np.random.default_rng(seed)
    gsf = YawGsf()
    dt = 0.02
    vel = np.zeros(2)
    c, s = math.cos(true_yaw_rad), math.sin(true_yaw_rad)
    for k in range(round(seconds / dt)):
        t = k * dt
        a_level = accel_amp_mps2 * np.array([math.sin(1.3 * t), math.cos(0.7 * t)])
        a_ned = np.array([c * a_level[0] - s * a_level[1], s * a_level[0] + c * a_level[1]])
        vel += a_ned * dt
        gsf.predict(a_level * dt + rng.normal(0, 0.5 * dt, 2), 0.0, dt)
        if k % 10 == 0:
            gsf.update(vel + rng.normal(0, 0.1, 2), 0.1)
    return gsf


@pytest.mark.parametrize("true_deg", [-150.0, -20.0, 75.0, 170.0])
def test_the_heading_is_found_from_gps_velocity_from_any_start(true_deg):
    gsf = _fly(math.radians(true_deg), 20.0)
    err = math.degrees(math.remainder(gsf.yaw_rad - math.radians(true_deg), 2 * math.pi))
    assert abs(err) < 5.0
    assert math.sqrt(gsf.yaw_var_rad2) < math.radians(5.0)


def test_without_manoeuvres_the_heading_stays_unknown():
    gsf = _fly(math.radians(40.0), 20.0, accel_amp_mps2=0.0)
    assert math.sqrt(gsf.yaw_var_rad2) > math.radians(30.0)  # nothing tells it apart


def test_before_any_gps_there_is_no_heading():
    gsf = YawGsf()
    gsf.predict((0.1, 0.0), 0.0, 0.02)
    assert gsf.yaw_rad is None and gsf.yaw_var_rad2 == math.inf
    with pytest.raises(ValueError):
        YawGsf(1)


def test_ekf_set_heading_turns_about_the_vertical_only():
    q0 = quat_from_euler(math.radians(10.0), math.radians(-5.0), math.radians(30.0))
    ekf = ESTIMATORS["ekf"](params=SETTINGS.params("ekf", initial_quat_wxyz=q0))
    ekf.update((0.0, 0.0, 0.0), (0.0, 0.0, -9.81), None, dt_s=0.01)
    before = euler_from_quat(ekf._q)
    ekf.set_heading(math.radians(-100.0), math.radians(3.0) ** 2)
    roll, pitch, yaw = euler_from_quat(ekf._q)
    assert math.degrees(yaw) == pytest.approx(-100.0, abs=1e-6)
    assert (roll, pitch) == pytest.approx(before[:2], abs=1e-9)  # the tilt is kept
    d = np.array(down_in_body(ekf._q))  # the vertical, in the body
    assert float(d @ ekf._p[:3, :3] @ d) == pytest.approx(math.radians(3.0) ** 2, rel=0.1)


def test_the_aligned_tilt_takes_off_a_constant_mounting_only():
    from scipy.spatial.transform import Rotation

    from logs.replay_real import _aligned_tilt_deg

    rng = np.random.default_rng(3)
    ref = Rotation.from_euler("ZYX", rng.uniform([-3, -0.5, -0.5], [3, 0.5, 0.5], (200, 3)))
    mount = Rotation.from_euler("ZYX", [1.0, -1.4, 2.0], degrees=True)
    ours = ref * mount.inv()  # a sensor mounted 2 deg off: ours * mount = ref
    wxyz = lambda r: r.as_quat()[:, [3, 0, 1, 2]]  # noqa: E731
    assert np.max(_aligned_tilt_deg(wxyz(ours), wxyz(ref))) < 1e-6
    wobble = Rotation.from_rotvec(rng.normal(0, math.radians(1.0), (200, 3)))
    tilt = _aligned_tilt_deg(wxyz(ours * wobble), wxyz(ref))
    assert 0.5 < float(np.sqrt(np.mean(tilt**2))) < 2.0  # a varying error stays


def test_the_replay_tilt_does_not_move_with_heading():
    # the tilt of a replay is the angle between the verticals in the body frames: a
    # heading error at 30 deg of bank is no tilt error (the angle between the body z
    # axes in NED would read it as 2 sin(30) sin(10 / 2) = 5 deg), a tilt error is one
    from scipy.spatial.transform import Rotation

    from logs.replay_real import _aligned_tilt_deg, _vertical_in_body

    wxyz = lambda r: r.as_quat()[:, [3, 0, 1, 2]]  # noqa: E731
    ref = Rotation.from_euler("ZYX", [[40.0, 5.0, 30.0]], degrees=True)
    turned = Rotation.from_euler("z", 10.0, degrees=True) * ref
    tipped = Rotation.from_euler("x", 2.0, degrees=True) * ref  # about north: 2 deg of tilt
    cos = lambda a, b: float(_vertical_in_body(wxyz(a))[0] @ _vertical_in_body(wxyz(b))[0])  # noqa: E731
    assert math.degrees(math.acos(min(1.0, cos(turned, ref)))) < 1e-6
    assert math.degrees(math.acos(cos(tipped, ref))) == pytest.approx(2.0, abs=1e-6)
    # and the alignment takes a constant heading offset off before it fits the mounting
    rng = np.random.default_rng(5)
    many = Rotation.from_euler("ZYX", rng.uniform([-3, -0.6, -0.6], [3, 0.6, 0.6], (200, 3)))
    mount = Rotation.from_euler("ZYX", [0.5, 1.5, -1.0], degrees=True)
    ours = Rotation.from_euler("z", 120.0, degrees=True) * many * mount.inv()
    assert np.max(_aligned_tilt_deg(wxyz(ours), wxyz(many), 120.0)) < 1e-5  # arccos near 1
