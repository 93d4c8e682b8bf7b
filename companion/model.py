"""The vehicle model the companion believes in: parameters and the linear model about hover.

This is the companion's own copy of the report's Table A.1 (with the fixes of
docs/SEED_NOTES.md); it never imports the simulator, whose truth (`sim/params.py`) may
differ from it as a real vehicle differs from its model.

Linear model about hover (report 3.1, linearised): every rotor turns at the hover speed
w_h plus a small deviation, w_i = w_h + dw_i, so that w_i^2 ~ w_h^2 + 2 w_h dw_i. With
the "+" numbering of docs/ARCHITECTURE.md the dynamics split into four independent
channels, each driven by one combination of rotor-speed deviations (the report's
"differential thrust" state Dw, 7.1):

| channel  | combination Dw            | dynamics                                             |
|----------|---------------------------|------------------------------------------------------|
| roll     | w2 - w4                   | (3.4)  phi''   = (2 k_T w_h l Dw - beta_x p) / I_x     |
| pitch    | w1 - w3                   | (3.3)  theta'' = (2 k_T w_h l Dw - beta_y q) / I_y     |
| yaw      | w1 - w2 + w3 - w4         | (3.8)  psi''   = (2 d w_h Dw + J Dw') / I_z            |
| altitude | w1 + w2 + w3 + w4 - 4 w_h | (3.9)  h''     = (2 k_T w_h Dw - c_z h') / m           |

and each combination follows the motor model (3.1), Dw' = (u - Dw) / tau_m, where the
input u = K_w DD is the same combination of pulse-width deviations times K_w, i.e. the
commanded rotor-speed deviation (rad/s). The altitude h is up (h = -down); at hover the
tilt factor cos(phi) cos(theta) of (3.9) is 1 (the controller compensates it, 3.9).

The horizontal models are the report's (23.3), (23.4): x'' = -(beta_x / m) x' + a_x,
with a_x the horizontal acceleration the attitude produces, (3.10), (3.11).

Each channel is discretised by zero-order hold (scipy.signal.cont2discrete) at the
controller period Ts (20 ms by default, report 7.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G_MPS2 = 9.81  # Table A.1


@dataclass(frozen=True, kw_only=True)
class VehicleModel:
    """Model parameters (report Table A.1, fixed as docs/SEED_NOTES.md says). Motor numbering and
    spin directions: docs/ARCHITECTURE.md."""

    mass_kg: float = 2.26
    arm_m: float = 0.338
    inertia_kgm2: tuple[float, float, float] = (0.1274, 0.1221, 0.237)
    angular_damping_nms: tuple[float, float, float] = (0.0194, 0.0194, 0.0)  # beta
    # Table A.1's "damping in x = 32" is the thrust figure again (docs/SEED_NOTES.md); the model
    # takes the same documented choice as the simulator's designers, 0.5 N s/m.
    linear_drag_nspm: tuple[float, float, float] = (0.5, 0.5, 0.5)
    motor_gain_rad_s_per_ms: float = 501.5133  # K_w (3.1)
    motor_time_constant_s: float = 0.07  # tau_m (3.1)
    pulse_min_ms: float = 0.9
    pulse_max_ms: float = 2.0
    hover_pulse_ms: float = 1.7  # week 3 thrust test
    yaw_drag_nm_per_rad2s2: float = 4.4531e-7  # d (3.6), "0.44531 micro"
    rotor_inertia_kgm2: float = 8.0e-8  # J (3.5), "80 nano"

    def __post_init__(self) -> None:
        positive = {
            "mass_kg": self.mass_kg,
            "arm_m": self.arm_m,
            "motor_gain_rad_s_per_ms": self.motor_gain_rad_s_per_ms,
            "motor_time_constant_s": self.motor_time_constant_s,
            "yaw_drag_nm_per_rad2s2": self.yaw_drag_nm_per_rad2s2,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        if len(self.inertia_kgm2) != 3 or not all(v > 0 for v in self.inertia_kgm2):
            raise ValueError(f"inertia_kgm2 must be three positive numbers: {self.inertia_kgm2}")
        if len(self.angular_damping_nms) != 3 or min(self.angular_damping_nms) < 0:
            raise ValueError(f"angular_damping_nms must be >= 0: {self.angular_damping_nms}")
        if len(self.linear_drag_nspm) != 3 or min(self.linear_drag_nspm) < 0:
            raise ValueError(f"linear_drag_nspm must be >= 0: {self.linear_drag_nspm}")
        if not 0 < self.pulse_min_ms < self.hover_pulse_ms < self.pulse_max_ms:
            raise ValueError(
                f"need 0 < pulse_min < hover < pulse_max, got {self.pulse_min_ms}, "
                f"{self.hover_pulse_ms}, {self.pulse_max_ms} ms"
            )
        if self.rotor_inertia_kgm2 < 0:
            raise ValueError(f"rotor_inertia_kgm2 must be >= 0, got {self.rotor_inertia_kgm2}")

    @property
    def hover_rotor_rad_s(self) -> float:
        """w_h = K_w * D_hover (3.1 at steady state)."""
        return self.motor_gain_rad_s_per_ms * self.hover_pulse_ms

    @property
    def thrust_coeff_n_per_rad2s2(self) -> float:
        """k_T from the hover facts, m g = 4 k_T w_h^2; Table A.1's b = 0.0189 does not fit
        them (docs/SEED_NOTES.md)."""
        return self.mass_kg * G_MPS2 / (4.0 * self.hover_rotor_rad_s**2)

    @property
    def weight_n(self) -> float:
        return self.mass_kg * G_MPS2

    # -- linear gains of the rotor-speed combinations about hover ---------------------
    @property
    def thrust_per_rad_s(self) -> float:
        """dT / d(sum of w_i): 2 k_T w_h (N per rad/s), linearised (3.9)."""
        return 2.0 * self.thrust_coeff_n_per_rad2s2 * self.hover_rotor_rad_s

    @property
    def torque_per_rad_s(self) -> tuple[float, float, float]:
        """Roll, pitch and yaw torque per rad/s of their rotor-speed combination:
        2 k_T w_h l (3.3, 3.4) and 2 d w_h (3.8)."""
        k = self.thrust_per_rad_s * self.arm_m
        return (k, k, 2.0 * self.yaw_drag_nm_per_rad2s2 * self.hover_rotor_rad_s)


@dataclass(frozen=True)
class Channel:
    """One linear channel x' = A x + B u, y = C x, and its ZOH discretisation at ts_s.

    States: (output, its rate, rotor-speed combination Dw) for the hover channels,
    (position, velocity) for the horizontal ones. `measured` lists the state indices a
    sensor gives; `tracked` is the index the integral action (18.2) acts on.
    """

    name: str
    a: np.ndarray
    b: np.ndarray
    ts_s: float
    phi: np.ndarray  # discrete A (Phi in 18.4)
    gamma: np.ndarray  # discrete B
    measured: tuple[int, ...]
    tracked: int = 0

    @property
    def n(self) -> int:
        return self.a.shape[0]

    @property
    def c_measured(self) -> np.ndarray:
        return np.eye(self.n)[list(self.measured)]


def _discretise(
    name: str, a: np.ndarray, b: np.ndarray, ts_s: float, measured: tuple[int, ...]
) -> Channel:
    if not (math.isfinite(ts_s) and 0.0 < ts_s <= 0.1):
        raise ValueError(f"ts_s must be in (0, 0.1] s, got {ts_s}")
    n = a.shape[0]
    from scipy.signal import cont2discrete  # here: a slow import the CLI need not pay

    phi, gamma, *_ = cont2discrete((a, b, np.eye(n), np.zeros((n, 1))), ts_s, method="zoh")
    return Channel(name, a, b, ts_s, phi, gamma, measured)


def rotation_channel(model: VehicleModel, axis: int, ts_s: float) -> Channel:
    """Roll (axis 0, 3.4), pitch (1, 3.3) or yaw (2, 3.8): states (angle, rate, Dw)."""
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis}")
    tau = model.motor_time_constant_s
    inertia = model.inertia_kgm2[axis]
    beta = model.angular_damping_nms[axis]
    k_torque = model.torque_per_rad_s[axis]
    # Rotor-inertia reaction J Dw' (3.5, 3.8): only yaw; Dw' = (u - Dw) / tau (3.1).
    j_rotor = model.rotor_inertia_kgm2 if axis == 2 else 0.0
    a = np.array(
        [
            [0.0, 1.0, 0.0],
            [0.0, -beta / inertia, (k_torque - j_rotor / tau) / inertia],
            [0.0, 0.0, -1.0 / tau],
        ]
    )
    b = np.array([[0.0], [j_rotor / tau / inertia], [1.0 / tau]])
    return _discretise(("roll", "pitch", "yaw")[axis], a, b, ts_s, (0, 1))


def altitude_channel(model: VehicleModel, ts_s: float) -> Channel:
    """(3.9) at level, h up: states (h, h', Dw of the four rotors together); the sensors
    (sonar, barometer, GPS filter) give h only."""
    tau = model.motor_time_constant_s
    m = model.mass_kg
    a = np.array(
        [
            [0.0, 1.0, 0.0],
            [0.0, -model.linear_drag_nspm[2] / m, model.thrust_per_rad_s / m],
            [0.0, 0.0, -1.0 / tau],
        ]
    )
    b = np.array([[0.0], [0.0], [1.0 / tau]])
    return _discretise("altitude", a, b, ts_s, (0,))


def horizontal_channel(model: VehicleModel, axis: int, ts_s: float) -> Channel:
    """(23.3) north (axis 0) or (23.4) east (axis 1): states (position, velocity), input
    the horizontal acceleration U / m (m/s^2) that the tilt of the thrust produces."""
    if axis not in (0, 1):
        raise ValueError(f"axis must be 0 or 1, got {axis}")
    a = np.array([[0.0, 1.0], [0.0, -model.linear_drag_nspm[axis] / model.mass_kg]])
    b = np.array([[0.0], [1.0]])
    return _discretise(("north", "east")[axis], a, b, ts_s, (0, 1))


def hover_channels(model: VehicleModel, ts_s: float = 0.02) -> tuple[Channel, ...]:
    """(roll, pitch, yaw, altitude) channels discretised at ts_s."""
    return (
        rotation_channel(model, 0, ts_s),
        rotation_channel(model, 1, ts_s),
        rotation_channel(model, 2, ts_s),
        altitude_channel(model, ts_s),
    )
