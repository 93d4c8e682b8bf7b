"""Current observer for the states the sensors do not give (report 7.2.2).

Per channel of `companion.model`: x^-_k = Phi x^_{k-1} + Gamma u_{k-1} (predict with
what the motors were told), then x^_k = x^-_k + L (y_k - C x^-_k) (correct with the
measurement of the same instant). The gain places the error poles, eig(Phi - L C Phi),
on the Butterworth constellation (7.2.2, 7.4) of the chosen settling time.

The four hover channels are stacked block-diagonally, so that one update is a handful of
small matrix products, and a channel whose measurement is missing (NaN) this step is
only predicted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.linalg import block_diag

from companion.control.design import butterworth_poles, observer_gain
from companion.model import Channel


class StackedObserver:
    """Observer of several channels at once. `y` is the concatenation of every channel's
    measured states (Channel.measured), in channel order; `settle_s` gives each channel's
    observer settling time (7.4); `wrap` lists indices of `y`
    that are angles (innovations wrapped to [-pi, pi], the estimate kept there too)."""

    def __init__(
        self,
        *,
        channels: Sequence[Channel],
        settle_s: Sequence[float],
        wrap: Sequence[int] = (),
    ) -> None:
        if not channels or len(settle_s) != len(channels):
            raise ValueError(f"need one settling time per channel, got {settle_s!r}")
        ts_s = channels[0].ts_s
        gains = []
        for c, settle in zip(channels, settle_s, strict=True):
            poles = butterworth_poles(c.n, settle)
            gains.append(observer_gain(c.phi, c.c_measured, poles, ts_s))
        self.phi = block_diag(*(c.phi for c in channels))
        self.gamma = block_diag(*(c.gamma for c in channels))
        self.c = block_diag(*(c.c_measured for c in channels))
        self.channel_gains = tuple(gains)  # L of each channel
        self.gain = block_diag(*gains)
        self.error_poles = np.linalg.eigvals(self.phi - self.gain @ self.c @ self.phi)
        self.n = self.phi.shape[0]
        self.m = self.c.shape[0]
        self._wrap = tuple(wrap)
        # state index of each wrapped measurement
        self._measured_state = np.argmax(self.c, axis=1)
        self._wrap_state = tuple(int(self._measured_state[i]) for i in self._wrap)
        self.x = np.zeros(self.n)
        self._fresh = np.ones(self.m, dtype=bool)

    def reset(self, x0: Sequence[float] | None = None) -> None:
        """Start again from x0 (default zeros); each measured state is then set to its
        first measurement rather than pulled towards it through the observer."""
        self.x = np.zeros(self.n) if x0 is None else np.array(x0, dtype=float)
        self._fresh = np.ones(self.m, dtype=bool)

    def correct(self, y: np.ndarray) -> np.ndarray:
        """x^ = x^- + L (y - C x^-); NaN entries of y are not used."""
        if self._fresh.any():
            first = self._fresh & np.isfinite(y)
            self.x[self._measured_state[first]] = y[first]
            self._fresh &= ~first
        innovation = y - self.c @ self.x
        for i in self._wrap:
            innovation[i] = (innovation[i] + math.pi) % (2.0 * math.pi) - math.pi
        missing = np.isnan(innovation)
        if missing.any():
            innovation[missing] = 0.0
        self.x = self.x + self.gain @ innovation
        for j in self._wrap_state:
            self.x[j] = (self.x[j] + math.pi) % (2.0 * math.pi) - math.pi
        return self.x

    def predict(self, u: np.ndarray) -> None:
        """x^- = Phi x^ + Gamma u, u the inputs the motors were actually given."""
        self.x = self.phi @ self.x + self.gamma @ u
