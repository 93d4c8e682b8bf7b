"""Design tools shared by the controllers: Bryson's rule, the discrete LQR with integral
action and the Butterworth pole constellation (report 7.2, 7.2.2, 18.3).

Everything here runs once, at construction; nothing in the control loop calls it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.linalg import solve_discrete_are


def bryson(max_values: Sequence[float]) -> np.ndarray:
    """(7.2) Q_ii = 1 / (z_i^max)^2 (or R_jj = 1 / (u_j^max)^2) as a diagonal matrix."""
    values = np.asarray(max_values, dtype=float)
    if values.ndim != 1 or not np.all(np.isfinite(values)) or np.any(values <= 0):
        raise ValueError(f"Bryson maxima must be positive and finite, got {list(max_values)}")
    return np.diag(1.0 / values**2)


def augment_integral(
    phi: np.ndarray, gamma: np.ndarray, tracked: int, ts_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """(18.3), (18.4): add z_{k+1} = z_k + Ts x_tracked,k as a last state."""
    n = phi.shape[0]
    c = np.zeros((1, n))
    c[0, tracked] = 1.0
    phi_aug = np.block([[phi, np.zeros((n, 1))], [ts_s * c, np.eye(1)]])
    gamma_aug = np.vstack([gamma, np.zeros((1, gamma.shape[1]))])
    return phi_aug, gamma_aug


def dlqr(phi: np.ndarray, gamma: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Gain K of u = -K x minimising (7.1) over an infinite horizon: P from the discrete
    algebraic Riccati equation, K = (R + G' P G)^-1 G' P Phi."""
    p = solve_discrete_are(phi, gamma, q, r)
    k = np.linalg.solve(r + gamma.T @ p @ gamma, gamma.T @ p @ phi)
    if not np.all(np.isfinite(k)):
        raise ValueError(f"LQR design failed: gain {k}")
    return k


def butterworth_poles(order: int, settle_s: float) -> np.ndarray:
    """Continuous poles of the Butterworth constellation (7.2.2, figure 7.2): `order`
    poles equally spaced on a half circle of radius w_n in the left half plane.

    The radius follows (7.4), T_s2% = 4 / (zeta w_n), with zeta the damping of the least
    damped pair of the constellation, sin(pi / (2 order)) (the report's definition of
    zeta in 7.4 is garbled; this is the usual one)."""
    if order < 1:
        raise ValueError(f"order must be >= 1, got {order}")
    if not (math.isfinite(settle_s) and settle_s > 0):
        raise ValueError(f"settle_s must be positive, got {settle_s}")
    zeta = math.sin(math.pi / (2 * order)) if order > 1 else 1.0
    w_n = 4.0 / (zeta * settle_s)  # (7.4)
    poles = []
    for k in range(1, order // 2 + 1):
        angle = math.pi / 2 + (2 * k - 1) * math.pi / (2 * order)
        pole = w_n * complex(math.cos(angle), math.sin(angle))
        poles += [pole, pole.conjugate()]  # exact conjugate pairs, as place_poles wants
    if order % 2:
        poles.append(complex(-w_n, 0.0))
    return np.array(poles)


def observer_gain(phi: np.ndarray, c: np.ndarray, poles_s: np.ndarray, ts_s: float) -> np.ndarray:
    """Gain L of the current observer x^ = x- + L (y - C x-), x- = Phi x^ + Gamma u, whose
    error e_{k+1} = (Phi - L C Phi) e_k has the poles exp(s Ts) of `poles_s`
    (scipy.signal.place_poles on the dual system, as MatLab's place in 7.2.2)."""
    poles_z = np.exp(np.asarray(poles_s) * ts_s)
    # (Phi - L C Phi)' = Phi' - (C Phi)' L': a state-feedback placement for (Phi', (C Phi)')
    from scipy.signal import place_poles  # here: a slow import the CLI need not pay

    placed = place_poles(phi.T, (c @ phi).T, poles_z)
    return placed.gain_matrix.T
