"""Rotation helpers in plain floats (fast enough for one call per IMU sample).

Quaternions [w, x, y, z] rotate body (FRD) into NED; Euler angles are roll, pitch, yaw
with R_body->NED = Rz(yaw) Ry(pitch) Rx(roll), the transpose of Rot in (3.13).
"""

from __future__ import annotations

import math

import numpy as np

Quat = tuple[float, float, float, float]
PI = math.pi
TWO_PI = 2.0 * math.pi
# |cos(pitch)| floor in the Euler-rate mapping (3.19), singular at pitch = +-90 degrees
# (3.2.2). The report limits tilt to +-30 degrees; this only keeps the numbers finite.
MIN_COS_PITCH = 1e-3


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    a = math.fmod(angle_rad + PI, TWO_PI)
    if a <= 0.0:
        a += TWO_PI
    return a - PI


def quat_multiply(p: Quat, q: Quat) -> Quat:
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def quat_normalize(q: Quat) -> Quat:
    """Unit quaternion with w >= 0 (the same rotation)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0.0:
        n = -n
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_exp(rx: float, ry: float, rz: float) -> Quat:
    """Quaternion of the rotation vector (rx, ry, rz) (axis times angle, rad)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-8:
        s = 0.5 - angle * angle / 48.0
        return (1.0 - angle * angle / 8.0, s * rx, s * ry, s * rz)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * rx, s * ry, s * rz)


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """q = q_z(yaw) q_y(pitch) q_x(roll) (3.12, 3.13)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return quat_normalize(
        (
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        )
    )


def euler_from_quat(q: Quat) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians of a body -> NED quaternion."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_to_rotmat(q: Quat) -> np.ndarray:
    """R_body->NED of a unit quaternion (the transpose of Rot, 3.13)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def down_in_body(q: Quat) -> tuple[float, float, float]:
    """The NED down axis seen in the body: Rot e3, the third column of (3.13),
    (-sin(pitch), cos(pitch) sin(roll), cos(pitch) cos(roll))."""
    w, x, y, z = q
    return (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


def skew_s(wx: float, wy: float, wz: float) -> np.ndarray:
    """S(w) of (5.13): d(Rot)/dt = S(w) Rot for Rot = R_NED->body; S(w) = -[w]x."""
    return np.array([[0.0, wz, -wy], [-wz, 0.0, wx], [wy, -wx, 0.0]])


def expm_s(wx: float, wy: float, wz: float, dt_s: float) -> np.ndarray:
    """Phi = expm(S(w) Ts) of (5.15), in closed form (Rodrigues):
    expm(-[phi]x) = I - sin(a)/a [phi]x + (1 - cos a)/a^2 [phi]x^2, phi = w Ts, a = |phi|.
    This is the exact matrix exponential (tests compare it with scipy.linalg.expm)."""
    px, py, pz = wx * dt_s, wy * dt_s, wz * dt_s
    a2 = px * px + py * py + pz * pz
    if a2 < 1e-10:  # series of sin(a)/a and (1 - cos a)/a^2, error below 1e-22
        s = 1.0 - a2 / 6.0 + a2 * a2 / 120.0
        c = 0.5 - a2 / 24.0 + a2 * a2 / 720.0
    else:
        a = math.sqrt(a2)
        s = math.sin(a) / a
        c = (1.0 - math.cos(a)) / a2
    # [phi]x^2 = phi phi^T - a^2 I
    xx, yy, zz = px * px, py * py, pz * pz
    xy, xz, yz = px * py, px * pz, py * pz
    return np.array(
        [
            [1.0 + c * (xx - a2), s * pz + c * xy, -s * py + c * xz],
            [-s * pz + c * xy, 1.0 + c * (yy - a2), s * px + c * yz],
            [s * py + c * xz, -s * px + c * yz, 1.0 + c * (zz - a2)],
        ]
    )


def expm_s_series(wx: float, wy: float, wz: float, dt_s: float, terms: int) -> np.ndarray:
    """The report's truncated series (6.2): sum_{k < terms} (S(w) Ts)^k / k!.
    terms=3 is what 6.2.1 says suffices, terms=6 is (6.2) as printed."""
    if terms < 1:
        raise ValueError(f"terms must be >= 1, got {terms!r}")
    a = skew_s(wx, wy, wz) * dt_s
    out = np.eye(3)
    power = np.eye(3)
    for k in range(1, terms):
        power = power @ a / k
        out = out + power
    return out


def tilt_from_accel(ax: float, ay: float, az: float) -> tuple[float, float]:
    """(roll, pitch) from the accelerometer, (3.17) with atan2 for the full range.

    The report's model (3.16) reads +g on z when level; our accelerometer gives specific
    force, -g on z when level (ARCHITECTURE.md), so its components change sign:
    roll = atan2(-a_y, -a_z), pitch = atan2(a_x, sqrt(a_y^2 + a_z^2)).
    """
    return math.atan2(-ay, -az), math.atan2(ax, math.sqrt(ay * ay + az * az))


def magnetic_heading(mx: float, my: float, mz: float, roll_rad: float, pitch_rad: float) -> float:
    """Tilt-compensated heading of the body x axis from magnetic north, rad.

    Replaces (3.20)-(3.21) (garbled, and with north on body y; docs/SEED_NOTES.md): level the
    measured field with the estimated roll and pitch, h = Ry(pitch) Rx(roll) m, then
    h = Rz(yaw)^T [B_h, 0, B_v], so yaw = atan2(-h_y, h_x). Only the field's horizontal
    direction matters: any unit, any inclination.
    """
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    hy = my * cr - mz * sr
    hx = mx * cp + (my * sr + mz * cr) * sp
    return math.atan2(-hy, hx)


def euler_rates(
    roll_rad: float, pitch_rad: float, wx: float, wy: float, wz: float
) -> tuple[float, float, float]:
    """Euler-angle rates from body rates (3.19)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp = math.cos(pitch_rad)
    if abs(cp) < MIN_COS_PITCH:
        cp = MIN_COS_PITCH if cp >= 0.0 else -MIN_COS_PITCH
    tp = math.sin(pitch_rad) / cp
    return (
        wx + sr * tp * wy + cr * tp * wz,  # (3.19) row 1
        cr * wy - sr * wz,  # row 2
        (sr * wy + cr * wz) / cp,  # row 3
    )


def body_rates(
    roll_rad: float, pitch_rad: float, droll: float, dpitch: float, dyaw: float
) -> tuple[float, float, float]:
    """Body rates from Euler-angle rates (3.18), the inverse of euler_rates."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    return (droll - sp * dyaw, cr * dpitch + sr * cp * dyaw, -sr * dpitch + cr * cp * dyaw)


def initial_euler(
    initial_quat: Quat | None,
    accel: tuple[float, float, float],
    accel_norm: float,
    mag: tuple[float, float, float] | None,
    declination_rad: float,
) -> tuple[float, float, float]:
    """Starting (roll, pitch, yaw): the configured quaternion if given, else tilt from the
    accelerometer (if usable, else level) and heading from the magnetometer (else 0)."""
    if initial_quat is not None:
        return euler_from_quat(initial_quat)
    roll, pitch = tilt_from_accel(*accel) if accel_norm > 0.0 else (0.0, 0.0)
    yaw = 0.0
    if mag is not None:
        yaw = wrap_pi(magnetic_heading(*mag, roll, pitch) + declination_rad)
    return roll, pitch, yaw
