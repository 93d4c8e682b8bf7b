"""True parameters of the simulated quad-rotor (report Table A.1, fixed as docs/SEED_NOTES.md says).

These are the simulator's truth. The companion keeps its own model parameters
(`companion/model.py`), as a flight stack keeps a model of a real vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

G_MPS2 = 9.81  # Table A.1


def _hover_thrust_coefficient(mass_kg: float, k_w: float, hover_pulse_ms: float) -> float:
    """k_T such that four motors at the hover pulse hold the vehicle up.

    Table A.1's b = 0.0189209 does not fit the other facts (docs/SEED_NOTES.md): hover needs
    m g / 4 = 5.54 N per motor at w = K_w * 1.7 ms = 852.6 rad/s (week 3 notes), so
    k_T = m g / (4 w^2) = 7.6e-6 N/(rad/s)^2; 2.0 ms then gives 30.7 N in all, close to
    the table's "total thrust 32 N".
    """
    omega_hover = k_w * hover_pulse_ms
    return mass_kg * G_MPS2 / (4.0 * omega_hover**2)


@dataclass(frozen=True, kw_only=True)
class VehicleParams:
    """Physical parameters. Motor numbering and spin directions: docs/ARCHITECTURE.md."""

    mass_kg: float = 2.26
    arm_m: float = 0.338
    inertia_kgm2: tuple[float, float, float] = (0.1274, 0.1221, 0.237)  # (14.1)
    angular_damping_nms: tuple[float, float, float] = (0.0194, 0.0194, 0.0)  # (14.2)
    # Table A.1's "damping in x = 32" repeats the thrust figure and would cap the speed
    # at 0.4 m/s (docs/SEED_NOTES.md). Chosen instead: 0.5 N s/m, which gives a terminal speed of
    # about 20 m/s at 30 degrees of tilt, plausible for a 2 kg quad-rotor.
    linear_drag_nspm: tuple[float, float, float] = (0.5, 0.5, 0.5)
    motor_gain_rad_s_per_ms: float = 501.5133  # K_w (3.1)
    motor_time_constant_s: float = 0.07  # tau_m (3.1)
    pulse_min_ms: float = 0.9
    pulse_max_ms: float = 2.0
    hover_pulse_ms_nominal: float = 1.7  # week 3 thrust test
    yaw_drag_nm_per_rad2s2: float = 4.4531e-7  # d (3.6), "0.44531 micro"
    rotor_inertia_kgm2: float = 8.0e-8  # J (3.5), "80 nano"
    thrust_coeff_n_per_rad2s2: float = field(default=0.0)  # 0 -> derived from hover
    # The motors' battery current at hover (the real profile's compass interference, M1):
    # the report gives no battery or current; 20 A is a 2.26 kg quad-rotor at about 7.5 g of
    # thrust per electrical watt (10-12 inch propellers) on a 4S pack: 300 W / 14.8 V. The
    # real PX4 log the real profile is fitted to draws 19.1 A above its idle in its hover.
    hover_current_a: float = 20.0

    def __post_init__(self) -> None:
        if self.mass_kg <= 0 or self.arm_m <= 0 or min(self.inertia_kgm2) <= 0:
            raise ValueError(
                f"mass, arm and inertia must be positive: {self.mass_kg}, "
                f"{self.arm_m}, {self.inertia_kgm2}"
            )
        if not 0 < self.pulse_min_ms < self.pulse_max_ms:
            raise ValueError(f"bad pulse range {self.pulse_min_ms}..{self.pulse_max_ms} ms")
        if self.thrust_coeff_n_per_rad2s2 == 0.0:
            k_t = _hover_thrust_coefficient(
                self.mass_kg, self.motor_gain_rad_s_per_ms, self.hover_pulse_ms_nominal
            )
            object.__setattr__(self, "thrust_coeff_n_per_rad2s2", k_t)

    @property
    def hover_pulse_ms(self) -> float:
        """Pulse at which four motors' thrust equals the weight."""
        omega = (self.mass_kg * G_MPS2 / (4.0 * self.thrust_coeff_n_per_rad2s2)) ** 0.5
        return omega / self.motor_gain_rad_s_per_ms
