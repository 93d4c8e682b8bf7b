"""The limits a mission is held to, on the ground station and on the vehicle alike.

The ground station checks a file against them before it sends anything
(`core.mission.checks.check_mission`: ceiling, longest leg, item count); the vehicle
checks an upload (`core.mission.plan.check_items`: item count, ceiling, geofence radius
about home), with its own values from its parameters (FENCE_ALT_MAX, FENCE_RADIUS,
Q_MIS_MAX_ITEMS, whose defaults are these).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class MissionLimits:
    """Most mission items (home not counted), altitude ceiling and floor above home (m),
    longest leg (m), geofence radius about home (m)."""

    max_items: int = 500
    ceiling_m: float = 120.0
    max_leg_m: float = 5000.0
    fence_radius_m: float = 2000.0
    floor_m: float = 0.0  # nothing is flown below the ground at home (issue 17)

    def __post_init__(self) -> None:
        if not (isinstance(self.floor_m, int | float) and math.isfinite(self.floor_m)):
            raise ValueError(f"floor_m must be a finite number, got {self.floor_m!r}")
        for name in ("ceiling_m", "max_leg_m", "fence_radius_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (isinstance(self.max_items, int) and self.max_items >= 1):
            raise ValueError(f"max_items must be an integer >= 1, got {self.max_items!r}")
        if self.floor_m >= self.ceiling_m:
            raise ValueError(f"floor_m {self.floor_m!r} must be below ceiling_m {self.ceiling_m!r}")


DEFAULT_LIMITS = MissionLimits()
