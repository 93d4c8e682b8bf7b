"""Non-finite command parameters (issue 17): refused with DENIED and a reason naming the
parameter, never taken as 0 and never an exception; ARM takes exactly 0 or 1."""

from __future__ import annotations

import math

import pytest
from autopilot_states import STATES, armed_on_ground, flying, ready

from companion.autopilot import DENIED, MODE_NUMBER

NAN, INF = math.nan, math.inf
ARM = 400


def test_arm_with_nan_param1_does_not_disarm():
    ap = flying()
    r = ap.command(ARM, (NAN, 21196.0))
    assert r.result == DENIED and "param1" in r.reason
    assert ap.s.armed


@pytest.mark.parametrize("value", [INF, -INF, NAN, 1e30, 0.7, 2.0])
def test_arm_with_anything_but_one_does_not_arm(value):
    ap = ready()
    r = ap.command(ARM, (value,))
    assert r.result == DENIED and "param1" in r.reason
    assert not ap.s.armed


def test_arm_with_a_nan_force_code_is_refused_not_an_exception():
    ap = ready()
    r = ap.command(ARM, (1.0, NAN))
    assert r.result == DENIED and "param2" in r.reason
    assert not ap.s.armed


@pytest.mark.parametrize(
    ("state", "command", "params", "named"),
    [
        ("armed_on_ground", 22, (0, 0, 0, 0, 0, 0, NAN), "param7"),
        ("armed_on_ground", 22, (0, 0, 0, 0, 0, 0, INF), "param7"),
        ("ready", 300, (NAN,), "param1"),
        ("flying", 300, (INF,), "param1"),
        ("ready", 224, (NAN,), "param1"),
        ("ready", 224, (INF,), "param1"),
        ("flying", 176, (1, NAN), "param2"),
        ("flying", 176, (1, INF), "param2"),
        ("flying", 178, (1, NAN), "param2"),
        ("flying", 192, (0, 0, 0, 0, NAN, 8.5, 20.0), "param5"),
        ("flying", 192, (0, 0, 0, 0, 47.39, 8.5, NAN), "param7"),
    ],
)
def test_a_non_finite_parameter_the_command_uses_is_denied_by_name(state, command, params, named):
    ap = STATES[state]()
    before = (ap.s.armed, ap.s.mode, ap.mission_seq)
    r = ap.command(command, params)
    assert r.result == DENIED and named in r.reason, r
    assert (ap.s.armed, ap.s.mode, ap.mission_seq) == before


def test_a_non_finite_parameter_the_command_does_not_use_is_ignored():
    ap = armed_on_ground()
    # NAV_TAKEOFF's yaw (param4) NaN means "keep the heading", as MAVSDK sends it
    assert ap.command(22, (0, 0, 0, NAN, 0, 0, 10.0)).accepted
    assert ap.s.mode in MODE_NUMBER


def test_take_off_below_the_ground_is_refused_not_replaced_by_the_default():
    ap = armed_on_ground()
    r = ap.command(22, (0, 0, 0, 0, 0, 0, -50.0))
    assert r.result == DENIED and "-50" in r.reason
    assert ap.s.mode == "standby"
