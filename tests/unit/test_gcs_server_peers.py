"""Many ground stations at once, and mission uploads that make no progress (issue 17).

Each peer (its address and MAVLink ids) gets every HEARTBEAT and its own parameter and
mission streams, also when 16 of them share the usual ids 255/190; an upload whose
items keep coming with the wrong sequence number ends with MISSION_ACK INVALID_SEQUENCE
after the bounded retries, and one stalled upload never blocks another peer for longer
than the protocol's timeout."""

from __future__ import annotations

import pytest
from gcs_server_fakes import Clock, FakeAutopilot, GroundStation, make_server
from pymavlink.dialects.v20 import common as mavlink

from companion.params import ParamStore

M = mavlink
TIMEOUT_S, RETRIES = 0.2, 3
ITEM = (0, 6, 22, 1, 1, 0, 0, 0, 0, 0, 0, 10.0)  # take-off here to 10 m


def item_int(seq):
    _, frame, cmd, cur, auto, p1, p2, p3, p4, x, y, z = ITEM
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, cur, auto, p1, p2, p3,
                                              p4, x, y, z, 0)  # fmt: skip


@pytest.fixture
def rig():
    ap, clock = FakeAutopilot(), Clock()
    store = ParamStore()
    for i in range(12):
        store.register(f"P{i:02d}", default=float(i), min=0.0, max=100.0, description="test")
    server = make_server(ap, params=store, mission_timeout_s=TIMEOUT_S, mission_retries=RETRIES)
    stations: list[GroundStation] = []

    def station() -> GroundStation:
        gs = GroundStation(server, clock)  # all with the same ids, 255/190
        gs.say_heartbeat()
        gs.pump()
        stations.append(gs)
        return gs

    yield ap, server, station, clock
    for gs in stations:
        gs.close()
    server.close()
    assert server.stats["handler_errors"] == 0, server.last_error


def test_items_with_the_wrong_seq_end_the_upload_with_an_error_not_forever(rig):
    ap, server, station, clock = rig
    gs = station()
    gs.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    requests = 0
    while True:
        msg = gs.expect_any(("MISSION_REQUEST_INT", "MISSION_ACK"))
        if msg.get_type() == "MISSION_ACK":
            break
        requests += 1
        assert requests <= RETRIES + 2, "re-requested without end"
        gs.send(item_int(msg.seq + 2))  # always the wrong item
    assert msg.type == 13  # MAV_MISSION_INVALID_SEQUENCE
    gs.expect("STATUSTEXT", lambda m: "cancelled" in m.text)
    assert server.mission.upload is None and ap.called("replace_mission") == []


def test_two_peers_with_the_same_ids_are_two_peers(rig):
    ap, server, station, clock = rig
    a, b = station(), station()
    a.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    assert a.expect("MISSION_REQUEST_INT").seq == 0
    b.send(M.MAVLink_mission_count_message(1, 1, 1, 0))
    assert b.expect("MISSION_ACK").type == 14  # DENIED: a's upload is in progress
    a.send(item_int(0))
    assert a.expect("MISSION_REQUEST_INT").seq == 1
    a.send(item_int(1))
    assert a.expect("MISSION_ACK").type == 0
    assert ap.called("replace_mission") == [("replace_mission", 2)]


def test_a_stalled_upload_blocks_another_peer_no_longer_than_the_timeout(rig):
    ap, server, station, clock = rig
    a, b = station(), station()
    a.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    a.expect("MISSION_REQUEST_INT")  # and a says nothing more
    for _ in range(RETRIES + 1):
        clock.advance(TIMEOUT_S * 1.01)
        a.pump()
    b.send(M.MAVLink_mission_count_message(1, 1, 1, 0))
    assert b.expect_any(("MISSION_REQUEST_INT", "MISSION_ACK")).get_type() == "MISSION_REQUEST_INT"
    b.send(item_int(0))
    assert b.expect("MISSION_ACK").type == 0


def test_sixteen_peers_each_hear_every_heartbeat_and_get_their_own_parameter_list(rig):
    ap, server, station, clock = rig
    peers = [station() for _ in range(16)]
    for gs in peers:
        gs.forget()
    for _ in range(3):
        clock.advance(1.0)
        for gs in peers:
            gs.say_heartbeat()  # every peer stays a live peer
        for gs in peers:
            gs.pump()
    for gs in peers:
        assert len(gs.unread("HEARTBEAT")) >= 3, gs.address
    for gs in peers:
        gs.send(M.MAVLink_param_request_list_message(1, 1))
    for _ in range(40):
        clock.advance(0.05)  # the pacing of the streams
        for gs in peers:
            gs.pump()
    for gs in peers:
        values = [m.param_index for m in gs.unread("PARAM_VALUE")]
        assert values == list(range(12)), (gs.address, values)
