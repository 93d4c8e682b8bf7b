"""The interface every attitude estimator shares, and the checks on its input.

One call per IMU sample::

    est = make_estimator("ekf")
    out = est.update(gyro_rad_s, accel_mps2, mag=None, dt_s=0.004, motor_input=None,
                     accel_ned_mps2=None)
    out.quat_wxyz, out.roll_rad, out.pitch_rad, out.yaw_rad, out.rates_rad_s

Conventions (docs/ARCHITECTURE.md): body FRD, world NED, quaternion [w, x, y, z] (Hamilton)
rotating body vectors into NED; Euler angles roll, pitch, yaw applied yaw, pitch, roll
(3.12, 3.13). The accelerometer gives specific force, about (0, 0, -9.81) m/s^2 at rest
and level. The magnetometer may be in any unit: only its direction is used. Yaw is
relative to magnetic north unless the estimator's ``declination_rad`` is set, in which
case it is relative to true north (yaw_true = yaw_magnetic + declination).

GPS-aided tilt (docs/COMPANION.md): ``accel_ned_mps2`` is the vehicle's own acceleration
in NED as the GPS/INS filter knows it (companion.gps_accel). The accelerometer measures
the specific force f = R^T (a - g e_down); with a known, f - R^T a is gravity alone, so
every estimator's gravity reference holds in a sustained turn, where the accelerometer
alone says "level". R is taken from the previous estimate (one sample old: the cascade
with feedback); the first sample, and any sample without it, uses the raw f.

Bad input never corrupts the state: ``update`` checks everything before it changes
anything. A non-finite value anywhere, a ``dt_s`` that is not positive or a malformed
vector raise ``ValueError`` naming the value. An accelerometer vector shorter than
``min_accel_mps2`` (free fall: the accelerometer then reads about zero, 3.3.1) and a
zero magnetometer vector are not errors: that sample's correction is skipped and the
estimator propagates on the gyroscope alone.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class AttitudeEstimate:
    """One estimator output. Angles in radians, rates in rad/s (body FRD)."""

    quat_wxyz: tuple[float, float, float, float]  # body -> NED
    roll_rad: float
    pitch_rad: float
    yaw_rad: float  # in (-pi, pi]
    rates_rad_s: Vec3  # body rates: gyro minus the estimated bias
    gyro_bias_rad_s: Vec3 | None = None  # None: the filter has no bias estimate
    covariance: np.ndarray | None = None  # the filter's error covariance, if it has one


@dataclass(frozen=True, kw_only=True)
class CommonParams:
    """Parameters every estimator takes.

    g_mps2: gravity (Table A.1), the accelerometer norm expected at rest.
    min_accel_mps2: below this norm the accelerometer is ignored (free fall).
    accel_gate_mps2: the accelerometer correction is skipped when | |a| - g | exceeds
        this (vehicle accelerating); inf disables the gate.
    declination_rad: added to the magnetic heading, so yaw is relative to true north;
        0 (default) reports yaw relative to magnetic north.
    gyro_bias_rad_s: bias subtracted from the gyroscope (from a rest calibration,
        calibration.gyro_bias_from_rest); filters that estimate bias start from it.
    initial_quat_wxyz: starting attitude; None takes tilt from the first accelerometer
        sample and heading from the first magnetometer sample (or 0).
    """

    g_mps2: float = 9.81
    min_accel_mps2: float = 0.3 * 9.81
    accel_gate_mps2: float = math.inf
    declination_rad: float = 0.0
    gyro_bias_rad_s: Vec3 = (0.0, 0.0, 0.0)
    initial_quat_wxyz: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.g_mps2) and self.g_mps2 > 0):
            raise ValueError(f"g_mps2 must be positive and finite, got {self.g_mps2!r}")
        if not (0 <= self.min_accel_mps2 < self.g_mps2):
            raise ValueError(f"min_accel_mps2 must be in [0, g), got {self.min_accel_mps2!r}")
        if not self.accel_gate_mps2 > 0:
            raise ValueError(f"accel_gate_mps2 must be positive, got {self.accel_gate_mps2!r}")
        if not math.isfinite(self.declination_rad):
            raise ValueError(f"declination_rad must be finite, got {self.declination_rad!r}")
        b = tuple(float(v) for v in self.gyro_bias_rad_s)
        if len(b) != 3 or not all(math.isfinite(v) for v in b):
            raise ValueError(f"gyro_bias_rad_s must be 3 finite numbers, got {b!r}")
        object.__setattr__(self, "gyro_bias_rad_s", b)
        if self.initial_quat_wxyz is not None:
            q = tuple(float(v) for v in self.initial_quat_wxyz)
            n = math.sqrt(sum(v * v for v in q)) if len(q) == 4 else 0.0
            if len(q) != 4 or not all(math.isfinite(v) for v in q) or n < 1e-6:
                raise ValueError(f"initial_quat_wxyz must be a non-zero 4-vector, got {q!r}")
            object.__setattr__(self, "initial_quat_wxyz", tuple(v / n for v in q))


def positive(name: str, value: float) -> None:
    """Raise ValueError unless value is a positive finite number."""
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")


def non_negative(name: str, value: float) -> None:
    """Raise ValueError unless value is a finite number >= 0."""
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def vec3(name: str, v: Sequence[float]) -> Vec3:
    """Three finite floats from a sequence, or ValueError naming the argument."""
    try:
        x, y, z = v
        x, y, z = float(x), float(y), float(z)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers, got {v!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return x, y, z


def check_dt(dt_s: float) -> float:
    try:
        dt = float(dt_s)
    except (TypeError, ValueError):
        raise ValueError(f"dt_s must be a number, got {dt_s!r}") from None
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
    return dt


class AttitudeEstimator(ABC):
    """What the companion calls. Subclasses define ``Params`` (a frozen dataclass derived
    from CommonParams) and implement ``_reset_state`` and ``_update``."""

    Params: type[CommonParams] = CommonParams
    name: str = ""
    # True: the estimator takes accel_ned_mps2 into its measurement model itself
    # (self._kinematic during _update); False: the base removes it from the accelerometer
    kinematic_in_model: bool = False

    def __init__(self, *, params: CommonParams | None = None, **overrides: object) -> None:
        if params is None:
            valid = {f.name for f in fields(self.Params)}
            unknown = sorted(set(overrides) - valid)
            if unknown:
                raise ValueError(
                    f"{type(self).__name__}: unknown parameter(s) {unknown}; valid: {sorted(valid)}"
                )
            params = self.Params(**overrides)
        elif overrides:
            raise ValueError("give either params= or keyword parameters, not both")
        if not isinstance(params, self.Params):
            raise ValueError(f"params must be {self.Params.__name__}, got {type(params).__name__}")
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next update starts as the first."""
        self._last_quat: tuple[float, float, float, float] | None = self.params.initial_quat_wxyz
        self._kinematic: Vec3 | None = None
        self._reset_state()

    def update(
        self,
        gyro_rad_s: Sequence[float],
        accel_mps2: Sequence[float],
        mag: Sequence[float] | None = None,
        *,
        dt_s: float,
        motor_input: Sequence[float] | None = None,
        accel_ned_mps2: Sequence[float] | None = None,
    ) -> AttitudeEstimate:
        """One IMU sample: gyro (rad/s, body), accelerometer (m/s^2, specific force),
        magnetometer (any unit, or None), dt_s (s since the previous sample).
        ``motor_input`` is used only by the static Kalman filter (see its docstring);
        ``accel_ned_mps2``, the vehicle's acceleration in NED, by every estimator (the
        module docstring)."""
        dt = check_dt(dt_s)
        g = vec3("gyro_rad_s", gyro_rad_s)
        a = vec3("accel_mps2", accel_mps2)
        m = None if mag is None else vec3("mag", mag)
        u = None if motor_input is None else vec3("motor_input", motor_input)
        kin = None if accel_ned_mps2 is None else vec3("accel_ned_mps2", accel_ned_mps2)
        p = self.params
        q = self._last_quat
        self._kinematic = kin
        if kin is not None and q is not None and not self.kinematic_in_model:
            # f - R^T a: the body-frame part of the vehicle's acceleration removed
            w, x, y, z = q
            a = (
                a[0] - ((1 - 2 * (y * y + z * z)) * kin[0] + 2 * (x * y + w * z) * kin[1]
                        + 2 * (x * z - w * y) * kin[2]),
                a[1] - (2 * (x * y - w * z) * kin[0] + (1 - 2 * (x * x + z * z)) * kin[1]
                        + 2 * (y * z + w * x) * kin[2]),
                a[2] - (2 * (x * z + w * y) * kin[0] + 2 * (y * z - w * x) * kin[1]
                        + (1 - 2 * (x * x + y * y)) * kin[2]),
            )  # fmt: skip
        b = p.gyro_bias_rad_s
        g = (g[0] - b[0], g[1] - b[1], g[2] - b[2])
        an = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        accel_ok = an >= p.min_accel_mps2 and abs(an - p.g_mps2) <= p.accel_gate_mps2
        if m is not None and m[0] * m[0] + m[1] * m[1] + m[2] * m[2] < 1e-24:
            m = None
        out = self._update(g, a, an if accel_ok else 0.0, m, dt, u)
        self._last_quat = out.quat_wxyz
        return out

    @abstractmethod
    def _reset_state(self) -> None: ...

    @abstractmethod
    def _update(
        self,
        gyro: Vec3,
        accel: Vec3,
        accel_norm: float,
        mag: Vec3 | None,
        dt: float,
        motor_input: Vec3 | None,
    ) -> AttitudeEstimate:
        """gyro has the configured bias removed; accel_norm is 0 when the accelerometer
        must not be used for correction (free fall or gated)."""
