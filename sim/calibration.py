"""Data for a compass calibration: the vehicle turned by hand through many attitudes.

A person calibrating a compass turns the vehicle about every axis; the simulator does the
same with its own sensor model (noise and the profile's hard-iron offset) and writes the
magnetometer readings, which `quad-companion --calibrate-mag` fits.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from sim.dynamics import I_QUAT
from sim.vehicle import Vehicle, VehicleConfig


def turn_by_hand(config: VehicleConfig, samples: int = 600) -> np.ndarray:
    """Magnetometer readings (gauss, FRD) at `samples` orientations spread over the
    sphere (a Fibonacci lattice of the body z axis, each with a heading of its own)."""
    veh = Vehicle(config)
    rng = np.random.default_rng(config.seed)
    out = []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for k in range(samples):
        z = 1.0 - 2.0 * (k + 0.5) / samples
        az = golden * k
        tilt = math.acos(z)
        heading = rng.uniform(-math.pi, math.pi)
        # yaw, then tilt about an axis at azimuth az (a quaternion product)
        qy = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))
        ax = (math.cos(az), math.sin(az))
        qt = (math.cos(tilt / 2), ax[0] * math.sin(tilt / 2), ax[1] * math.sin(tilt / 2), 0.0)
        w1, x1, y1, z1 = qy
        w2, x2, y2, z2 = qt
        q = (
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        )
        veh.state[I_QUAT : I_QUAT + 4] = list(q)
        out.append(veh._sample().mag_gauss)
    return np.array(out)


def write_csv(path: Path, mag_gauss: np.ndarray) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["mag_x_gauss", "mag_y_gauss", "mag_z_gauss"])
        w.writerows([f"{v:.6f}" for v in row] for row in mag_gauss)
