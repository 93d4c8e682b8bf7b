"""A simple battery model: a 4S 5000 mAh LiPo drained by the rotor power.

Current from momentum theory: ideal induced power T^1.5 / sqrt(2 rho A) per rotor,
divided by a figure of merit of 0.6 and a motor/ESC efficiency of 0.8, at the pack
voltage. Voltage: linear in the state of charge from 16.8 V (full) to 13.2 V (empty),
less the internal-resistance sag. About 17 minutes of hover for the report's vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class BatteryParams:
    capacity_mah: float = 5000.0
    cells: int = 4
    full_cell_v: float = 4.2
    empty_cell_v: float = 3.3
    internal_ohm: float = 0.02
    rotor_area_m2: float = 0.0707  # 0.3 m propeller disc
    air_density_kgm3: float = 1.225
    efficiency: float = 0.6 * 0.8
    avionics_a: float = 0.5


class Battery:
    def __init__(self, params: BatteryParams | None = None, *, remaining: float = 1.0) -> None:
        self.params = params or BatteryParams()
        self.remaining = remaining  # fraction 0..1
        self.current_a = 0.0

    @property
    def voltage_v(self) -> float:
        p = self.params
        v_ocv = p.cells * (p.empty_cell_v + (p.full_cell_v - p.empty_cell_v) * self.remaining)
        return v_ocv - p.internal_ohm * self.current_a

    @property
    def remaining_pct(self) -> int:
        return max(0, min(100, round(100 * self.remaining)))

    def update(self, thrusts_n: tuple[float, ...], dt_s: float) -> None:
        p = self.params
        induced_w = sum(max(t, 0.0) ** 1.5 for t in thrusts_n) / math.sqrt(
            2.0 * p.air_density_kgm3 * p.rotor_area_m2
        )
        v = max(self.voltage_v, 1.0)
        self.current_a = induced_w / p.efficiency / v + p.avionics_a
        used_mah = self.current_a * dt_s / 3.6
        self.remaining = max(0.0, self.remaining - used_mah / p.capacity_mah)
