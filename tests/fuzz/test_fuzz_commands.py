"""Every command the vehicle handles, with random parameters (NaN, infinities, huge
values), sent over UDP to the real GcsServer in front of the real FlightAutopilot in one
of its states (issue 17).

Properties: exactly one COMMAND_ACK per command; nothing raises inside the server; a
non-finite parameter that the command reads is answered DENIED with a STATUSTEXT naming
it; the vehicle is armed only by an ARM whose parameters are finite and param1 is 1; the
mode is always one of the documented modes; no target or set-point becomes non-finite.
"""

from __future__ import annotations

import math

from autopilot_states import STATES
from gcs_server_fakes import Clock, GroundStation, make_status
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.autopilot import MODE_NUMBER
from companion.autopilot.commands import USED_PARAMS
from companion.gcs_server import SERVER_USED, GcsServer
from companion.params import ParamStore

M = mavlink
HANDLED = sorted(set(USED_PARAMS) | set(SERVER_USED))
CASES = settings(
    max_examples=300,
    deadline=None,
    derandomize=True,  # the same cases on every run: a CI failure is reproducible
    suppress_health_check=[HealthCheck.too_slow],
)
SPECIAL = [0.0, 1.0, -1.0, 2.0, 3.0, 4.0, 6.0, 9.0, 10.0, 21196.0, 47.4, 8.5, 1e6,
           3.4e38, -3.4e38, math.nan, math.inf, -math.inf]  # fmt: skip
param = st.one_of(st.sampled_from(SPECIAL), st.floats(width=32))
command_id = st.one_of(st.sampled_from(HANDLED), st.integers(0, 65535))


def status_of(ap):
    s = ap.s
    return make_status(armed=s.armed, mode=s.mode, custom_mode=MODE_NUMBER[s.mode],
                       landed_state=s.landed_state, home=ap.home,
                       mission_total=len(ap.items), mission_seq=ap.mission_seq)  # fmt: skip


def finite_state(ap) -> bool:
    s = ap.s
    values = (*s.hold_point, *s.goto_point, s.takeoff_alt_m, s.speed_mps)
    return all(math.isfinite(v) for v in values)


@CASES
@given(
    state=st.sampled_from(sorted(STATES)),
    command=command_id,
    params=st.lists(param, min_size=7, max_size=7),
    as_int=st.booleans(),
    frame=st.sampled_from([0, 3, 5, 6, 11]),
    xy=st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1)),
)
def test_every_command_gets_one_ack_and_the_invariants_hold(state, command, params, as_int,
                                                             frame, xy):  # fmt: skip
    ap = STATES[state]()
    ap.status_fn = lambda: status_of(ap)
    clock = Clock()
    server = GcsServer(ap, ["udpin:127.0.0.1:0"], params=ParamStore())
    gs = GroundStation(server, clock)
    try:
        was_armed = ap.s.armed
        if as_int:
            gs.send(M.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *params[:4],
                                                  xy[0], xy[1], params[6]))  # fmt: skip
            p = list(params[:4]) + [math.nan, math.nan, params[6]]  # x/y are decoded below
        else:
            gs.send(M.MAVLink_command_long_message(1, 1, command, 0, *params))
            p = list(params)
        ack = gs.expect("COMMAND_ACK", lambda m: m.command == command, timeout_s=10.0)
        gs.pump(0.02)
        extra = gs.unread("COMMAND_ACK")
        assert extra == [], "more than one COMMAND_ACK"
        assert server.stats["handler_errors"] == 0, server.last_error
        assert ap.s.mode in MODE_NUMBER
        assert finite_state(ap)
        if ap.s.armed and not was_armed:
            assert command == 400 and p[0] == 1.0 and math.isfinite(p[1])
        used = USED_PARAMS.get(command, SERVER_USED.get(command, ()))
        p32 = [float(v) for v in p]
        bad = [i for i in used if i < 4 or i == 6 or not as_int]
        bad = [i for i in bad if not math.isfinite(p32[i])]
        if bad:
            assert ack.result == 2, (command, p32, ack)
            gs.expect(
                "STATUSTEXT", lambda m: f"refused: param{bad[0] + 1} " in m.text, timeout_s=10.0
            )
    finally:
        gs.close()
        server.close()
