"""The companion's one set of estimator settings: what it flies with and what every
benchmark and replay reports (issue 21: no per-dataset presets).

Each estimator's own Params class keeps the report's parameters as its defaults (the
library as the report describes it); ``SETTINGS`` holds, typed and validated by those
classes, what the companion uses instead, and why, measured:

- cf1, cf2, kinematic_kf, static_kf: in flight this vehicle's accelerometer sees little
  of the tilt while it accelerates (thrust along body z, the horizontal specific force
  is only drag), so with the gyro bias calibrated at rest (19.2) each leans on the gyro
  for tens of seconds. Tilt RMSE on the seed sensors, 60 s survey of bench/flights.py
  (seed 0, truth-flown), report defaults -> these: cf1 5.26 -> 1.36 deg, cf2 5.87 ->
  1.41, kinematic_kf 5.76 -> 1.61, static_kf 5.75 -> 1.27 (0.70 on the modern sensors;
  its yaw measurement variance mattered most). With GPS the gravity reference is
  corrected by the vehicle's acceleration (base.py), which these settings keep.
- ekf: see EKF below.

Start-up (companion/estimation.py) adds what it measured: the gyro's rest variance, and
for the EKF the bias variance left by the rest calibration (or none, when the start
was not at rest). Nothing here is chosen from a dataset's name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from companion.attitude.base import CommonParams
from companion.attitude.cf1 import Cf1Params
from companion.attitude.cf2 import Cf2Params
from companion.attitude.ekf import EkfParams
from companion.attitude.ins import InsParams
from companion.attitude.kinematic_kf import KinematicKfParams
from companion.attitude.static_kf import StaticKfParams

# The default estimator of the companion, of quad-logs replay, quad-sitl and the
# benchmarks: written here once (companion.attitude re-exports it). "ins", the EKF with
# the velocity in its state (ins.py): without GPS it is the EKF, bit for bit in its
# attitude (BROAD 1.28 deg total against VQF's 1.29; the real PX4 flight, which has no
# GPS fix, 1.83 deg tilt, VQF 1.81), and with GPS its tilt comes through the velocity,
# where the EKF's gravity reference needed the GPS acceleration differenced: on the real
# qdr paths (degraded RTK GPS, bench/real_flights.py) 0.56 deg after alignment against
# the EKF's 5.4-9.3 (2026-12-17 at 87f1104, on replay's heading-free tilt; 1.00 on the
# older measure, which counted heading errors as tilt);
# quad-sitl run's default survey 0.25/0.25/0.42 deg roll/pitch/yaw (2026-12-16;
# docs/COMPANION.md has the table). The EKF was the default before
# (survey 0.17/0.29/0.23 deg), cf1 before it (0.62/0.52/1.36). It was held back for a day
# by the suite's --speed 30 flight, which landed hard: that was the simulator flying 40 ms
# on stale commands whenever it fell behind real time, with either estimator (sim/link.py).
DEFAULT_ESTIMATOR = "ins"

# The EKF: one setting for flight and for an IMU moved by hand, where there were two
# (the flight defaults and the "handheld" preset chosen on BROAD trial 10). What decides
# between them is measured at run time: the adaptive accelerometer R (the innovations'
# low-frequency power: a drag-dominated flight without GPS gets the gyro, a GPS-aided
# flight or a hand at rest the accelerometer). From the preset, the physics that holds
# for both: the accelerometer low-passed in the gyro's frame (2 s, as VQF; the vehicle's
# own zero-mean accelerations average out without lagging the rotation), the gyro bias
# learnt in motion once the tilt is known (bounded by bias_limit_rad_s; the GPS-aided
# reference keeps turns from being learnt as bias), and a looser attitude walk (1e-6).
# Measured (bench/estimators.py, BROAD's metric, mean total over the six trials): flight
# EKF 23.3 deg, preset 1.43, this 1.31 (VQF 1.29; per trial 0.82-1.21x VQF); simulated
# flights, tilt RMSE: seed aggressive 1.46 -> 1.36 deg, modern survey 0.28 -> 0.28. The
# initial bias variance is set at start-up (calibrated at rest or not).
# The adaptive R follows the innovations' power over 1 s (accel_adaptive_tau_s; was 2 s):
# a hand's or a vehicle's manoeuvre reverses within about a second, and over 2 s the R
# kept the weight of the last one for the next. Measured 2026-12-17 (bench/estimators.py,
# the same run of each): BROAD mean total 1.312 -> 1.281 deg (VQF 1.287), worst trial
# 1.21 -> 1.18x VQF (fast translation), trial 10 (slow translation) 0.97 -> 1.00x;
# simulated flights, tilt: seed survey 1.137 -> 1.114, seed aggressive 1.302 -> 1.263,
# modern survey 0.324 -> 0.325, modern aggressive 0.259 -> 0.246; the PX4 flight and the
# qdr paths unchanged (1.72, 1.00 on replay's tilt of then). Shorter still trades one
# kind of motion for another (0.5 s: BROAD 1.249, but slow translation 1.04x), so it was
# left at 1 s.
# Not calibrated (a start in motion): the residual switch-on bias of a gyro calibrated
# once (in the factory or a stored calibration), (2.5 deg/s)^2, ArduPilot EKF2/EKF3's
# InitialGyroBiasUncertainty, where the report's 6 deg/s (EkfParams' (0.1 rad/s)^2, as
# PX4's EKF2_GBIAS_INIT) is a raw gyro never calibrated. The qdr Xsens (factory
# calibrated) measures 0.5-0.8 deg/s per axis (../shared/data/real/README.md); with
# 0.1 rad/s the filter spent the first 10 s of each qdr path trading tilt and heading
# errors for bias (bias z out to -3 deg/s, heading 12 deg off on path 2): tilt 1.36 deg
# mean after alignment, with this 1.14 (bench/real_flights.py, 2026-12-17).
UNCALIBRATED_BIAS_VAR = math.radians(2.5) ** 2
EKF = EkfParams(accel_lowpass_tau_s=2.0, bias_from_accel_in_motion=True, attitude_psd=1e-6,
                accel_adaptive_tau_s=1.0, initial_bias_var=UNCALIBRATED_BIAS_VAR)  # fmt: skip

# Gyro bias variance after a rest calibration: (0.5 deg/s)^2 (the 2 s mean's own error
# is 0.004 deg/s; the rest is temperature drift). With the uncalibrated (0.1 rad/s)^2
# and the bias not learnt in motion, the closed-loop hover of
# tests/flight/test_control_flight.py oscillated to 17.7 deg; with this, 0.04 deg.
CALIBRATED_BIAS_VAR = math.radians(0.5) ** 2


@dataclass(frozen=True)
class EstimatorSettings:
    """One Params per estimator (each validates itself)."""

    cf1: Cf1Params = field(default_factory=lambda: Cf1Params(tau_s=20.0))
    cf2: Cf2Params = field(default_factory=lambda: Cf2Params(kp=0.05, ki=0.001))
    kinematic_kf: KinematicKfParams = field(
        default_factory=lambda: KinematicKfParams(
            accel_var=(0.1, 0.1, 0.1), tilt_noise_var_per_s=2e-7
        )
    )
    static_kf: StaticKfParams = field(
        default_factory=lambda: StaticKfParams(
            angle_var=(2.7, 2.7, 0.1), angle_psd=1e-8, bias_psd=1e-10
        )
    )
    ekf: EkfParams = field(default_factory=lambda: EKF)
    ins: InsParams = field(
        default_factory=lambda: InsParams(**{f.name: getattr(EKF, f.name) for f in fields(EKF)})
    )  # the ekf's, and its own

    def params(self, name: str, **overrides: object) -> CommonParams:
        """The settings of estimator ``name`` with overrides (ValueError: unknown name or
        parameter, or an invalid value)."""
        names = [f.name for f in fields(self)]
        if name not in names:
            raise ValueError(f"unknown estimator {name!r}; valid: {sorted(names)}")
        base = getattr(self, name)
        valid = {f.name for f in fields(base)}
        unknown = sorted(set(overrides) - valid)
        if unknown:
            raise ValueError(f"{name}: unknown parameter(s) {unknown}; valid: {sorted(valid)}")
        return replace(base, **overrides)

    def changed(self, name: str) -> dict:
        """The fields of ``name`` that differ from its Params class's defaults (the report's)."""
        p = getattr(self, name)
        default = type(p)()
        return {f.name: getattr(p, f.name) for f in fields(p)
                if getattr(p, f.name) != getattr(default, f.name)}  # fmt: skip


SETTINGS = EstimatorSettings()
