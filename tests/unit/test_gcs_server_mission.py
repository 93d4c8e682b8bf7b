"""GcsServer mission protocol: upload, download, retries, bad items, clear, current."""

from __future__ import annotations

import math

import pytest
from gcs_server_fakes import HOME, Clock, FakeAutopilot, GroundStation, make_server  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink

from core.mavlink import item_fields
from core.mission.plan import MissionItem

M = mavlink
NAN = math.nan
LAT, LON, ALT = HOME
# A MAVSDK-like mission: first waypoint at seq 0 in GLOBAL_RELATIVE_ALT_INT, a speed change
# in MAV_FRAME_MISSION with z NaN, yaw NaN ("keep"), a land in place.
WIRE = [  # seq, frame, command, current, autocontinue, p1..p4, x, y, z
    (0, 6, 22, 1, 1, 0, 0, 0, NAN, 0, 0, 10.0),
    (1, 6, 16, 0, 1, 0, 0.5, 0, NAN, round((LAT + 2e-4) * 1e7), round(LON * 1e7), 10.0),
    (2, 2, 178, 0, 1, 1, 3.0, -1, 0, 0, 0, NAN),
    (3, 6, 16, 0, 1, 2.0, 1.0, 0, 90, round((LAT + 2e-4) * 1e7), round((LON + 3e-4) * 1e7), 12),
    (4, 3, 21, 0, 1, 0, 0, 0, NAN, 0, 0, 0.0),
]


@pytest.fixture
def rig():
    ap, clock = FakeAutopilot(), Clock()
    server = make_server(ap, mission_timeout_s=0.2, mission_retries=3)
    gs = GroundStation(server, clock)
    gs.say_heartbeat()
    gs.pump()
    yield ap, server, gs, clock
    gs.close()
    server.close()
    assert server.stats["handler_errors"] == 0, server.last_error


def item_int(row, mission_type=0, target=(1, 1)):
    seq, frame, cmd, cur, auto, p1, p2, p3, p4, x, y, z = row
    return M.MAVLink_mission_item_int_message(
        *target, seq, frame, cmd, cur, auto, p1, p2, p3, p4, x, y, z, mission_type
    )


def item_float(row):
    seq, frame, cmd, cur, auto, p1, p2, p3, p4, x, y, z = row
    xf = x * 1e-7 if frame in (0, 3, 5, 6) else float(x)
    yf = y * 1e-7 if frame in (0, 3, 5, 6) else float(y)
    return M.MAVLink_mission_item_message(
        1, 1, seq, frame, cmd, cur, auto, p1, p2, p3, p4, xf, yf, z, 0
    )


def on_wire(msg):
    """The message as the receiver decodes it (float fields in float32)."""
    mav = M.MAVLink(None, 255, 190)
    return mav.decode(bytearray(msg.pack(mav)))


def fields(msg) -> tuple:
    """A wire item as comparable values (NaN made equal to NaN)."""
    values = (
        msg.seq,
        msg.frame,
        msg.command,
        msg.current,
        msg.autocontinue,
        msg.param1,
        msg.param2,
        msg.param3,
        msg.param4,
        msg.x,
        msg.y,
        msg.z,
    )
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in values)


def upload(gs: GroundStation, rows, *, legacy=False, mission_type=0) -> int:
    """Answer the server's requests until its MISSION_ACK; returns the ACK type."""
    gs.send(M.MAVLink_mission_count_message(1, 1, len(rows), mission_type))
    while True:
        msg = gs.expect_any(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        assert (msg.target_system, msg.target_component) == (255, 190)
        row = rows[msg.seq]
        gs.send(item_float(row) if legacy else item_int(row, mission_type))


def download(gs: GroundStation, *, legacy=False) -> list:
    gs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    count = gs.expect("MISSION_COUNT")
    assert (count.target_system, count.target_component) == (255, 190)
    items = []
    kind = "MISSION_ITEM" if legacy else "MISSION_ITEM_INT"
    request = M.MAVLink_mission_request_message if legacy else M.MAVLink_mission_request_int_message
    for seq in range(count.count):
        gs.send(request(1, 1, seq, 0))
        items.append(gs.expect(kind, lambda m, s=seq: m.seq == s))
    gs.send(M.MAVLink_mission_ack_message(1, 1, 0, 0))
    return items


# -- round trips ---------------------------------------------------------------------------
def test_upload_then_download_returns_exactly_what_was_sent(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    assert ap.called("replace_mission") == [("replace_mission", 5)]
    assert [it.seq for it in ap.items] == [0, 1, 2, 3, 4]
    assert ap.items[1].lat_deg == pytest.approx(LAT + 2e-4, abs=1e-9)
    assert math.isnan(ap.items[2].alt_m) and math.isnan(ap.items[0].param4)
    got = download(gs)
    assert [fields(m) for m in got] == [fields(item_int(row)) for row in WIRE]


def test_legacy_mission_item_upload_and_download_round_trip_in_float_degrees(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE, legacy=True) == 0
    # After the first MISSION_ITEM the server asks in the client's (legacy) style.
    assert gs.received_types().count("MISSION_REQUEST") == len(WIRE) - 1
    assert ap.items[3].lon_deg == pytest.approx(item_float(WIRE[3]).y)
    got = download(gs, legacy=True)
    assert [fields(m) for m in got] == [fields(on_wire(item_float(row))) for row in WIRE]


def test_download_of_an_empty_mission_is_count_zero(rig):
    ap, server, gs, clock = rig
    assert download(gs) == []


def test_download_snapshot_is_not_mixed_with_a_later_upload(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    gs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    assert gs.expect("MISSION_COUNT").count == 5
    ap.items = ap.items[:2]  # the mission changes under the download
    gs.send(M.MAVLink_mission_request_int_message(1, 1, 4, 0))
    assert fields(gs.expect("MISSION_ITEM_INT")) == fields(item_int(WIRE[4]))


# -- retries and ordering ---------------------------------------------------------------
def test_a_dropped_item_is_requested_again_after_the_timeout(rig):
    ap, server, gs, clock = rig
    gs.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    assert gs.expect("MISSION_REQUEST_INT").seq == 0
    gs.send(item_int(WIRE[0]))
    assert gs.expect("MISSION_REQUEST_INT").seq == 1  # this one is "lost": not answered
    clock.advance(0.25)
    again = gs.expect("MISSION_REQUEST_INT")
    assert again.seq == 1 and server.stats["mission_rerequests"] == 1
    gs.send(item_int(WIRE[1]))
    assert gs.expect("MISSION_REQUEST_INT").seq == 2
    gs.send(item_int(WIRE[2]))
    assert gs.expect("MISSION_ACK").type == 0
    assert len(ap.items) == 3


def test_an_upload_nobody_answers_is_cancelled_after_bounded_retries_and_keeps_the_old(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE[:2]) == 0
    old = list(ap.items)
    gs.send(M.MAVLink_mission_count_message(1, 1, 4, 0))
    for _ in range(4):  # the first request and 3 retries
        assert gs.expect("MISSION_REQUEST_INT").seq == 0
        clock.advance(0.25)
    ack = gs.expect("MISSION_ACK")
    assert ack.type == 15  # MAV_MISSION_OPERATION_CANCELLED
    assert gs.expect("STATUSTEXT", lambda m: "cancelled" in m.text)
    assert ap.items == old and server.mission.upload is None


def test_an_item_ahead_of_the_expected_one_makes_the_server_ask_again(rig):
    ap, server, gs, clock = rig
    gs.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    gs.expect("MISSION_REQUEST_INT", lambda m: m.seq == 0)
    gs.send(item_int(WIRE[0]))
    gs.expect("MISSION_REQUEST_INT", lambda m: m.seq == 1)
    gs.send(item_int(WIRE[2]))  # seq 2 before 1
    assert gs.expect("MISSION_REQUEST_INT").seq == 1
    gs.send(item_int(WIRE[0]))  # a duplicate of 0: ignored
    gs.pump(0.02)
    assert not gs.unread("MISSION_REQUEST_INT") and not gs.unread("MISSION_ACK")
    gs.send(item_int(WIRE[1]))
    gs.expect("MISSION_REQUEST_INT", lambda m: m.seq == 2)
    gs.send(item_int(WIRE[2]))
    assert gs.expect("MISSION_ACK").type == 0
    assert server.stats["mission_out_of_order"] == 1 and server.stats["mission_duplicates"] == 1


def test_a_lost_final_ack_is_repeated_when_the_last_item_comes_again(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE[:2]) == 0
    gs.send(item_int(WIRE[1]))
    assert gs.expect("MISSION_ACK").type == 0
    assert ap.called("replace_mission") == [("replace_mission", 2)]


def test_an_item_outside_an_upload_is_ignored_and_counted(rig):
    ap, server, gs, clock = rig
    gs.send(item_int(WIRE[0]))
    gs.pump(0.02)
    assert not gs.unread("MISSION_ACK") and server.stats["mission_unexpected"] == 1
    assert ap.calls == []


def test_a_second_client_cannot_upload_while_one_is_in_progress(rig):
    ap, server, gs, clock = rig
    other = GroundStation(server, clock, system=254)
    try:
        gs.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
        gs.expect("MISSION_REQUEST_INT")
        other.send(M.MAVLink_mission_count_message(1, 1, 1, 0))
        assert other.expect("MISSION_ACK").type == 14  # DENIED
    finally:
        other.close()
    gs.send(item_int(WIRE[0]))
    gs.expect("MISSION_REQUEST_INT", lambda m: m.seq == 1)
    gs.send(item_int(WIRE[1]))
    assert gs.expect("MISSION_ACK").type == 0


def test_the_client_cancelling_ends_the_upload(rig):
    ap, server, gs, clock = rig
    gs.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    gs.expect("MISSION_REQUEST_INT")
    gs.send(M.MAVLink_mission_ack_message(1, 1, 15, 0))
    gs.pump(0.02)
    assert server.mission.upload is None and ap.called("replace_mission") == []


# -- bad items ------------------------------------------------------------------------------
def row_with(seq: int, **changes):
    names = (
        "seq",
        "frame",
        "command",
        "current",
        "autocontinue",
        "param1",
        "param2",
        "param3",
        "param4",
        "x",
        "y",
        "z",
    )
    row = dict(zip(names, WIRE[1], strict=True), seq=seq)
    row.update(changes)
    return tuple(row[n] for n in names)


far_north = round((LAT + 0.01) * 1e7)  # 1.1 km north: beyond the fake's 500 m fence
BAD_ITEMS = [
    ("latitude beyond 90", dict(x=910_000_000), 10, "latitude"),
    ("longitude beyond 180", dict(y=1_810_000_000), 11, "longitude"),
    ("unset latitude", dict(x=2**31 - 1), 10, "NaN"),
    ("altitude NaN", dict(z=NAN), 12, "alt_m"),
    ("altitude beyond the ceiling", dict(z=150.0), 12, "ceiling"),
    ("waypoint beyond the geofence", dict(x=far_north), 10, "geofence"),
    ("negative hold time", dict(param1=-1.0), 6, "hold time"),
    ("negative acceptance radius", dict(param2=-1.0), 7, "radius"),
    ("unsupported command", dict(command=31000), 3, "command"),
    # DO_JUMP and camera items are executed or logged (issue 19), bad ones refused.
    ("a DO_JUMP to itself", dict(command=177, frame=2, param1=2.0, param2=2.0), 6, "DO_JUMP"),
    ("a DO_JUMP count of -2", dict(command=177, frame=2, param1=1.0, param2=-2.0), 7, "repeat"),
    ("a negative camera trigger", dict(command=206, frame=2, param1=-1.0), 6, "trigger distance"),
    ("unsupported frame", dict(frame=1), 2, "frame"),
    ("infinite param3", dict(param3=math.inf), 8, "param3"),
]


@pytest.mark.parametrize(
    ("case", "changes", "code", "word"), BAD_ITEMS, ids=[b[0] for b in BAD_ITEMS]
)
def test_a_bad_item_is_refused_with_its_code_and_reason_and_nothing_changes(
    rig, case, changes, code, word
):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    before = list(ap.items)
    rows = [WIRE[0], row_with(1), row_with(2, **changes), row_with(3)]
    assert upload(gs, rows) == code
    text = gs.expect("STATUSTEXT", lambda m: "ission" in m.text and m.severity == 4)
    full = "".join(m.text for m in gs.received if m.get_type() == "STATUSTEXT")
    assert word in full, (text.text, full)
    assert ap.items == before
    assert [fields(m) for m in download(gs)] == [fields(item_int(row)) for row in WIRE]


def test_more_items_than_the_limit_is_refused_at_the_count(rig):
    ap, server, gs, clock = rig
    gs.send(M.MAVLink_mission_count_message(1, 1, 501, 0))
    assert gs.expect("MISSION_ACK").type == 4  # NO_SPACE
    assert gs.expect("STATUSTEXT", lambda m: "501" in m.text)
    assert not gs.unread("MISSION_REQUEST_INT") and ap.calls == []


def test_the_item_limit_can_follow_a_parameter():
    ap, clock = FakeAutopilot(), Clock()
    limit = {"n": 3}
    server = make_server(ap, max_mission_items=lambda: limit["n"])
    gs = GroundStation(server, clock)
    try:
        gs.send(M.MAVLink_mission_count_message(1, 1, 4, 0))
        assert gs.expect("MISSION_ACK").type == 4
        limit["n"] = 10
        assert upload(gs, WIRE[:4]) == 0
    finally:
        gs.close()
        server.close()


def test_the_autopilot_limit_refuses_a_mission_after_the_last_item(rig):
    ap, server, gs, clock = rig
    rows = [row_with(i) for i in range(51)]  # over the fake's 50, under the server's 500
    assert upload(gs, rows) == 4
    assert ap.items == []


# -- clear, count 0, current, other types -------------------------------------------------
def test_clear_all_clears_through_the_autopilot(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    gs.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert gs.expect("MISSION_ACK").type == 0
    assert ap.called("clear_mission") and ap.items == []
    assert download(gs) == []


def test_count_zero_clears_the_mission(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    assert upload(gs, []) == 0
    assert ap.items == [] and ap.called("clear_mission")


def test_set_current_goes_to_the_autopilot_and_answers_mission_current(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    gs.send(M.MAVLink_mission_set_current_message(1, 1, 3))
    assert gs.expect("MISSION_CURRENT", lambda m: m.seq == 3).total == 5
    gs.send(M.MAVLink_mission_set_current_message(1, 1, 9))
    assert gs.expect("STATUSTEXT", lambda m: "9" in m.text)
    assert ap.called("set_current") == [("set_current", 3), ("set_current", 9)]
    assert gs.command_long(224, 2).result == 0  # DO_SET_MISSION_CURRENT: the autopilot's
    assert ap.called("command")[-1][1] == 224


def _e7(lat_deg, lon_deg):
    return round(lat_deg * 1e7), round(lon_deg * 1e7)


# A fence as QGC sends it: a 4-vertex inclusion polygon (5001, param1 = vertex count),
# an exclusion circle of 20 m (5004); one rally point (5100, altitude above home).
FENCE = [
    (k, 0, 5001, 0, 1, 4.0, 0, 0, 0, *_e7(LAT + dn, LON + de), 0.0)
    for k, (dn, de) in enumerate(((-1e-3, -1e-3), (1e-3, -1e-3), (1e-3, 1e-3), (-1e-3, 1e-3)))
]
FENCE.append((4, 0, 5004, 0, 1, 20.0, 0, 0, 0, *_e7(LAT + 5e-4, LON), 0.0))
RALLY = [(0, 3, 5100, 0, 1, 0, 0, 0, 0, *_e7(LAT - 5e-4, LON), 25.0)]  # fmt: skip


def download_type(gs: GroundStation, mission_type: int) -> list:
    gs.send(M.MAVLink_mission_request_list_message(1, 1, mission_type))
    count = gs.expect("MISSION_COUNT", lambda m: m.mission_type == mission_type)
    items = []
    for seq in range(count.count):
        gs.send(M.MAVLink_mission_request_int_message(1, 1, seq, mission_type))
        items.append(gs.expect("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
    gs.send(M.MAVLink_mission_ack_message(1, 1, 0, mission_type))
    return items


def test_fence_and_rally_upload_download_round_trip_and_clear(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    assert upload(gs, FENCE, mission_type=1) == 0
    assert upload(gs, RALLY, mission_type=2) == 0
    assert ap.called("replace_geo") == [("replace_geo", 1, 5), ("replace_geo", 2, 1)]
    fence = download_type(gs, 1)
    assert [fields(m) for m in fence] == [fields(on_wire(item_int(r, 1))) for r in FENCE]
    assert all(m.mission_type == 1 for m in fence)
    (rally,) = download_type(gs, 2)
    assert fields(rally) == fields(on_wire(item_int(RALLY[0], 2))) and rally.mission_type == 2
    assert len(download(gs)) == len(WIRE)  # the mission is untouched
    gs.send(M.MAVLink_mission_clear_all_message(1, 1, 1))  # the fence only
    assert gs.expect("MISSION_ACK", lambda m: m.mission_type == 1).type == 0
    assert download_type(gs, 1) == [] and len(download_type(gs, 2)) == 1
    gs.send(M.MAVLink_mission_clear_all_message(1, 1, 255))  # MAV_MISSION_TYPE_ALL
    assert gs.expect("MISSION_ACK", lambda m: m.mission_type == 255).type == 0
    assert download_type(gs, 2) == [] and download(gs) == []
    assert upload(gs, RALLY, mission_type=2) == 0
    assert upload(gs, [], mission_type=2) == 0  # count 0 clears
    assert download_type(gs, 2) == []


@pytest.mark.parametrize(
    ("rows", "mission_type", "code", "words"),
    [
        (FENCE[:3], 1, 5, "polygon of 4 vertices"),  # MAV_MISSION_INVALID: a broken polygon
        ([(0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0)], 1, 3, "not a fence item"),  # UNSUPPORTED
        ([(0, 0, 5003, 0, 1, -5.0, 0, 0, 0, 0, 0, 0)], 1, 6, "radius"),  # INVALID_PARAM1
        ([(0, *FENCE[4][1:])], 2, 3, "not a rally item"),
    ],
)
def test_a_bad_fence_or_rally_is_refused_with_its_code_and_the_old_kept(
    rig, rows, mission_type, code, words
):
    ap, server, gs, clock = rig
    good = FENCE if mission_type == 1 else RALLY
    assert upload(gs, good, mission_type=mission_type) == 0
    gs.forget()
    assert upload(gs, rows, mission_type=mission_type) == code
    assert gs.expect("STATUSTEXT", lambda m: words in m.text)
    assert len(download_type(gs, mission_type)) == len(good)


def test_a_request_beyond_the_mission_is_answered_invalid_sequence(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE[:2]) == 0
    gs.send(M.MAVLink_mission_request_int_message(1, 1, 7, 0))
    assert gs.expect("MISSION_ACK").type == 13


def test_downloaded_items_convert_back_to_the_same_mission_items(rig):
    ap, server, gs, clock = rig
    assert upload(gs, WIRE) == 0
    again = [MissionItem(**item_fields(m)) for m in download(gs)]
    assert again == ap.items
