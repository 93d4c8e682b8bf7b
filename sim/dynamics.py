"""6-DOF rigid body with four first-order motors, integrated by fixed-step RK4.

State (17 floats): position NED (m), velocity NED (m/s), attitude quaternion
[w, x, y, z] rotating FRD body vectors into NED, body rates p, q, r (rad/s), rotor
speeds w1..w4 (rad/s). Geometry and spin directions: docs/ARCHITECTURE.md.

The right-hand side is written with plain floats rather than numpy: it is called four
times per physics step, hundreds of times per simulated second, and small numpy arrays
cost about a microsecond per operation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.params import G_MPS2, VehicleParams

N_STATE = 17
I_POS, I_VEL, I_QUAT, I_RATE, I_ROTOR = 0, 3, 6, 10, 13


@dataclass(frozen=True, kw_only=True)
class Forces:
    """External inputs to the body held constant over one physics step."""

    rotor_cmd_rad_s: tuple[float, float, float, float]  # K_w * D (3.1), 0 when disarmed
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)


def initial_state(yaw_rad: float = 0.0) -> list[float]:
    """At rest at the origin, level, facing `yaw_rad`, rotors stopped."""
    s = [0.0] * N_STATE
    s[I_QUAT] = math.cos(yaw_rad / 2.0)
    s[I_QUAT + 3] = math.sin(yaw_rad / 2.0)
    return s


def derivative(s: list[float], f: Forces, p: VehicleParams) -> list[float]:
    """d(state)/dt. Also used by the accelerometer model (specific force)."""
    _, _, _, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz, w1, w2, w3, w4 = s
    k_t = p.thrust_coeff_n_per_rad2s2
    tau_m = p.motor_time_constant_s
    c1, c2, c3, c4 = f.rotor_cmd_rad_s
    # (3.1) first-order motor: w' = (K_w D - w) / tau_m
    dw1 = (c1 - w1) / tau_m
    dw2 = (c2 - w2) / tau_m
    dw3 = (c3 - w3) / tau_m
    dw4 = (c4 - w4) / tau_m
    t1, t2, t3, t4 = k_t * w1 * w1, k_t * w2 * w2, k_t * w3 * w3, k_t * w4 * w4
    thrust_n = t1 + t2 + t3 + t4
    # Body torques. (3.4) roll from motors 2 (left) and 4 (right); (3.3) pitch from
    # motors 1 (front) and 3 (back); (3.8) yaw reaction torques, motors 1 and 3 spin
    # counter-clockwise seen from above, so their reaction torque is about +z (down).
    l = p.arm_m
    d = p.yaw_drag_nm_per_rad2s2
    j_r = p.rotor_inertia_kgm2
    bx, by, bz = p.angular_damping_nms
    tau_x = l * (t2 - t4) - bx * wx
    tau_y = l * (t1 - t3) - by * wy
    tau_z = d * (w1 * w1 - w2 * w2 + w3 * w3 - w4 * w4) + j_r * (dw1 - dw2 + dw3 - dw4) - bz * wz
    # Euler's equation: I w' = tau - w x (I w)
    ix, iy, iz = p.inertia_kgm2
    dwx = (tau_x - (wy * iz * wz - wz * iy * wy)) / ix
    dwy = (tau_y - (wz * ix * wx - wx * iz * wz)) / iy
    dwz = (tau_z - (wx * iy * wy - wy * ix * wx)) / iz
    # q' = 1/2 q (x) [0, w]
    dqw = 0.5 * (-qx * wx - qy * wy - qz * wz)
    dqx = 0.5 * (qw * wx + qy * wz - qz * wy)
    dqy = 0.5 * (qw * wy - qx * wz + qz * wx)
    dqz = 0.5 * (qw * wz + qx * wy - qy * wx)
    # Thrust along body -z rotated into NED: third column of R(q) times -T, (3.9)-(3.11)
    # in quaternion form.
    r02 = 2.0 * (qx * qz + qw * qy)
    r12 = 2.0 * (qy * qz - qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    m = p.mass_kg
    cx, cy, cz = p.linear_drag_nspm
    wn, we, wd = f.wind_ned_mps
    an = (-thrust_n * r02 - cx * (vn - wn)) / m
    ae = (-thrust_n * r12 - cy * (ve - we)) / m
    ad = (-thrust_n * r22 - cz * (vd - wd)) / m + G_MPS2
    return [vn, ve, vd, an, ae, ad, dqw, dqx, dqy, dqz, dwx, dwy, dwz, dw1, dw2, dw3, dw4]


def rk4_step(s: list[float], f: Forces, p: VehicleParams, dt_s: float) -> list[float]:
    """One classical Runge-Kutta step; the quaternion is renormalised afterwards."""
    k1 = derivative(s, f, p)
    h = 0.5 * dt_s
    k2 = derivative([x + h * k for x, k in zip(s, k1, strict=True)], f, p)
    k3 = derivative([x + h * k for x, k in zip(s, k2, strict=True)], f, p)
    k4 = derivative([x + dt_s * k for x, k in zip(s, k3, strict=True)], f, p)
    c = dt_s / 6.0
    out = [
        x + c * (a + 2.0 * b + 2.0 * e + g) for x, a, b, e, g in zip(s, k1, k2, k3, k4, strict=True)
    ]
    qw, qx, qy, qz = out[I_QUAT : I_QUAT + 4]
    n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    out[I_QUAT : I_QUAT + 4] = [qw * n, qx * n, qy * n, qz * n]
    return out


def quat_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of a body-to-NED quaternion, yaw-pitch-roll order (3.13)."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sin_pitch = max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx)))
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def ned_to_body(q: tuple[float, float, float, float], v: tuple[float, float, float]):
    """Rotate an NED vector into the body frame: R(q)^T v (Rot in 3.13)."""
    qw, qx, qy, qz = q
    x, y, z = v
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    return (
        r00 * x + r10 * y + r20 * z,
        r01 * x + r11 * y + r21 * z,
        r02 * x + r12 * y + r22 * z,
    )
