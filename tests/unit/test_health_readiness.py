"""The ground-station health says ready exactly when arming would be accepted (issue 17).

MAVSDK's examples wait for "global position ok" (the SYS_STATUS GPS health bit) and
"home position ok", then arm; `is_armable` is the PREARM_CHECK bit. Before, the GPS bit
followed the fix alone, so under load a client saw it while the estimator was still
settling and had its arming refused. Here every state that can refuse arming is held
against the two bits and the ARM command itself, the oracle being the command."""

from __future__ import annotations

import pytest
from autopilot_states import nav, ready

from companion.health import GPS, PREARM, sensor_health

NOT_READY = {
    "estimator settling": dict(estimator_ok=False),
    "no fix": dict(gps_ok=False),
    "position not valid": dict(position_valid=False),
}


def health_says_ready(ap) -> bool:
    _, health = sensor_health(ap, calibrated=True, attitude_ok=True)
    return bool(health & PREARM) and bool(health & GPS)


@pytest.mark.parametrize("case", [*NOT_READY, "home not set", "battery critical", "ready"])
def test_health_is_ready_exactly_when_arming_is_accepted(case):
    ap = ready()
    if case in NOT_READY:
        ap.step(nav(10.1, **NOT_READY[case]), wall_time_s=10.1, yaw_rad=0.0)
    elif case == "home not set":
        ap.home = None
    elif case == "battery critical":
        ap.p["Q_BATT_CRIT_PCT"] = 100  # every charge is critical
    says = health_says_ready(ap)
    armed = ap.command(400, (1.0,)).accepted
    assert says == armed == (case == "ready")


def test_the_gps_bit_waits_for_the_estimator_while_the_fix_is_good():
    ap = ready()
    ap.step(nav(10.1, estimator_ok=False), wall_time_s=10.1, yaw_rad=0.0)
    assert ap.nav.gps_ok
    _, health = sensor_health(ap, calibrated=True, attitude_ok=False)
    assert not health & GPS and not health & PREARM


def test_armed_the_gps_bit_is_the_fix_and_the_position():
    ap = ready()
    assert ap.command(400, (1.0,)).accepted
    _, health = sensor_health(ap, calibrated=True, attitude_ok=True)
    assert health & GPS
    ap.step(nav(10.1, gps_ok=False), wall_time_s=10.1, yaw_rad=0.0)
    _, health = sensor_health(ap, calibrated=True, attitude_ok=True)
    assert not health & GPS
