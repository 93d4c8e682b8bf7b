"""Saved parameter files of version 1 (before issue 19) in today's names and units.

Version 1 had names of our own and SI units; version 2 has ArduCopter's names and units
where ArduCopter has the parameter, and Q_ for ours (`state.PARAMS`, docs/COMPANION.md).
A value whose name did not change but whose unit did (WPNAV_SPEED m/s -> cm/s,
COMPASS_OFS_* gauss -> mGauss) would otherwise be read 100 or 1000 times too small.
"""

from __future__ import annotations

# FS_GCS_ACTION 0 continue, 1 return, 2 hold, 3 land -> FS_GCS_ENABLE 0, 1 RTL, 7 brake, 5 land
_GCS_ACTION = {0.0: 0.0, 1.0: 1.0, 2.0: 7.0, 3.0: 5.0}
# old name -> (new name, factor from the old unit to the new)
RENAMED = {
    "GF_ENABLE": ("FENCE_ENABLE", 1.0),
    "GF_RADIUS_M": ("FENCE_RADIUS", 1.0),
    "GF_ALT_MAX_M": ("FENCE_ALT_MAX", 1.0),
    "FS_GPS_ENABLE": ("Q_FS_GPS_ENABLE", 1.0),
    "FS_EST_ENABLE": ("Q_FS_EST_ENABLE", 1.0),
    "BATT_LOW_PCT": ("Q_BATT_LOW_PCT", 1.0),
    "BATT_CRIT_PCT": ("Q_BATT_CRIT_PCT", 1.0),
    "WPNAV_SPEED": ("WPNAV_SPEED", 100.0),  # m/s -> cm/s
    "WPNAV_RADIUS": ("WPNAV_RADIUS", 100.0),  # m -> cm
    "WPNAV_YAW_MODE": ("WP_YAW_BEHAVIOR", 1.0),  # 0 hold, 1 travel: the same values
    "PILOT_SPEED_UP": ("WPNAV_SPEED_UP", 100.0),  # m/s -> cm/s
    "LAND_SPEED": ("LAND_SPEED", 100.0),  # m/s -> cm/s
    "RTL_ALT_M": ("RTL_ALT", 100.0),  # m -> cm
    "TKOFF_ALT_M": ("Q_TKOFF_ALT", 1.0),
    "MIS_MAX_ITEMS": ("Q_MIS_MAX_ITEMS", 1.0),
    "COMPASS_OFS_X": ("COMPASS_OFS_X", 1000.0),  # gauss -> mGauss
    "COMPASS_OFS_Y": ("COMPASS_OFS_Y", 1000.0),
    "COMPASS_OFS_Z": ("COMPASS_OFS_Z", 1000.0),
}


def upgrade_v1(values: dict[str, float]) -> dict[str, float]:
    """Version-1 saved values in version-2 names and units (unknown names kept)."""
    out: dict[str, float] = {}
    for name, value in values.items():
        if name == "FS_GCS_ACTION":
            out["FS_GCS_ENABLE"] = _GCS_ACTION.get(value, value)  # else: refused on load
        elif name in RENAMED:
            new, factor = RENAMED[name]
            out[new] = value * factor
        else:
            out[name] = value
    return out
