"""Attitude estimators of the report, behind one interface (base.AttitudeEstimator).

    from companion.attitude import make_estimator
    est = make_estimator("ekf", accel_var=3e-4)
    out = est.update(gyro_rad_s, accel_mps2, mag, dt_s=0.004)

Names: "cf1" (first-order complementary, 4.2), "cf2" (second-order complementary,
4.8), "static_kf" (steady-state Kalman filter on the vehicle model, 5.2.1), "kinematic_kf"
(gravity-vector Kalman filter, 5.2.3), "ekf" (extended Kalman filter with gyro bias,
5.2.4); and one of ours, "ins" (the ekf with the velocity in its state, aided by GPS
velocity: ins.py).
"""

from __future__ import annotations

from companion.attitude.base import AttitudeEstimate, AttitudeEstimator, CommonParams
from companion.attitude.cf1 import Cf1Params, FirstOrderComplementaryFilter
from companion.attitude.cf2 import Cf2Params, SecondOrderComplementaryFilter
from companion.attitude.ekf import EkfParams, ExtendedKalmanFilter
from companion.attitude.ins import GpsAidedInsEkf, InsParams
from companion.attitude.kinematic_kf import KinematicKalmanFilter, KinematicKfParams
from companion.attitude.settings import DEFAULT_ESTIMATOR, SETTINGS, EstimatorSettings
from companion.attitude.static_kf import StaticKalmanFilter, StaticKfParams

ESTIMATORS: dict[str, type[AttitudeEstimator]] = {
    "cf1": FirstOrderComplementaryFilter,
    "cf2": SecondOrderComplementaryFilter,
    "static_kf": StaticKalmanFilter,
    "kinematic_kf": KinematicKalmanFilter,
    "ekf": ExtendedKalmanFilter,
    "ins": GpsAidedInsEkf,
}


def make_estimator(name: str, **params: object) -> AttitudeEstimator:
    """A new estimator by name, with keyword parameters overriding the defaults of its
    Params dataclass. ValueError for an unknown name or parameter."""
    cls = ESTIMATORS.get(name)
    if cls is None:
        raise ValueError(f"unknown estimator {name!r}; valid: {sorted(ESTIMATORS)}")
    return cls(**params)


__all__ = [
    "DEFAULT_ESTIMATOR",
    "ESTIMATORS",
    "SETTINGS",
    "EstimatorSettings",
    "AttitudeEstimate",
    "AttitudeEstimator",
    "Cf1Params",
    "Cf2Params",
    "CommonParams",
    "EkfParams",
    "ExtendedKalmanFilter",
    "FirstOrderComplementaryFilter",
    "GpsAidedInsEkf",
    "InsParams",
    "KinematicKalmanFilter",
    "KinematicKfParams",
    "SecondOrderComplementaryFilter",
    "StaticKalmanFilter",
    "StaticKfParams",
    "make_estimator",
]
