"""Jacobians by complex-step differentiation (5.24)-(5.26).

f'(x) = Im[f(x + i h)] / h has no subtraction, so h can be tiny (1e-30 here) and the
derivative is exact to machine precision, unlike a finite difference. It needs f to be
written with operations that are analytic in x (+, *, /, sqrt, sin, cos, exp, ...) and
no abs(), comparisons on the perturbed value or conj(); ``atan2_cs`` below is an atan2
that keeps the derivative.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Sequence

import numpy as np

STEP = 1e-30


def complex_step_jacobian(
    f: Callable[[list[complex]], Sequence[complex]],
    x: Sequence[float],
    *,
    step: float = STEP,
    columns: Sequence[int] | None = None,
) -> np.ndarray:
    """J[i, j] = d f_i / d x_j at x, by (5.26): one evaluation of f per column.

    f takes a list of complex numbers (the perturbed x) and returns a sequence of
    complex numbers. ``columns`` limits the columns computed (others are zero), for
    states a function does not depend on.
    """
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step must be positive and finite, got {step!r}")
    x0 = [complex(float(v)) for v in x]
    n = len(x0)
    cols = range(n) if columns is None else tuple(columns)
    if not cols:
        raise ValueError("no columns to differentiate")
    inv_step = 1.0 / step
    found = []
    for j in cols:
        xp = x0.copy()
        xp[j] = complex(x0[j].real, step)
        found.append([v.imag * inv_step for v in f(xp)])
    jac = np.array(found).T
    if columns is None:
        return jac
    out = np.zeros((jac.shape[0], n))
    out[:, cols] = jac
    return out


def atan2_cs(y: complex, x: complex) -> complex:
    """atan2 whose imaginary part carries the complex-step derivative.

    The real part is math.atan2 of the real parts; the perturbation is that of
    atan(y/x) (or of pi/2 - atan(x/y) where |x| < |y|), whose derivative
    (x dy - y dx) / (x^2 + y^2) is atan2's.
    """
    y, x = complex(y), complex(x)
    base = math.atan2(y.real, x.real)
    if abs(x.real) >= abs(y.real):
        d = cmath.atan(y / x) if x.real != 0.0 else 0j
    else:
        d = -cmath.atan(x / y)
    return complex(base, d.imag)
