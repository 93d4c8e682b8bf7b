"""companion.attitude.motion_tilt: the attitude, heading included, of a vehicle already
manoeuvring, from gyro, accelerometer and GPS velocity (Wahba's problem)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from companion.attitude.motion_tilt import G_MPS2, MotionTilt
from companion.estimation import MOTION_YAW_SENSITIVITY_MAX

IMU_HZ, GPS_HZ = 200, 5


def _fly(accel_ned, seconds=3.0, seed=1):
    """Feed a MotionTilt a flight whose true attitude turns and rocks (heading 200 deg at
    the start, 20 deg/s of turn, +-25 deg of roll and pitch) and whose acceleration is
    accel_ned(t); GPS velocity with 0.1 m/s of noise. (tilt error, heading error) in deg
    at the end, and the solution's sensitivity."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / IMU_HZ
    n = round(seconds * IMU_HZ)
    t = np.arange(n + 1) * dt

    def truth(s):
        return Rotation.from_euler("ZYX", [math.radians(200 + 20 * s),
                                           math.radians(25 * math.sin(1.3 * s)),
                                           math.radians(25 * math.sin(0.9 * s + 1))])  # fmt: skip

    mt = MotionTilt()
    vel = np.zeros(3)
    for k in range(1, n + 1):
        r0, r1 = truth(t[k - 1]), truth(t[k])
        gyro = (r0.inv() * r1).as_rotvec() / dt
        a = np.asarray(accel_ned(t[k]), float)
        vel = vel + a * dt
        f = r1.inv().apply(a - np.array([0.0, 0.0, G_MPS2]))
        mt.add_imu(round(t[k] * 1e6), tuple(gyro), tuple(f), dt)
        if k % (IMU_HZ // GPS_HZ) == 0:
            mt.add_gps(round(t[k] * 1e6), vel + rng.normal(0.0, 0.1, 3))
    est, _, sensitivity = mt.wahba()
    true = truth(t[-1])
    down = np.array([0.0, 0.0, 1.0])
    tilt = math.degrees(math.acos(np.clip(est.inv().apply(down) @ true.inv().apply(down), -1, 1)))
    yaw = math.degrees(est.as_euler("ZYX")[0] - true.as_euler("ZYX")[0])
    return tilt, (yaw + 180.0) % 360.0 - 180.0, sensitivity


def test_a_manoeuvring_start_gives_tilt_and_heading_within_a_few_degrees():
    def weaving(s):
        return (4.0 * math.sin(1.7 * s), 3.0 * math.cos(1.1 * s), 0.5 * math.sin(2.3 * s))

    tilt_deg, yaw_deg, sensitivity = _fly(weaving)
    assert sensitivity < MOTION_YAW_SENSITIVITY_MAX
    assert tilt_deg < 1.0 and abs(yaw_deg) < 3.0, (tilt_deg, yaw_deg)


def test_without_horizontal_acceleration_the_heading_is_not_taken():
    # constant velocity: every vector is gravity's, the heading is unobserved
    _, _, sensitivity = _fly(lambda s: (0.0, 0.0, 0.0))
    assert sensitivity > MOTION_YAW_SENSITIVITY_MAX


def test_nothing_before_three_fixes():
    mt = MotionTilt()
    for k in range(100):
        mt.add_imu(k * 5000, (0.0, 0.0, 0.0), (0.0, 0.0, -G_MPS2), 0.005)
    mt.add_gps(200_000, (0.0, 0.0, 0.0))
    mt.add_gps(400_000, (0.0, 0.0, 0.0))
    assert mt.wahba() is None
