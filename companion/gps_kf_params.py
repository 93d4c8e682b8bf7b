"""Parameters, receiver profiles and result types of the GPS Kalman filter.

The filter itself is ``companion/gps_kf.py``, which re-exports everything here.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from companion.model import G_MPS2, VehicleModel

N_STATES = 11
I_POS, I_VEL, I_BIAS, I_BARO, I_GROUND = 0, 3, 6, 9, 10


def _positive(name: str, value) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")


def _non_negative(name: str, value) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


class Status(enum.Enum):
    """What a filter call did with its input."""

    ACCEPTED = "accepted"
    STARTED = "started"  # first predict: the clock starts, nothing to propagate
    COASTED = "coasted"  # predict over a gap longer than max_predict_dt_s: no input used
    INITIALISED = "initialised"  # the state started from this fix (origin set)
    ORIGIN_PENDING = "origin_pending"  # fix kept for the origin, or not good enough for it
    RESET = "reset"  # persistent disagreement: states reset to the measurement
    NO_ORIGIN = "no_origin"  # nothing to estimate yet
    NO_FIX = "no_fix"  # receiver reports no 3-D fix
    INVALID = "invalid"  # NaN, infinite, out of range or malformed
    OUT_OF_ORDER = "out_of_order"  # time not after the previous one of the same kind
    STALE = "stale"  # too far from the filter's time
    GATED = "gated"  # innovation failed the chi-square test
    OUT_OF_RANGE = "out_of_range"  # sonar beyond its range or tilted too far
    NUMERICAL = "numerical"  # the update would have produced a non-finite state

    @property
    def accepted(self) -> bool:
        """The measurement changed the state."""
        return self in (Status.ACCEPTED, Status.INITIALISED, Status.RESET)


@dataclass(frozen=True, kw_only=True)
class GpsReceiverProfile:
    """What the filter believes about a receiver: variances per NED axis and its rate."""

    name: str
    rate_hz: float
    pos_var_ned_m2: tuple[float, float, float]
    vel_var_ned_m2s2: tuple[float, float, float]

    def __post_init__(self) -> None:
        _positive("rate_hz", self.rate_hz)
        for name in ("pos_var_ned_m2", "vel_var_ned_m2s2"):
            value = getattr(self, name)
            if len(value) != 3:
                raise ValueError(f"{name} must have three entries, got {value!r}")
            for v in value:
                _positive(name, v)

    @property
    def eph_m(self) -> float:
        """The nominal horizontal error sqrt(var_n + var_e), as a receiver reports eph."""
        return math.sqrt(self.pos_var_ned_m2[0] + self.pos_var_ned_m2[1])

    @property
    def epv_m(self) -> float:
        return math.sqrt(self.pos_var_ned_m2[2])


# PMB-648 as the report measured it at rest (23.1), (23.2). The report gives no vertical
# figures: the vertical position variance is taken as 1.5^2 times the mean horizontal one
# (receivers specify vertical error about 1.5 times horizontal), the vertical velocity
# variance as the larger horizontal one.
SEED_RECEIVER = GpsReceiverProfile(
    name="seed",
    rate_hz=1.0,
    pos_var_ned_m2=(132.58, 159.4762, 1.5**2 * (132.58 + 159.4762) / 2.0),  # (23.1), (23.2)
    vel_var_ned_m2s2=(0.0301, 0.0617, 0.0617),  # (23.1), (23.2)
)
# A present-day u-blox M8/M9-class receiver at 10 Hz, from its datasheet class: 1.5 m CEP
# horizontal (sigma = CEP / 1.1774 = 1.27 m per axis), about twice that vertically,
# 0.05 m/s velocity (0.08 m/s vertical).
MODERN_RECEIVER = GpsReceiverProfile(
    name="modern",
    rate_hz=10.0,
    pos_var_ned_m2=(1.27**2, 1.27**2, 2.5**2),
    vel_var_ned_m2s2=(0.05**2, 0.05**2, 0.08**2),
)
RECEIVERS = {p.name: p for p in (SEED_RECEIVER, MODERN_RECEIVER)}


@dataclass(frozen=True, kw_only=True)
class GpsKfParams:
    """Filter parameters. Q is built from spectral densities (per second):

    inertial_accel_psd_m2_s3 / thrust_accel_psd_m2_s3: white acceleration error of the
        mechanisation ((m/s)^2 per s, velocity random walk). Inertial: the
        accelerometer's noise and vibration (0.7 m/s^2 rms at 250 Hz is only 0.002) plus
        the fast part of the attitude error, which dominates: 0.05 is 0.22 m/s after
        1 s. Thrust: the model knows neither gusts nor its own thrust error to better
        than a few per cent of g.
    accel_bias_psd_m2_s5: random walk of the acceleration bias ((m/s^2)^2 per s): the
        tilt error of the attitude estimate wanders at about this rate.
    baro_bias_psd_m2_s: random walk of the barometer bias (m^2 per s); weather moves it
        by metres per hour, the vehicle's own airflow by decimetres in seconds.
    ground_psd_m2_s: random walk of the ground level (m^2 per s): "flat ground", with a
        little room for a real field.

    R: GPS from ``receiver`` (scaled up when a fix reports a larger eph/epv), barometer
    ``baro_sigma_m``, sonar ``sonar_sigma_m`` growing to ``sonar_sigma_at_ceiling_m``.
    """

    prediction: str = "inertial"  # "inertial" or "thrust" (module docstring)
    receiver: GpsReceiverProfile = SEED_RECEIVER
    model: VehicleModel = field(default_factory=VehicleModel)  # mass and drag for "thrust"
    g_mps2: float = G_MPS2
    inertial_accel_psd_m2_s3: float = 0.05
    thrust_accel_psd_m2_s3: float = 0.5
    accel_bias_psd_m2_s5: float = 1e-4
    accel_bias_sigma0_mps2: float = 0.3
    baro_sigma_m: float = 0.5  # white noise of one barometer reading
    baro_bias_psd_m2_s: float = 0.01
    baro_bias_sigma0_m: float = 100.0  # weather: 10 hPa is 80 m
    sonar_sigma_m: float = 0.02  # HC-SR04 noise near the ground
    sonar_sigma_at_ceiling_m: float = 0.3  # grows with (range / ceiling)^2 to this
    sonar_min_m: float = 0.02
    sonar_ceiling_m: float = 4.0  # HC-SR04 range
    sonar_max_tilt_deg: float = 15.0  # half the HC-SR04 cone
    sonar_offset_m: float = 0.0  # range reading when the vehicle stands on the ground
    ground_sigma0_m: float = 20.0  # how far the ground may be from where the filter starts
    ground_psd_m2_s: float = 1e-4
    vel_down_sigma0_mps: float = 1.0  # initial vertical velocity when the fix has none
    origin_fixes: int = 5  # good fixes averaged for the origin
    origin_max_eph_m: float = 25.0
    origin_min_satellites: int = 5
    gate_probability: float = 0.999  # chi-square gate: 13.8 for 2 dof, 10.8 for 1
    reset_after_s: float = 5.0  # persistent rejection for this long -> reset
    # 1-sigma horizontal error sqrt(P_nn + P_ee) beyond which the position is not valid:
    # 8 m, about the acceptance radius of a waypoint check; the seed receiver settles at
    # about 3 m, and a 10 s outage takes it past 8 m (the modern one to 3.5 m)
    position_valid_limit_m: float = 8.0
    max_predict_dt_s: float = 0.5  # longer gaps in the IMU stream are coasted
    max_measurement_lag_s: float = 0.5  # measurements further from the filter time: stale
    # The receiver's delay: a fix handed over at t was measured at t - gps_delay_s and is
    # fused on the state of that time (buffered replay). The simulator's receivers have
    # none; PX4 assumes 110 ms (EKF2_GPS_DELAY), about what the issue measured on a real
    # PX4 flight. history_margin_s: the history kept beyond the delay.
    gps_delay_s: float = 0.0
    history_margin_s: float = 0.1
    # R floors on what a fix reports (EKF2_GPS_P_NOISE 0.5 m, EKF2_GPS_V_NOISE 0.3 m/s
    # are PX4's; ours are lower because the simulator's modern receiver reports 1.8 m
    # eph and gives no speed accuracy at all)
    gps_pos_floor_m: float = 0.3
    gps_vel_floor_mps: float = 0.1

    def __post_init__(self) -> None:
        if self.prediction not in ("inertial", "thrust"):
            raise ValueError(f"prediction must be 'inertial' or 'thrust', got {self.prediction!r}")
        if not isinstance(self.receiver, GpsReceiverProfile):
            raise ValueError(f"receiver must be a GpsReceiverProfile, got {self.receiver!r}")
        if not isinstance(self.model, VehicleModel):
            raise ValueError(f"model must be a VehicleModel, got {self.model!r}")
        for name in (
            "g_mps2", "inertial_accel_psd_m2_s3", "thrust_accel_psd_m2_s3",
            "accel_bias_sigma0_mps2", "baro_sigma_m", "baro_bias_sigma0_m", "sonar_sigma_m",
            "sonar_sigma_at_ceiling_m", "sonar_ceiling_m", "ground_sigma0_m",
            "vel_down_sigma0_mps", "origin_max_eph_m", "reset_after_s",
            "position_valid_limit_m", "max_predict_dt_s", "max_measurement_lag_s",
            "history_margin_s", "gps_pos_floor_m", "gps_vel_floor_mps",
        ):  # fmt: skip
            _positive(name, getattr(self, name))
        _non_negative("gps_delay_s", self.gps_delay_s)
        if self.gps_delay_s >= self.max_measurement_lag_s:
            raise ValueError(
                f"gps_delay_s {self.gps_delay_s} must be below max_measurement_lag_s "
                f"{self.max_measurement_lag_s}"
            )
        for name in (
            "accel_bias_psd_m2_s5", "baro_bias_psd_m2_s", "ground_psd_m2_s", "sonar_min_m",
            "sonar_offset_m",
        ):  # fmt: skip
            _non_negative(name, getattr(self, name))
        if not 0.0 < self.sonar_max_tilt_deg < 90.0:
            raise ValueError(
                f"sonar_max_tilt_deg must be in (0, 90), got {self.sonar_max_tilt_deg}"
            )
        if self.sonar_min_m >= self.sonar_ceiling_m:
            raise ValueError(
                f"sonar_min_m {self.sonar_min_m} must be below sonar_ceiling_m "
                f"{self.sonar_ceiling_m}"
            )
        if not (isinstance(self.origin_fixes, int) and self.origin_fixes >= 1):
            raise ValueError(f"origin_fixes must be an integer >= 1, got {self.origin_fixes!r}")
        if not (isinstance(self.origin_min_satellites, int) and self.origin_min_satellites >= 0):
            raise ValueError(
                f"origin_min_satellites must be an integer >= 0, got {self.origin_min_satellites!r}"
            )
        if not 0.5 < self.gate_probability < 1.0:
            raise ValueError(f"gate_probability must be in (0.5, 1), got {self.gate_probability}")

    @property
    def accel_psd_m2_s3(self) -> float:
        """The acceleration PSD of the chosen mechanisation."""
        if self.prediction == "inertial":
            return self.inertial_accel_psd_m2_s3
        return self.thrust_accel_psd_m2_s3


@dataclass(frozen=True)
class GpsUpdate:
    """The outcome of one GPS fix, per part of it."""

    position: Status
    velocity: Status
    altitude: Status

    @property
    def accepted(self) -> bool:
        return self.position.accepted or self.velocity.accepted or self.altitude.accepted


@dataclass(frozen=True, kw_only=True)
class GpsKfState:
    """A snapshot of the filter, for the controllers and the logs."""

    time_us: int | None
    pos_ned_m: np.ndarray  # (3,) about the origin
    vel_ned_mps: np.ndarray  # (3,)
    accel_bias_mps2: np.ndarray  # (3,) body FRD (inertial) or NED (thrust model)
    baro_bias_m: float
    height_above_ground_m: float  # ground level - down; meaningful once the sonar saw it
    covariance: np.ndarray  # (11, 11), state order of companion.gps_kf
    horizontal_sigma_m: float  # sqrt(P_nn + P_ee)
    position_valid: bool
    origin: tuple[float, float, float] | None  # lat_deg, lon_deg, alt_msl_m
    last_sensor: str  # which correction produced last_innovation
    last_innovation: np.ndarray
    last_innovation_cov: np.ndarray


# What the filter is told about each hardware set: the receiver, the barometer, and how
# good the accelerometer-plus-attitude is (the inertial acceleration PSD; see GpsKfParams).
HARDWARE = {
    # ADXL345 with motor vibration and a 1-degree-class attitude estimate; a barometer of
    # the report's era (BMP085 class, 0.5 m rms); the PMB-648.
    "seed": {"receiver": SEED_RECEIVER, "baro_sigma_m": 0.5, "inertial_accel_psd_m2_s3": 0.05},
    # ICM-42688 class IMU, soft-mounted, a 0.3-degree-class attitude estimate; BMP388 class
    # barometer (0.1 m rms); u-blox M8/M9 class receiver.
    "modern": {"receiver": MODERN_RECEIVER, "baro_sigma_m": 0.1, "inertial_accel_psd_m2_s3": 0.01},
}


def hardware_params(hardware: str, **overrides) -> GpsKfParams:
    """GpsKfParams for a named hardware set ("seed" or "modern"), with overrides."""
    if hardware not in HARDWARE:
        raise ValueError(f"hardware must be one of {sorted(HARDWARE)}, got {hardware!r}")
    return GpsKfParams(**{**HARDWARE[hardware], **overrides})
