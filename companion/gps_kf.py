"""GPS position Kalman filter: predict at the IMU rate, correct at the GPS rate.

The report designs this filter (23.3, 23.4, chapter 9) but never built it: per horizontal
axis the state is [position, velocity] in NED, the model x'' = -(beta/m) x' + U/m, the
measurement noise R from the receiver's position and velocity variances (23.1, 23.2), and
"more predict stages ... corrected every n cycles by a correction from the GPS module"
(chapter 9). This module builds it, with what a flight needs besides:

State (11), NED about a fixed origin (home):
    0-2   position north, east, down (m)
    3-5   velocity north, east, down (m/s)
    6-8   acceleration bias (m/s^2), the error of the predicted acceleration. Inertial
          mechanisation: in the body frame (FRD), the accelerometer's bias together
          with the slowly varying tilt error of the attitude estimate (1 degree of tilt
          is 0.17 m/s^2), both of which turn with the vehicle; a bias held in NED
          would be wrong by twice its size after a 180-degree turn. Thrust model: in
          NED, where its largest error (the unknown wind in the drag) lives.
    9     barometer bias (m): baro_alt = alt_msl + bias (weather, offset)
    10    ground level (m, down coordinate of the flat ground under the vehicle), which
          turns the sonar's height above ground into a position measurement

Q (documented in GpsKfParams) comes from spectral densities of the acceleration error,
the bias random walks and the ground level. Prediction (``predict``, the continuous
model discretised with scipy: cont2discrete for Phi and Gamma, expm by Van Loan for Q):
    p' = v,  v' = u - B b - (c/m) v,  b' = w_b,  baro bias' = w_baro,  ground' = w_g
with B = R(q) for the body-frame bias (inertial), I for the NED one (thrust), held over
each step (the discretisation is done once for B = I and rotated per step: exact for
constant attitude over the step);
and u, the acceleration in NED, from one of two mechanisations (params.prediction):
    "inertial": u = R(q) f_body + g e_down, the accelerometer's specific force rotated
                into NED by the attitude estimate, c = 0;
    "thrust":   u = R(q) (0, 0, -T/m) + g e_down with T the total rotor thrust, and the
                translational damping c = beta of (23.3), (23.4): (3.9)-(3.11) in NED.
                The report writes (3.9)-(3.11) with z up and the thrust along +z; in NED
                with FRD the thrust acts along -z_body, hence the signs here. It
                knows nothing of the ground, so predict() takes ``landed``.
bench/gps_kf.py compares the two on the same flights; "inertial" is the default because
it wins there (survey in a breeze, 3 seeds, modern hardware: horizontal RMSE 0.55 m
against 0.65 m, velocity 0.057 m/s against 0.098 m/s, 10 s outage 2.4 m against 3.1 m):
the thrust model does not know the wind. Cost: predict about 15 us, update_gps about
0.3 ms (bench/gps_kf.py measures it).

Corrections:
    ``update_gps``    horizontal position (lat/lon -> NED by core.geodesy), horizontal
                      velocity from speed and course over ground ((3.26) with the signs of
                      docs/SEED_NOTES.md), vertical position and, if given, vertical velocity;
                      R from the receiver profile ((23.1), (23.2) for the seed receiver),
                      scaled up when the fix reports a worse eph/epv than the profile.
    ``update_baro``   altitude through the barometer bias.
    ``update_sonar``  height above ground below the sonar's ceiling (tilt-corrected), with
                      a noise that grows toward the ceiling so that the hand-over to
                      barometer and GPS is smooth; the barometer bias and ground level
                      are learned while the sonar sees the ground, so nothing jumps when
                      it stops.

Every correction is gated by the chi-square test of its innovation (probability
``gate_probability``): a GPS glitch is rejected. If a measurement is rejected without
a break for ``reset_after_s``, the filter concludes that it is the filter that is
wrong and resets those states to the measurement (clean recovery). Without GPS the
filter dead-reckons and its covariance grows; ``position_valid`` turns false when the
1-sigma horizontal error sqrt(P_nn + P_ee) passes ``position_valid_limit_m``.

The origin is set once, from the mean of the first ``origin_fixes`` good fixes (or by
``set_origin``), and never moves.

Bad input never reaches the state: NaN, infinite or malformed numbers, time going
backwards, measurements too far from the filter's time are rejected with a ``Status``
and counted in ``counts``; predict and the update methods never raise on bad data
(constructors raise ValueError on bad parameters, set_origin on a bad or second origin).

Interface in the style of FilterPy: ``predict``, ``update_gps``, ``update_sonar``,
``update_baro``, and ``state`` for a typed snapshot (GpsKfState). Parameters:
``GpsKfParams``, or ``hardware_params("seed" | "modern", **overrides)`` for the two
hardware sets of the simulator's profiles.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from companion.gps_accel import GpsAcceleration
from companion.gps_kf_params import (
    HARDWARE,
    I_BARO,
    I_BIAS,
    I_GROUND,
    I_POS,
    I_VEL,
    MODERN_RECEIVER,
    N_STATES,
    RECEIVERS,
    SEED_RECEIVER,
    GpsKfParams,
    GpsKfState,
    GpsReceiverProfile,
    GpsUpdate,
    Status,
    hardware_params,
)
from core import geodesy

STILL_SPEED_MPS = 0.5  # below this mean ground speed the origin's fixes are one place

__all__ = [
    "HARDWARE",
    "hardware_params",
    "GpsKalmanFilter",
    "GpsKfParams",
    "GpsKfState",
    "GpsReceiverProfile",
    "GpsUpdate",
    "MODERN_RECEIVER",
    "N_STATES",
    "RECEIVERS",
    "SEED_RECEIVER",
    "Status",
]


@dataclass
class _Discrete:
    phi: np.ndarray  # state transition over dt
    gamma: np.ndarray  # zero-order-hold input matrix over dt
    q: np.ndarray  # process noise covariance over dt


class GpsKalmanFilter:
    """The GPS/INS position filter. See the module docstring."""

    def __init__(self, *, params: GpsKfParams | None = None) -> None:
        if params is not None and not isinstance(params, GpsKfParams):
            raise ValueError(f"params must be GpsKfParams, got {type(params).__name__}")
        self.params = p = params or GpsKfParams()
        from scipy.stats import chi2  # here: a slow import the CLI need not pay

        self._gate = {dof: float(chi2.ppf(p.gate_probability, dof)) for dof in (1, 2)}
        drag = p.model.linear_drag_nspm if p.prediction == "thrust" else (0.0, 0.0, 0.0)
        self._drag_per_s = tuple(c / p.model.mass_kg for c in drag)  # beta / m (23.3)
        self._cos_max_tilt = math.cos(math.radians(p.sonar_max_tilt_deg))
        self._discrete: dict[int, _Discrete] = {}
        self.reset()

    # ------------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget everything, the origin included."""
        self.x = np.zeros(N_STATES)
        self.P = np.eye(N_STATES)
        self.origin: tuple[float, float, float] | None = None
        self.time_us: int | None = None
        self.counts: Counter[str] = Counter()  # "sensor:status" -> calls
        self._started = False  # the state has been started from a fix
        self._origin_fixes: list[tuple[float, float, float, float]] = []  # lat, lon, alt, speed
        self._last_time: dict[str, int] = {}
        self._rejected_since: dict[str, int] = {}
        self._last_sensor = ""
        self._last_innovation = np.zeros(0)
        self._last_innovation_cov = np.zeros((0, 0))
        # buffered fusion: the recent prediction steps, each [time_us, x, P (after the
        # step, before its corrections), Phi, Gamma u, Q_d, corrections [(H, z, R)]]
        self._history: deque[list] = deque()
        self.events: list[tuple[int, str]] = []  # resets, said once (pop_events)
        self.kinematic = GpsAcceleration()  # the vehicle's acceleration, for the attitude

    @property
    def initialised(self) -> bool:
        """True once the origin is set and the state has started from a fix."""
        return self._started

    @property
    def pos_ned_m(self) -> np.ndarray:
        return self.x[I_POS : I_POS + 3].copy()

    @property
    def vel_ned_mps(self) -> np.ndarray:
        return self.x[I_VEL : I_VEL + 3].copy()

    @property
    def ground_down_m(self) -> float:
        """The ground's level in the filter's NED frame (down, m): the sonar's reference."""
        return float(self.x[I_GROUND])

    @property
    def horizontal_sigma_m(self) -> float:
        """1-sigma horizontal position error the filter claims: sqrt(P_nn + P_ee)."""
        return math.sqrt(self.P[0, 0] + self.P[1, 1])

    @property
    def position_valid(self) -> bool:
        return self._started and self.horizontal_sigma_m <= self.params.position_valid_limit_m

    @property
    def state(self) -> GpsKfState:
        return GpsKfState(
            time_us=self.time_us,
            pos_ned_m=self.pos_ned_m,
            vel_ned_mps=self.vel_ned_mps,
            accel_bias_mps2=self.x[I_BIAS : I_BIAS + 3].copy(),
            baro_bias_m=float(self.x[I_BARO]),
            height_above_ground_m=float(self.x[I_GROUND] - self.x[2]),
            covariance=self.P.copy(),
            horizontal_sigma_m=self.horizontal_sigma_m,
            position_valid=self.position_valid,
            origin=self.origin,
            last_sensor=self._last_sensor,
            last_innovation=self._last_innovation.copy(),
            last_innovation_cov=self._last_innovation_cov.copy(),
        )

    def position_geodetic(self) -> tuple[float, float, float]:
        """The estimate as (lat_deg, lon_deg, alt_msl_m); ValueError before the start."""
        if not self._started:
            raise ValueError("position_geodetic: the filter has not started (no origin yet)")
        north, east, down = self.x[:3]
        return geodesy.ned2geodetic(north, east, down, *self.origin)

    def reset_horizontal_velocity(self, time_us: int, vel_ne_mps, sigma_mps: float,
                                  why: str) -> bool:  # fmt: skip
        """Set the horizontal velocity from a measurement and start the acceleration bias
        afresh: after the attitude's heading was turned, the velocity had been propagated
        with the accelerometer turned the wrong way, and the bias had learnt it (in a
        lively start the GPS velocity was then gated for reset_after_s). Said in
        ``events``; False (nothing changed) before the filter has started or on bad input."""
        vel = _vec3((*vel_ne_mps, 0.0)) if len(vel_ne_mps) == 2 else None
        if not self._started or vel is None or not (_is_number(sigma_mps) and sigma_mps > 0):
            return False
        bias_var = self.params.accel_bias_sigma0_mps2**2
        for idx, value, var in ((I_VEL, vel[0], sigma_mps**2), (I_VEL + 1, vel[1], sigma_mps**2),
                                *((I_BIAS + k, 0.0, bias_var) for k in range(3))):  # fmt: skip
            self.x[idx] = value
            self.P[idx, :] = 0.0
            self.P[:, idx] = 0.0
            self.P[idx, idx] = var
        self._history.clear()  # the past no longer leads to this state
        self._rejected_since.pop("gps_velocity", None)
        self.events.append((int(time_us), f"position filter velocity reset: {why}"))
        return True

    def set_origin(self, lat_deg: float, lon_deg: float, alt_msl_m: float) -> None:
        """Fix the origin explicitly (e.g. a stored home) before the first fix arrives.

        The state then starts from the first good fix. Raises ValueError if the origin
        is already set (it never moves) or the point is not a valid position.
        """
        if self.origin is not None:
            raise ValueError(f"the origin is already set to {self.origin}; it never moves")
        geodesy.geodetic2ecef(lat_deg, lon_deg, alt_msl_m)  # validates, raises ValueError
        self.origin = (float(lat_deg), float(lon_deg), float(alt_msl_m))
        self._origin_fixes = []

    # ------------------------------------------------------------------- prediction
    def _model(self, dt_us: int) -> _Discrete:
        """Phi, Gamma (zero-order hold on u) and Q_d for a step of dt_us, cached."""
        cached = self._discrete.get(dt_us)
        if cached is not None:
            return cached
        p = self.params
        dt = dt_us * 1e-6
        a = np.zeros((N_STATES, N_STATES))
        a[I_POS : I_POS + 3, I_VEL : I_VEL + 3] = np.eye(3)  # p' = v
        a[I_VEL : I_VEL + 3, I_VEL : I_VEL + 3] = -np.diag(self._drag_per_s)  # -(beta/m) v (23.3)
        a[I_VEL : I_VEL + 3, I_BIAS : I_BIAS + 3] = -np.eye(3)  # v' = u - b
        b = np.zeros((N_STATES, 3))
        b[I_VEL : I_VEL + 3, :] = np.eye(3)  # U/m of (23.3), (23.4): here an acceleration
        q_c = np.diag(
            [0.0] * 3
            + [p.accel_psd_m2_s3] * 3
            + [p.accel_bias_psd_m2_s5] * 3
            + [p.baro_bias_psd_m2_s, p.ground_psd_m2_s]
        )
        from scipy.signal import cont2discrete  # here: a slow import the CLI need not pay

        phi, gamma, *_ = cont2discrete(
            (a, b, np.eye(N_STATES), np.zeros((N_STATES, 3))), dt, method="zoh"
        )
        # Van Loan (1978): expm([[-A, Qc], [0, A^T]] dt) = [[., Phi^-1 Q_d], [0, Phi^T]]
        van_loan = np.zeros((2 * N_STATES, 2 * N_STATES))
        van_loan[:N_STATES, :N_STATES] = -a
        van_loan[:N_STATES, N_STATES:] = q_c
        van_loan[N_STATES:, N_STATES:] = a.T
        q_d = phi @ expm(van_loan * dt)[:N_STATES, N_STATES:]
        model = _Discrete(phi=phi, gamma=gamma, q=0.5 * (q_d + q_d.T))
        if len(self._discrete) >= 64:  # irregular steps: keep the cache small
            self._discrete.clear()
        self._discrete[dt_us] = model
        return model

    def predict(
        self,
        *,
        time_us: int,
        quat_wxyz,
        accel_body_mps2=None,
        thrust_n: float | None = None,
        landed: bool = False,
    ) -> Status:
        """Propagate the state to ``time_us`` (integer microseconds).

        ``quat_wxyz``: the attitude estimate, body FRD -> NED. ``accel_body_mps2``: the
        accelerometer's specific force (FRD, about (0, 0, -9.81) at rest), needed by the
        inertial mechanisation; ``thrust_n``: the total rotor thrust, needed by the
        thrust model. ``landed``: the vehicle stands on the ground; the thrust model
        knows nothing of the ground's reaction, so it then predicts no acceleration
        (the accelerometer feels the ground, so the inertial mechanisation ignores it).
        Bad input is rejected with the state untouched and the clock not advanced, so
        that the next good sample covers the interval.
        """
        status = self._predict(time_us, quat_wxyz, accel_body_mps2, thrust_n, landed)
        self.counts[f"predict:{status.value}"] += 1
        return status

    def _predict(self, time_us, quat_wxyz, accel_body_mps2, thrust_n, landed) -> Status:
        if not _is_time(time_us) or not isinstance(landed, bool):
            return Status.INVALID
        if self.time_us is None:
            self.time_us = int(time_us)
            return Status.STARTED
        dt_us = int(time_us) - self.time_us
        if dt_us <= 0:
            return Status.OUT_OF_ORDER
        quat = _unit_quat(quat_wxyz)
        if quat is None:
            return Status.INVALID
        w, qx, qy, qz = quat
        # R(q), body FRD -> NED (docs/ARCHITECTURE.md), row by row
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - w * qz), 2 * (qx * qz + w * qy)
        r10, r11, r12 = 2 * (qx * qy + w * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - w * qx)
        r20, r21, r22 = 2 * (qx * qz - w * qy), 2 * (qy * qz + w * qx), 1 - 2 * (qx * qx + qy * qy)
        g = self.params.g_mps2
        inertial = self.params.prediction == "inertial"
        if inertial:
            f = _vec3(accel_body_mps2)
            if f is None:
                return Status.INVALID
            fx, fy, fz = f
            # inertial mechanisation: u = R(q) f_body + g e_down
            u = (
                r00 * fx + r01 * fy + r02 * fz,
                r10 * fx + r11 * fy + r12 * fz,
                r20 * fx + r21 * fy + r22 * fz + g,
            )
        else:
            if not (_is_number(thrust_n) and thrust_n >= 0.0):
                return Status.INVALID
            if landed:
                u = (0.0, 0.0, 0.0)  # the ground holds the vehicle, whatever the rotors do
            else:
                # (3.9)-(3.11) in NED: thrust T along -z_body, u = R(q) (0, 0, -T/m) + g
                t_per_m = float(thrust_n) / self.params.model.mass_kg
                u = (-r02 * t_per_m, -r12 * t_per_m, -r22 * t_per_m + g)  # (3.10), (3.11), (3.9)
        if not self._started:
            self.time_us = int(time_us)
            return Status.NO_ORIGIN
        model = self._model(dt_us)
        phi, q_d = model.phi, model.q
        if inertial:
            # the bias is in the body frame: its coupling into p and v turns with R(q)
            r = np.array(((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)))
            phi, q_d = phi.copy(), q_d.copy()
            phi[:6, I_BIAS : I_BIAS + 3] = model.phi[:6, I_BIAS : I_BIAS + 3] @ r
            q_d[:6, I_BIAS : I_BIAS + 3] = model.q[:6, I_BIAS : I_BIAS + 3] @ r
            q_d[I_BIAS : I_BIAS + 3, :6] = q_d[:6, I_BIAS : I_BIAS + 3].T
        coasting = dt_us > self.params.max_predict_dt_s * 1e6
        if coasting:
            # A gap in the IMU stream: constant velocity across it (u = B b, so that
            # u - B b = 0) with the full process noise, rather than hold one sample's
            # acceleration for seconds.
            bias = self.x[I_BIAS : I_BIAS + 3]
            u = tuple(r @ bias) if inertial else tuple(bias)
        gu = model.gamma @ np.array(u)
        self.x = phi @ self.x + gu  # x = Phi x + Gamma u
        self.P = phi @ self.P @ phi.T + q_d  # P = Phi P Phi^T + Q
        self.time_us = int(time_us)
        self.kinematic.record_yaw(self.time_us, math.atan2(r10, r00))
        hist = self._history
        hist.append([self.time_us, self.x.copy(), self.P.copy(), phi, gu, q_d, []])
        keep_us = (self.params.gps_delay_s + self.params.history_margin_s) * 1e6
        while len(hist) > 1 and hist[1][0] <= self.time_us - keep_us:
            hist.popleft()
        return Status.COASTED if coasting else Status.ACCEPTED

    def pop_events(self) -> list[tuple[int, str]]:
        """What the filter did that the crew should hear (resets), oldest first, once."""
        out, self.events = self.events, []
        return out

    # ------------------------------------------------------------------ corrections
    def _correct(
        self,
        sensor: str,
        h: np.ndarray,
        z: np.ndarray,
        r: np.ndarray,
        time_us: int,
        reset_states: tuple[int, ...],
        *,
        measured_us: int | None = None,
    ) -> Status:
        """Gated Kalman update (Joseph form) with z = H x + v, v ~ N(0, R).

        ``measured_us`` earlier than the filter's time (a receiver's delay): the update is
        made on the state of that time, kept in the history of prediction steps, and the
        steps since (with the corrections made on them) are run again (EKF2's delayed
        fusion, done by replay). On a persistent rejection (longer than reset_after_s)
        the filter, not the sensor, is taken to be wrong: ``reset_states`` (one per row
        of z) are solved from the measurement, the others held, and given the
        measurement's variance; the reset is said in ``events``.
        """
        at = self._history_index(measured_us)
        if at is not None:
            entry = self._history[at]
            x, cov = self._replay(at)
        else:
            x, cov = self.x, self.P
        y = z - h @ x  # innovation
        s = h @ cov @ h.T + r  # innovation covariance S = H P H^T + R
        self._last_sensor, self._last_innovation, self._last_innovation_cov = sensor, y, s
        try:
            d2 = float(y @ np.linalg.solve(s, y))  # Mahalanobis^2, chi-square, len(z) dof
        except np.linalg.LinAlgError:
            return Status.NUMERICAL
        if not math.isfinite(d2):
            return Status.NUMERICAL
        if d2 > self._gate[len(z)]:
            since = self._rejected_since.setdefault(sensor, time_us)
            if time_us - since < self.params.reset_after_s * 1e6:
                return Status.GATED
            self._reset_to(h, z, r, reset_states)
            self._history.clear()  # the past no longer leads to this state
            self._rejected_since.pop(sensor, None)
            gone_s = (time_us - since) * 1e-6
            say = f"position filter reset: {sensor} rejected for {gone_s:.1f} s, set from it"
            self.events.append((int(time_us), say))
            return Status.RESET
        self._rejected_since.pop(sensor, None)
        updated = _kalman_update(x, cov, h, y, s, r)
        if updated is None:
            return Status.NUMERICAL
        if at is None:
            self.x, self.P = updated
            if self._history:
                self._history[-1][6].append((h, z, r))
            return Status.ACCEPTED
        entry[6].append((h, z, r))
        self.x, self.P = self._replay(at, start=updated)
        return Status.ACCEPTED

    def _history_index(self, measured_us: int | None) -> int | None:
        """The history entry whose time is the last at or before measured_us; None when
        the measurement is not older than the newest step (fuse on the present state)."""
        hist = self._history
        if measured_us is None or not hist or measured_us >= hist[-1][0]:
            return None
        for i in range(len(hist) - 1, -1, -1):
            if hist[i][0] <= measured_us:
                return i
        return 0  # older than the history: the oldest state kept

    def _replay(self, at: int, *, start=None):
        """The state at entry ``at`` with its corrections (start=None), or from ``start``
        (that state already corrected), run forward through the later entries."""
        hist = self._history
        if start is None:
            x, cov = hist[at][1], hist[at][2]
            for h, z, r in hist[at][6]:
                x, cov = _kalman_update(x, cov, h, z - h @ x, h @ cov @ h.T + r, r) or (x, cov)
            return x, cov
        x, cov = start
        for j in range(at + 1, len(hist)):
            _, _, _, phi, gu, q_d, corrections = hist[j]
            x = phi @ x + gu
            cov = phi @ cov @ phi.T + q_d
            hist[j][1], hist[j][2] = x.copy(), cov.copy()
            for h, z, r in corrections:
                x, cov = _kalman_update(x, cov, h, z - h @ x, h @ cov @ h.T + r, r) or (x, cov)
        return x, cov

    def _correct_direct(
        self, sensor: str, indices: tuple[int, ...], z, variances, time_us: int,
        measured_us: int | None = None,
    ) -> Status:  # fmt: skip
        """_correct for a measurement of the states ``indices`` themselves, R diagonal."""
        h = np.zeros((len(indices), N_STATES))
        h[np.arange(len(indices)), indices] = 1.0
        return self._correct(
            sensor, h, np.asarray(z, dtype=float), np.diag(variances), time_us, indices,
            measured_us=measured_us,
        )  # fmt: skip

    def _reset_to(
        self, h: np.ndarray, z: np.ndarray, r: np.ndarray, reset_states: tuple[int, ...]
    ) -> None:
        """Solve row i of z = H x for state reset_states[i]; forget its correlations."""
        for row, idx in enumerate(reset_states):
            others = h[row] @ self.x - h[row, idx] * self.x[idx]
            self.x[idx] = (z[row] - others) / h[row, idx]
            self.P[idx, :] = 0.0
            self.P[:, idx] = 0.0
            self.P[idx, idx] = r[row, row] / h[row, idx] ** 2

    def _check_time(self, sensor: str, time_us) -> Status | None:
        """None if time_us is usable for this sensor, else the rejection."""
        if not _is_time(time_us):
            return Status.INVALID
        last = self._last_time.get(sensor)
        if last is not None and time_us <= last:
            return Status.OUT_OF_ORDER
        lag_us = self.params.max_measurement_lag_s * 1e6
        if self.time_us is not None and abs(int(time_us) - self.time_us) > lag_us:
            return Status.STALE
        return None

    def update_gps(
        self,
        *,
        time_us: int,
        fix_type: int,
        lat_deg: float,
        lon_deg: float,
        alt_msl_m: float,
        speed_mps: float,
        course_deg: float,
        vel_down_mps: float | None = None,
        eph_m: float | None = None,
        epv_m: float | None = None,
        satellites: int | None = None,
        speed_acc_mps: float | None = None,
    ) -> GpsUpdate:
        """Correct with one GPS fix: horizontal position (lat/lon), speed and course over
        ground, altitude, and the vertical velocity if the receiver gives one.

        Until the origin is set, good fixes (3-D, eph <= origin_max_eph_m, enough
        satellites) are collected for it; the state starts from the last of them.
        fix_type < 3 is rejected as NO_FIX and the filter dead-reckons.
        """
        result = self._update_gps(
            time_us, fix_type, lat_deg, lon_deg, alt_msl_m, speed_mps, course_deg,
            vel_down_mps, eph_m, epv_m, satellites, speed_acc_mps,
        )  # fmt: skip
        self.counts[f"gps_position:{result.position.value}"] += 1
        self.counts[f"gps_velocity:{result.velocity.value}"] += 1
        self.counts[f"gps_altitude:{result.altitude.value}"] += 1
        return result

    def _update_gps(
        self, time_us, fix_type, lat_deg, lon_deg, alt_msl_m, speed_mps, course_deg,
        vel_down_mps, eph_m, epv_m, satellites, speed_acc_mps,
    ) -> GpsUpdate:  # fmt: skip
        def every(status: Status) -> GpsUpdate:
            return GpsUpdate(status, status, status)

        rejected = self._check_time("gps", time_us)
        if rejected is not None:
            return every(rejected)
        numbers = (fix_type, lat_deg, lon_deg, alt_msl_m, speed_mps, course_deg)
        optional = (vel_down_mps, eph_m, epv_m, satellites, speed_acc_mps)
        if not all(_is_number(v) for v in numbers):
            return every(Status.INVALID)
        if not all(v is None or _is_number(v) for v in optional):
            return every(Status.INVALID)
        if abs(lat_deg) > 90.0 or speed_mps < 0.0:
            return every(Status.INVALID)
        self._last_time["gps"] = int(time_us)
        if fix_type < 3:
            return every(Status.NO_FIX)
        p = self.params
        if not self._started:
            good = (eph_m is None or eph_m <= p.origin_max_eph_m) and (
                satellites is None or satellites >= p.origin_min_satellites
            )
            if not good:
                return every(Status.ORIGIN_PENDING)
            if self.origin is None:
                fix = (float(lat_deg), float(lon_deg), float(alt_msl_m), float(speed_mps))
                self._origin_fixes.append(fix)
                if len(self._origin_fixes) < p.origin_fixes:
                    return every(Status.ORIGIN_PENDING)
                self.origin = _mean_geodetic([f[:3] for f in self._origin_fixes])
            self._start(
                lat_deg, lon_deg, alt_msl_m, speed_mps, course_deg, vel_down_mps, eph_m, epv_m
            )
            return every(Status.INITIALISED)

        north, east, down = geodesy.geodetic2ned(lat_deg, lon_deg, alt_msl_m, *self.origin)
        vel_n, vel_e, _ = geodesy.speed_course2ned(speed_mps, course_deg)  # (3.26) fixed
        pos_var, vel_var = self._receiver_variances(eph_m, epv_m, speed_acc_mps)
        t = int(time_us)
        m = t - round(p.gps_delay_s * 1e6)  # when the receiver measured it
        velocity = self._correct_direct(
            "gps_velocity", (3, 4), (vel_n, vel_e), vel_var[:2], t, measured_us=m
        )
        if vel_down_mps is not None:
            self._correct_direct(
                "gps_vel_down", (5,), (float(vel_down_mps),), vel_var[2:], t, measured_us=m
            )
        if velocity.accepted:  # a gated glitch does not reach the attitude either
            vd = 0.0 if vel_down_mps is None else float(vel_down_mps)
            self.kinematic.add_velocity(m, (vel_n, vel_e, vd))
        position = self._correct_direct(
            "gps_position", (0, 1), (north, east), pos_var[:2], t, measured_us=m
        )
        altitude = self._correct_direct("gps_altitude", (2,), (down,), pos_var[2:], t,
                                        measured_us=m)  # fmt: skip
        return GpsUpdate(position, velocity, altitude)

    def kinematic_accel_ned(self) -> tuple[float, float, float] | None:
        """The vehicle's acceleration (m/s^2, NED) now, from the accepted GPS velocities
        (companion.gps_accel), or None without recent fixes."""
        if self.time_us is None or not self.kinematic._yaws:
            return None
        return self.kinematic.accel_ned(self.time_us, self.kinematic._yaws[-1][1])

    def _receiver_variances(
        self, eph_m, epv_m, speed_acc_mps=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """R from what the receiver reports, as EKF2 does: eph^2 per horizontal axis,
        epv^2 vertical, speed_acc^2 per velocity axis, each at least its floor
        (gps_pos_floor_m, gps_vel_floor_mps: a receiver's own figure is optimistic
        near zero). eph is sqrt(var_n + var_e) (as the profile defines it), so eph^2 per
        axis is twice the white variance: room for the error's correlation over
        seconds, which a filter that takes it as white would follow (measured on
        bench/gps_kf.py, modern: ratio 0.38 with eph^2 / 2, 0.34 with this; 0.36 before).
        A figure not reported: the receiver profile's (23.1, 23.2)."""
        p = self.params
        receiver = p.receiver
        pos_var = np.array(receiver.pos_var_ned_m2, dtype=float)
        vel_var = np.array(receiver.vel_var_ned_m2s2, dtype=float)
        floor_p2, floor_v2 = p.gps_pos_floor_m**2, p.gps_vel_floor_mps**2
        if eph_m is not None and eph_m > 0:
            pos_var[:2] = max(eph_m * eph_m, floor_p2)
        if epv_m is not None and epv_m > 0:
            pos_var[2] = max(epv_m * epv_m, floor_p2)
        if speed_acc_mps is not None and speed_acc_mps > 0:
            vel_var[:] = max(speed_acc_mps * speed_acc_mps, floor_v2)
            vel_var[2] *= 1.5**2  # vertical velocity: about 1.5 times worse
        return pos_var, vel_var

    def _start(
        self, lat_deg, lon_deg, alt_msl_m, speed_mps, course_deg, vel_down_mps, eph_m, epv_m
    ) -> None:
        """Start the state from a fix: position and velocity from it, biases unknown."""
        p = self.params
        north, east, down = geodesy.geodetic2ned(lat_deg, lon_deg, alt_msl_m, *self.origin)
        vel_n, vel_e, _ = geodesy.speed_course2ned(speed_mps, course_deg)
        pos_var, vel_var = self._receiver_variances(eph_m, epv_m)
        self.x = np.zeros(N_STATES)
        self.x[:3] = (north, east, down)
        self.x[3:6] = (vel_n, vel_e, 0.0 if vel_down_mps is None else float(vel_down_mps))
        self.x[I_GROUND] = down  # the ground is near where the vehicle starts...
        fixes = self._origin_fixes
        still = len(fixes) > 1 and float(np.mean([f[3] for f in fixes])) < STILL_SPEED_MPS
        if still:
            # The vehicle stood (or climbed) in one place while the origin's fixes came
            # in: start the horizontal position at their mean, with R / N.
            lats, lons, alts, _ = (np.array(v) for v in zip(*fixes, strict=True))
            ned = geodesy.geodetic2ned(lats, lons, alts, *self.origin)
            self.x[:2] = (float(np.mean(ned[0])), float(np.mean(ned[1])))
            pos_var[:2] /= len(fixes)
        variances = np.concatenate(
            [
                pos_var,
                vel_var[:2],
                [vel_var[2] if vel_down_mps is not None else p.vel_down_sigma0_mps**2],
                [p.accel_bias_sigma0_mps2**2] * 3,
                [p.baro_bias_sigma0_m**2],
                [pos_var[2] + p.ground_sigma0_m**2],  # ...give or take ground_sigma0_m
            ]
        )
        self.P = np.diag(variances)
        self.P[2, I_GROUND] = self.P[I_GROUND, 2] = pos_var[2]
        self._origin_fixes = []
        self._started = True

    def update_baro(self, *, time_us: int, baro_alt_m: float) -> Status:
        """Correct with a barometric altitude (m): baro - alt0 = -down + bias."""
        status = self._update_baro(time_us, baro_alt_m)
        self.counts[f"baro:{status.value}"] += 1
        return status

    def _update_baro(self, time_us, baro_alt_m) -> Status:
        rejected = self._check_time("baro", time_us)
        if rejected is not None:
            return rejected
        if not _is_number(baro_alt_m):
            return Status.INVALID
        self._last_time["baro"] = int(time_us)
        if not self._started:
            return Status.NO_ORIGIN
        h = np.zeros((1, N_STATES))
        h[0, 2], h[0, I_BARO] = -1.0, 1.0
        z = np.array([float(baro_alt_m) - self.origin[2]])
        r = np.array([[self.params.baro_sigma_m**2]])
        return self._correct("baro", h, z, r, int(time_us), reset_states=(I_BARO,))

    def update_sonar(self, *, time_us: int, range_m: float | None, quat_wxyz) -> Status:
        """Correct with a downward sonar range (m, along body z), tilt-corrected by the
        attitude: range cos(roll) cos(pitch) - sonar_offset_m = ground - down.

        None, NaN, readings outside [sonar_min_m, sonar_ceiling_m] and tilts beyond
        sonar_max_tilt_deg are rejected.
        """
        status = self._update_sonar(time_us, range_m, quat_wxyz)
        self.counts[f"sonar:{status.value}"] += 1
        return status

    def _update_sonar(self, time_us, range_m, quat_wxyz) -> Status:
        rejected = self._check_time("sonar", time_us)
        if rejected is not None:
            return rejected
        if range_m is None or not _is_number(range_m):
            return Status.INVALID
        quat = _unit_quat(quat_wxyz)
        if quat is None:
            return Status.INVALID
        self._last_time["sonar"] = int(time_us)
        p = self.params
        _, qx, qy, _ = quat
        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # body z . down = cos(roll) cos(pitch)
        if not p.sonar_min_m <= range_m <= p.sonar_ceiling_m or cos_tilt < self._cos_max_tilt:
            return Status.OUT_OF_RANGE
        if not self._started:
            return Status.NO_ORIGIN
        height_m = float(range_m) * cos_tilt - p.sonar_offset_m
        # the noise grows toward the ceiling: a smooth hand-over to barometer and GPS
        sigma = (
            p.sonar_sigma_m
            + (p.sonar_sigma_at_ceiling_m - p.sonar_sigma_m) * (range_m / p.sonar_ceiling_m) ** 2
        )
        h = np.zeros((1, N_STATES))
        h[0, I_GROUND], h[0, 2] = 1.0, -1.0  # height above ground = ground - down
        z, r = np.array([height_m]), np.array([[sigma**2]])
        return self._correct("sonar", h, z, r, int(time_us), reset_states=(I_GROUND,))


# ------------------------------------------------------------------------- helpers
def _kalman_update(x, cov, h, y, s, r):
    """x + K y and the Joseph-form P for innovation y with covariance s, or None if the
    result is not finite."""
    k = np.linalg.solve(s, h @ cov).T  # K = P H^T S^-1 (S, P symmetric)
    x_new = x + k @ y  # x = x + K y
    i_kh = np.eye(N_STATES) - k @ h
    p_new = i_kh @ cov @ i_kh.T + k @ r @ k.T  # Joseph: P = (I-KH) P (I-KH)^T + K R K^T
    if not (np.all(np.isfinite(x_new)) and np.all(np.isfinite(p_new))):
        return None
    return x_new, 0.5 * (p_new + p_new.T)


def _is_number(value) -> bool:
    return (
        isinstance(value, int | float | np.floating | np.integer)
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


def _is_time(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 0


def _vec3(value) -> tuple[float, float, float] | None:
    try:
        a, b, c = value
        a, b, c = float(a), float(b), float(c)
    except (TypeError, ValueError):
        return None
    if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
        return a, b, c
    return None


def _unit_quat(value) -> tuple[float, float, float, float] | None:
    try:
        w, x, y, z = value
        w, x, y, z = float(w), float(x), float(y), float(z)
    except (TypeError, ValueError):
        return None
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(norm) and 0.5 < norm < 1.5):
        return None
    return w / norm, x / norm, y / norm, z / norm


def _mean_geodetic(fixes: list[tuple[float, float, float]]) -> tuple[float, float, float]:
    """Mean of a few fixes metres apart, longitudes unwrapped about the first."""
    lats, lons, alts = (np.array(v) for v in zip(*fixes, strict=True))
    lon_ref = lons[0]
    mean_lon = lon_ref + float(np.mean((lons - lon_ref + 180.0) % 360.0 - 180.0))
    return float(np.mean(lats)), (mean_lon + 180.0) % 360.0 - 180.0, float(np.mean(alts))
