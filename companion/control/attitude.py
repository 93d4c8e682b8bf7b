"""Discrete LQR attitude and altitude controller with integral action (report 7.2, 18.3).

Four channels of `companion.model` (roll, pitch, yaw, altitude), each with states
(output, rate, rotor-speed combination Dw) and one integral state z (18.2-18.4):

    u_k = u_ff - K_p (x_k - x_ref) - K_I z_k                 (18.6)
    z_{k+1} = z_k + Ts (y_k - r_k)                           (18.3)

K = [K_p K_I] from scipy's discrete Riccati solver on the augmented model (18.4), with
Bryson's-rule weights (7.2) from the table `HoverWeights`. Angles and rates come from
the attitude estimator, the altitude from sonar/barometer/GPS filter; the states no
sensor gives (Dw in every channel, and the climb rate) come from the observer
(`companion.control.observer`, Butterworth poles, 7.2.2).

The inputs u are commanded rotor-speed combinations (rad/s, = K_w times the pulse
combination); they become thrust and torques through the linear gains of the model, with
the thrust divided by cos(phi) cos(theta) to hold altitude when tilted (3.9), and then
pulse widths through the mixer. Anti-windup: a channel whose command the mixer could not
give stops integrating in the direction that would push it further, its integral is
bounded by the channel's Bryson input limit, and the observer predicts with what the
motors were actually given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from companion.control.design import augment_integral, bryson, dlqr
from companion.control.mixer import Mixer, MixResult
from companion.control.observer import StackedObserver
from companion.model import Channel, VehicleModel, hover_channels

TILT_LIMIT_RAD = math.radians(30.0)  # 3.2.2: the report limits roll and pitch to +-30 deg


def _rad(*deg: float) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in deg)


@dataclass(frozen=True, kw_only=True)
class HoverWeights:
    """Bryson's-rule table (7.2): the largest acceptable value of each state and input.

    | state / input                      | roll     | pitch    | yaw      | altitude   |
    |------------------------------------|----------|----------|----------|------------|
    | output error (angle, altitude)     | 2 deg    | 2 deg    | 4 deg    | 0.1 m      |
    | rate                               | 20 deg/s | 20 deg/s | 20 deg/s | 0.3 m/s    |
    | integral of the output error       | 20 deg s | 20 deg s | 60 deg s | 1.0 m s    |
    | rotor-speed combination Dw         | 300      | 300      | 1000     | 400 rad/s  |
    | pulse deviation per motor (input)  | 0.2 ms   | 0.2 ms   | 0.25 ms  | 0.2 ms     |

    The input limit of a channel is K_w times the per-motor pulse deviation times the
    number of motors in its combination (2 for roll and pitch, 4 for yaw and altitude).
    The large integral limits make the integral action slow (a few seconds): it removes
    modelling errors and steady disturbances without adding overshoot to steps.
    """

    output_max: tuple[float, float, float, float] = (*_rad(2.0, 2.0, 4.0), 0.1)
    rate_max: tuple[float, float, float, float] = (*_rad(20.0, 20.0, 20.0), 0.3)
    integral_max: tuple[float, float, float, float] = (*_rad(20.0, 20.0, 60.0), 1.0)
    rotor_max_rad_s: tuple[float, float, float, float] = (300.0, 300.0, 1000.0, 400.0)
    pulse_dev_max_ms: tuple[float, float, float, float] = (0.2, 0.2, 0.25, 0.2)
    # (7.4) settling time of the observer error per channel: fast where the sensors give
    # angle and rate (only Dw is estimated), slower for altitude, where the climb rate and
    # Dw come from a noisy altitude alone (sonar 1 cm, barometer 0.5 m) and a fast
    # observer would turn that noise into thrust.
    observer_settle_s: tuple[float, float, float, float] = (0.15, 0.15, 0.15, 0.6)

    def __post_init__(self) -> None:
        for name in ("output_max", "rate_max", "integral_max", "rotor_max_rad_s"):
            values = getattr(self, name)
            if len(values) != 4 or not all(math.isfinite(v) and v > 0 for v in values):
                raise ValueError(f"{name} must be four positive numbers, got {values}")
        if len(self.pulse_dev_max_ms) != 4 or not all(0 < v < 1.1 for v in self.pulse_dev_max_ms):
            raise ValueError(f"pulse_dev_max_ms must be four values in (0, 1.1): "
                             f"{self.pulse_dev_max_ms}")  # fmt: skip
        if len(self.observer_settle_s) != 4 or not all(0 < v < 10 for v in self.observer_settle_s):
            raise ValueError(
                f"observer_settle_s must be four values in (0, 10) s: {self.observer_settle_s}"
            )


MOTORS_PER_CHANNEL = (2, 2, 4, 4)


@dataclass(frozen=True)
class ChannelGains:
    """u = -K_p x - K_I z (18.6) for one channel, and its input limit (rad/s)."""

    k_p: tuple[float, float, float]
    k_i: float
    u_max: float


def design_gains(
    model: VehicleModel, ts_s: float, weights: HoverWeights
) -> tuple[ChannelGains, ...]:
    """DLQR gains of the four channels on the augmented model (18.4) with Bryson weights."""
    gains = []
    for i, ch in enumerate(hover_channels(model, ts_s)):
        phi_aug, gamma_aug = augment_integral(ch.phi, ch.gamma, ch.tracked, ts_s)
        q = bryson(
            [
                weights.output_max[i],
                weights.rate_max[i],
                weights.rotor_max_rad_s[i],
                weights.integral_max[i],
            ]
        )
        u_max = model.motor_gain_rad_s_per_ms * weights.pulse_dev_max_ms[i]
        u_max *= MOTORS_PER_CHANNEL[i]
        k = dlqr(phi_aug, gamma_aug, q, bryson([u_max]))
        gains.append(ChannelGains(tuple(float(v) for v in k[0, :3]), float(k[0, 3]), u_max))
    return tuple(gains)


def euler_rates(
    roll: float, pitch: float, rates_rad_s: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Body rates (p, q, r) -> Euler angle rates (3.19); fine within the +-30 deg tilt."""
    p, q, r = rates_rad_s
    s_r, c_r = math.sin(roll), math.cos(roll)
    c_p = math.cos(pitch)
    qr = q * s_r + r * c_r
    return (p + qr * math.tan(pitch), q * c_r - r * s_r, qr / c_p)


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class HoverState:
    integral: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    last_u: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


class HoverController:
    """Attitude and altitude: estimates and set-points in, pulse widths (via the mixer) out.

    `update` runs once per controller period ts_s; it is the whole loop (observer
    correct, control law, mixer, integrators, observer predict).
    """

    def __init__(
        self,
        *,
        model: VehicleModel | None = None,
        ts_s: float = 0.02,
        weights: HoverWeights | None = None,
    ) -> None:
        self.model = model = model or VehicleModel()
        self.weights = weights = weights or HoverWeights()
        self.ts_s = ts_s
        self.gains = design_gains(model, ts_s, weights)
        self.observer = StackedObserver(
            channels=hover_channels(model, ts_s), settle_s=weights.observer_settle_s, wrap=(4,)
        )
        self.mixer = Mixer(model=model)
        self._k_torque = model.torque_per_rad_s
        self._k_thrust = model.thrust_per_rad_s
        self._drag_z = model.linear_drag_nspm[2]
        self.state = HoverState()
        self.thrust_cmd_n = self.model.weight_n  # the last command before the mixer
        self.torque_cmd_nm = (0.0, 0.0, 0.0)
        self.reset()

    def reset(self, *, rotors_stopped: bool = False) -> None:
        """Zero the integrals; the observer starts at hover (or with the rotors stopped)."""
        self.state = HoverState()
        self.observer.reset()
        if rotors_stopped:
            self.observer.x[11] = -4.0 * self.model.hover_rotor_rad_s

    @property
    def altitude_estimate_m(self) -> float:
        """The observer's altitude (m, up)."""
        return float(self.observer.x[9])

    def update(
        self,
        *,
        euler_rad: tuple[float, float, float],
        rates_rad_s: tuple[float, float, float],
        alt_m: float,
        euler_ref_rad: tuple[float, float, float],
        alt_ref_m: float,
        climb_ref_mps: float = 0.0,
        yaw_rate_ref_rad_s: float = 0.0,
        integrate: bool = True,
    ) -> MixResult:
        """One control period.

        euler_rad: estimated roll, pitch, yaw; rates_rad_s: body rates p, q, r;
        alt_m: altitude (up) or NaN when no measurement this period (then the observer's
        prediction is used); references: roll, pitch (limited to +-30 deg), yaw, altitude,
        climb rate (m/s, up) and yaw rate (rad/s) of a moving reference. integrate=False
        holds the integrals (on the ground, where the vehicle cannot respond)."""
        roll, pitch, yaw = euler_rad
        d_roll, d_pitch, d_yaw = euler_rates(roll, pitch, rates_rad_s)
        y = np.array([roll, d_roll, pitch, d_pitch, yaw, d_yaw, alt_m])
        x = self.observer.correct(y)
        lim = TILT_LIMIT_RAD
        ref_roll = min(max(euler_ref_rad[0], -lim), lim)
        ref_pitch = min(max(euler_ref_rad[1], -lim), lim)
        h = alt_m if math.isfinite(alt_m) else float(x[9])
        # Errors of the states each channel feeds back: measured where a sensor gives
        # them, observed otherwise (Dw everywhere, climb rate).
        errors = (
            (roll - ref_roll, d_roll, float(x[2])),
            (pitch - ref_pitch, d_pitch, float(x[5])),
            (wrap_pi(yaw - euler_ref_rad[2]), d_yaw - yaw_rate_ref_rad_s, float(x[8])),
            (h - alt_ref_m, float(x[10]) - climb_ref_mps, float(x[11])),
        )
        # Feedforward of the steady rotor speed for a steady climb: drag c_z h' (3.9).
        u_ff = (0.0, 0.0, 0.0, self._drag_z * climb_ref_mps / self._k_thrust)
        st = self.state
        u = []
        for i, (g, e) in enumerate(zip(self.gains, errors, strict=True)):
            u.append(
                u_ff[i]
                - g.k_p[0] * e[0]
                - g.k_p[1] * e[1]
                - g.k_p[2] * (e[2] - u_ff[i])
                - g.k_i * st.integral[i]
            )  # (18.6)
        tilt = math.cos(roll) * math.cos(pitch)
        thrust_n = (self.model.weight_n + self._k_thrust * u[3]) / max(tilt, 0.5)  # (3.9)
        torque = (self._k_torque[0] * u[0], self._k_torque[1] * u[1], self._k_torque[2] * u[2])
        self.thrust_cmd_n, self.torque_cmd_nm = thrust_n, torque
        mix = self.mixer.mix(max(thrust_n, 0.0), torque)
        # What the motors were given, back in the channels' units.
        u_done = (
            mix.torque_nm[0] / self._k_torque[0],
            mix.torque_nm[1] / self._k_torque[1],
            mix.torque_nm[2] / self._k_torque[2],
            (mix.thrust_n * max(tilt, 0.5) - self.model.weight_n) / self._k_thrust,
        )
        for i, g in enumerate(self.gains if integrate else ()):
            step = self.ts_s * errors[i][0]  # (18.3)
            excess = u[i] - u_done[i]
            if abs(excess) > 1e-6 * g.u_max and excess * (-g.k_i * step) > 0:
                continue  # anti-windup: integrating would ask the saturated motor for more
            z = st.integral[i] + step
            z_max = g.u_max / g.k_i
            st.integral[i] = min(max(z, -z_max), z_max)
        st.last_u = u_done  # type: ignore[assignment]
        self.observer.predict(np.array(u_done))
        return mix


def closed_loop_matrix(
    gains: ChannelGains, observer_gain: np.ndarray, design: Channel, plant: Channel
) -> np.ndarray:
    """One channel's closed loop, controller and observer designed on `design`, flying
    `plant` (a different vehicle model), linear about hover. State (x, x-, z): the plant,
    the observer's prediction and the integral. Its eigenvalues inside the unit circle
    mean the loop is stable on that plant."""
    n = design.n
    eye = np.eye(n)
    c = design.c_measured
    mask = np.zeros((n, n))  # states fed back from the sensors rather than the observer
    for i in design.measured:
        mask[i, i] = 1.0
    if design.name == "altitude":
        mask[1, 1] = 0.0  # the climb rate comes from the observer
    lc = observer_gain @ c
    k_p = np.array(gains.k_p)[None, :]
    # x^ = (I - L C) x- + L C x ;  x_fb = S x + (I - S) x^ ;  u = -K_p x_fb - K_I z
    xhat_x, xhat_pred = lc, eye - lc
    fb_x = mask + (eye - mask) @ xhat_x
    fb_pred = (eye - mask) @ xhat_pred
    u_x, u_pred, u_z = -k_p @ fb_x, -k_p @ fb_pred, -gains.k_i * np.ones((1, 1))
    track = np.zeros((1, n))
    track[0, design.tracked] = design.ts_s
    top = np.hstack([plant.phi + plant.gamma @ u_x, plant.gamma @ u_pred, plant.gamma @ u_z])
    mid = np.hstack(
        [
            design.phi @ xhat_x + design.gamma @ u_x,
            design.phi @ xhat_pred + design.gamma @ u_pred,
            design.gamma @ u_z,
        ]
    )
    bottom = np.hstack([track, np.zeros((1, n)), np.eye(1)])
    return np.vstack([top, mid, bottom])


def closed_loop_poles(controller: HoverController, plant_model: VehicleModel) -> np.ndarray:
    """Eigenvalues of the four channels' closed loops (controller as designed, flying a
    vehicle whose parameters are `plant_model`), shape (4, 7)."""
    design = hover_channels(controller.model, controller.ts_s)
    plant = hover_channels(plant_model, controller.ts_s)
    return np.array(
        [
            np.linalg.eigvals(closed_loop_matrix(g, lg, d, p))
            for g, lg, d, p in zip(
                controller.gains, controller.observer.channel_gains, design, plant, strict=True
            )
        ]
    )
