"""Every COMMAND_LONG / COMMAND_INT gets exactly one COMMAND_ACK (issue 17), even when
the autopilot raises, and the server's own commands refuse non-finite parameters."""

from __future__ import annotations

import math

from gcs_server_fakes import Clock, FakeAutopilot, GroundStation, make_server


class RaisingAutopilot(FakeAutopilot):
    def command(self, command, params, *, frame=0):
        super().command(command, params, frame=frame)
        return int(params[0])  # the old ARM with NaN: an exception inside the handler


def test_a_command_whose_handler_raises_is_answered_failed_once():
    ap, clock = RaisingAutopilot(), Clock()
    server = make_server(ap)
    gs = GroundStation(server, clock)
    try:
        ack = gs.command_long(400, math.nan)
        assert ack.result == 4  # MAV_RESULT_FAILED
        gs.expect("STATUSTEXT", lambda m: "failed" in m.text)
        gs.pump(0.05)
        assert gs.unread("COMMAND_ACK") == []
        assert server.stats["handler_errors"] == 1 and "ValueError" in server.last_error
    finally:
        gs.close()
        server.close()


def test_a_message_interval_of_nan_is_denied_by_name():
    ap, clock = FakeAutopilot(), Clock()
    server = make_server(ap)
    gs = GroundStation(server, clock)
    try:
        assert gs.command_long(511, 33, math.nan).result == 2
        gs.expect("STATUSTEXT", lambda m: "param2 nan" in m.text)
        assert gs.command_long(512, math.inf).result == 2
        gs.expect("STATUSTEXT", lambda m: "param1 inf" in m.text)
    finally:
        gs.close()
        server.close()
