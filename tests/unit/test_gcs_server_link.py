"""GcsServer: identity, telemetry, commands, message intervals, bad input (real UDP)."""

from __future__ import annotations

import math
import random
import struct
from collections import Counter

import pytest
from gcs_server_fakes import HOME, SENSORS, Clock, FakeAutopilot, GroundStation, make_server  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink

from companion.gcs_server import CAPABILITIES, GcsServer
from companion.interfaces import CommandResult, Event
from companion.mav_links import parse_endpoint
from companion.params import ParamStore

M = mavlink


@pytest.fixture
def rig():
    """(autopilot, server, ground station, clock); everything closed afterwards."""
    ap, clock = FakeAutopilot(), Clock()
    server = make_server(ap)
    gs = GroundStation(server, clock)
    yield ap, server, gs, clock
    gs.close()
    server.close()
    assert server.stats["handler_errors"] == 0, server.last_error


def hello(gs: GroundStation) -> None:
    """Make the server know the ground station (udpin answers whoever talks)."""
    gs.say_heartbeat()
    gs.pump()
    gs.clock.advance(1.0)  # the next heartbeat is due now, not in a second of real time
    gs.expect("HEARTBEAT")


# -- identity and telemetry -------------------------------------------------------------
def test_heartbeat_has_arducopter_identity_and_armed_flag(rig):
    ap, server, gs, clock = rig
    hello(gs)
    hb = gs.expect("HEARTBEAT")
    assert (hb.type, hb.autopilot, hb.base_mode, hb.system_status) == (2, 3, 1, 3)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    ap.update(armed=True, custom_mode=3, system_status=4)
    clock.advance(1.0)
    hb = gs.expect("HEARTBEAT", lambda m: m.base_mode & 128)
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (129, 3, 4)


def test_telemetry_is_scaled_once_from_vehicle_status(rig):
    ap, server, gs, clock = rig
    hello(gs)
    s = ap.state
    gp = gs.expect("GLOBAL_POSITION_INT")
    assert gp.lat == round(s.lat_deg * 1e7) and gp.lon == round(s.lon_deg * 1e7)
    assert (gp.alt, gp.relative_alt) == (500_500, 12_500)
    assert (gp.vx, gp.vy, gp.vz, gp.hdg) == (100, -200, -50, 35000)
    att = gs.expect("ATTITUDE")
    assert att.roll == pytest.approx(0.1) and att.yaw == pytest.approx(math.radians(350), abs=1e-6)
    aq = gs.expect("ATTITUDE_QUATERNION")
    assert [aq.q1, aq.q2, aq.q3, aq.q4] == pytest.approx(s.quat_wxyz, abs=1e-6)
    st = gs.expect("SYS_STATUS")
    assert st.onboard_control_sensors_present == SENSORS
    assert st.onboard_control_sensors_health == SENSORS
    assert (st.voltage_battery, st.current_battery, st.battery_remaining) == (12340, 1550, 87)
    gps = gs.expect("GPS_RAW_INT")
    assert (gps.fix_type, gps.satellites_visible, gps.alt, gps.vel) == (3, 11, 500_000, 224)
    assert (gps.cog, gps.h_acc, gps.v_acc) == (29660, 1200, 2500)
    bat = gs.expect("BATTERY_STATUS")
    assert (bat.voltages[0], bat.voltages[1], bat.battery_remaining) == (12340, 65535, 87)
    hud = gs.expect("VFR_HUD")
    assert (hud.heading, hud.alt) == (350, pytest.approx(500.5))
    assert hud.groundspeed == pytest.approx(math.sqrt(5)) and hud.climb == pytest.approx(0.5)
    assert gs.expect("EXTENDED_SYS_STATE").landed_state == 1
    lp = gs.expect("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z) == pytest.approx(s.pos_ned_m)
    clock.advance(2.0)  # HOME_POSITION streams at 0.5 Hz
    home = gs.expect("HOME_POSITION")
    assert (home.latitude, home.longitude, home.altitude) == (473_977_420, 85_455_940, 488_000)
    # Home in the local frame: LOCAL_POSITION_NED minus where the vehicle is about home.
    assert abs(home.x) < 0.2 and abs(home.y) < 0.2 and abs(home.z) < 0.01


def counts_over(server, gs, clock, seconds: float) -> dict[str, int]:
    """How many of each message the server sends in `seconds` of 10 ms ticks."""
    gs.forget()
    clock.advance(0.0005)  # off the due instants, so rounding cannot move a send
    for _ in range(round(seconds / 0.01)):
        clock.advance(0.01)
        server.tick(clock())
    gs.pump()
    return dict(Counter(m.get_type() for m in gs.take_unread()))


def test_default_rates_follow_the_stream_table(rig):
    ap, server, gs, clock = rig
    hello(gs)
    counts = counts_over(server, gs, clock, 2.0)
    assert counts["ATTITUDE"] == 20 and counts["ATTITUDE_QUATERNION"] == 20
    assert counts["GLOBAL_POSITION_INT"] == 10 and counts["LOCAL_POSITION_NED"] == 10
    assert counts["GPS_RAW_INT"] == 4 and counts["VFR_HUD"] == 4
    assert counts["HEARTBEAT"] == 2 and counts["SYS_STATUS"] == 2
    assert counts["BATTERY_STATUS"] == 2 and counts["EXTENDED_SYS_STATE"] == 2


def test_set_message_interval_changes_disables_and_restores_a_stream(rig):
    ap, server, gs, clock = rig
    hello(gs)
    att = M.MAVLINK_MSG_ID_ATTITUDE
    assert gs.command_long(511, att, 500_000).result == 0  # 2 Hz
    assert counts_over(server, gs, clock, 2.0)["ATTITUDE"] == 4
    assert gs.command_long(511, att, -1).result == 0
    assert "ATTITUDE" not in counts_over(server, gs, clock, 1.0)
    assert gs.command_long(511, att, 0).result == 0  # default: 10 Hz
    assert counts_over(server, gs, clock, 1.0)["ATTITUDE"] == 10
    gs.send(M.MAVLink_command_long_message(1, 1, 510, 0, att, 0, 0, 0, 0, 0, 0))
    msg = gs.expect("MESSAGE_INTERVAL")
    assert (msg.message_id, msg.interval_us) == (att, 100_000)


def test_set_message_interval_refuses_unknown_messages_and_heartbeat_changes(rig):
    ap, server, gs, clock = rig
    hello(gs)
    assert gs.command_long(511, 9999, 100_000).result == 3  # UNSUPPORTED
    assert gs.command_long(511, 0, 100_000).result == 2  # heartbeat stays at 1 Hz
    assert gs.command_long(511, 30, -5).result == 2
    assert gs.expect("STATUSTEXT", lambda m: "1 Hz" in m.text)


def test_request_message_sends_autopilot_version_after_the_ack(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.forget()
    ack = gs.command_long(512, 148)
    assert ack.result == 0 and (ack.target_system, ack.target_component) == (255, 190)
    version = gs.expect("AUTOPILOT_VERSION")
    order = [
        m.get_type() for m in gs.received if m.get_type() in ("COMMAND_ACK", "AUTOPILOT_VERSION")
    ]
    assert order[-2:] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    caps = version.capabilities
    assert caps == CAPABILITIES | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST  # ArduPilot
    assert caps & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert caps & M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    assert caps & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert not caps & M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert gs.command_long(520, 1).result == 0  # the legacy request
    assert gs.expect("AUTOPILOT_VERSION").capabilities == caps


def test_request_message_home_is_answered_or_temporarily_rejected(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.forget()
    assert gs.command_long(512, 242).result == 0
    assert gs.expect("HOME_POSITION").latitude == round(HOME[0] * 1e7)
    assert gs.command_long(512, 33).result == 0
    assert gs.expect("GLOBAL_POSITION_INT")
    assert gs.command_long(512, 12345).result == 3
    ap.update(home=None)
    assert gs.command_long(512, 242).result == 1  # TEMPORARILY_REJECTED until home is set
    assert gs.command_long(410).result == 1


def test_home_position_is_sent_when_home_changes(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.forget()
    ap.update(home=(HOME[0] + 0.001, HOME[1], HOME[2] + 1.0))
    msg = gs.expect("HOME_POSITION", lambda m: m.altitude == 489_000, timeout_s=0.5)
    assert msg.latitude == round((HOME[0] + 0.001) * 1e7)


# -- commands -----------------------------------------------------------------------------
def test_command_long_goes_to_the_autopilot_and_is_acked_to_the_sender(rig):
    ap, server, gs, clock = rig
    hello(gs)
    ack = gs.command_long(400, 1, 0, 0, 0, 0, 0, 0)
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (400, 0, 255, 190)
    assert ap.called("command") == [("command", 400, (1.0, 0, 0, 0, 0, 0, 0), 0)]


def test_a_resent_command_gets_the_first_answer_again_and_is_not_run_twice(rig):
    # The ACK of a take-off lost on a lossy link: the ground station sends it again with
    # confirmation 1. Run again, the vehicle (now climbing) would refuse it.
    ap, server, gs, clock = rig
    hello(gs)
    assert gs.command_long(22, 0, 0, 0, math.nan, 0, 0, 10.0).result == 0
    ap.results[22] = CommandResult(2, "take-off refused: already flying")
    ack = gs.command_long(22, 0, 0, 0, math.nan, 0, 0, 10.0, confirmation=1)
    assert ack.result == 0
    assert len(ap.called("command")) == 1
    assert server.stats["commands_retransmitted"] == 1
    # a new command (confirmation 0), or other parameters, is run
    assert gs.command_long(22, 0, 0, 0, math.nan, 0, 0, 10.0).result == 2
    assert gs.command_long(22, 0, 0, 0, math.nan, 0, 0, 12.0, confirmation=1).result == 2
    assert len(ap.called("command")) == 3


def test_refused_command_is_acked_with_its_result_and_a_statustext_reason(rig):
    ap, server, gs, clock = rig
    hello(gs)
    ap.results[22] = CommandResult(2, "take-off refused: not armed")
    ack = gs.command_long(22, 0, 0, 0, math.nan, 0, 0, 10.0)
    assert ack.result == 2
    text = gs.expect("STATUSTEXT", lambda m: "take-off" in m.text)
    assert text.text == "take-off refused: not armed" and text.severity == 4
    ap.results[31010] = CommandResult(3)  # no reason given: the server names the command
    assert gs.command_long(31010).result == 3
    assert gs.expect("STATUSTEXT", lambda m: "31010" in m.text or "USER_1" in m.text)
    assert server.stats["commands_refused"] == 2


def test_command_int_positions_reach_the_autopilot_in_degrees(rig):
    ap, server, gs, clock = rig
    hello(gs)
    lat_e7, lon_e7 = 473_977_420, 85_455_940
    gs.send(
        M.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, -1, 1, 0, math.nan, lat_e7, lon_e7, 15.0)
    )
    ack = gs.expect("COMMAND_ACK", lambda m: m.command == 192)
    assert ack.result == 0 and ack.target_system == 255
    ((_, command, params, frame),) = ap.called("command")
    assert (command, frame) == (192, 6)
    assert params[4] == pytest.approx(47.397742, abs=1e-9)
    assert params[5] == pytest.approx(8.545594, abs=1e-9)
    assert params[6] == 15.0 and math.isnan(params[3])


def test_command_int_unset_position_is_nan(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.send(
        M.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, -1, 1, 0, 0, 2**31 - 1, 2**31 - 1, 20.0)
    )
    gs.expect("COMMAND_ACK", lambda m: m.command == 192)
    params = ap.called("command")[0][2]
    assert math.isnan(params[4]) and math.isnan(params[5])


def test_set_mode_message_goes_to_set_mode_and_is_acked(rig):
    ap, server, gs, clock = rig
    hello(gs)
    ap.mode_results[9] = CommandResult(2, "land refused: not flying")
    gs.send(M.MAVLink_set_mode_message(1, 1, 3))
    assert gs.expect("COMMAND_ACK", lambda m: m.command == 11).result == 0
    gs.send(M.MAVLink_set_mode_message(1, 1, 9))
    assert gs.expect("COMMAND_ACK", lambda m: m.command == 11).result == 2
    assert gs.expect("STATUSTEXT", lambda m: m.text == "land refused: not flying")
    assert ap.called("set_mode") == [("set_mode", 3), ("set_mode", 9)]


def test_messages_for_other_systems_or_components_are_ignored_and_counted(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.send(M.MAVLink_command_long_message(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    gs.send(M.MAVLink_command_long_message(1, 100, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    gs.send(M.MAVLink_set_mode_message(7, 1, 3))
    gs.send(M.MAVLink_param_request_list_message(3, 1))
    gs.pump(0.1)
    assert not gs.unread("COMMAND_ACK") and not gs.unread("PARAM_VALUE")
    assert ap.calls == []
    assert server.stats["other_system"] == 3 and server.stats["other_component"] == 1
    assert gs.command_long(400, 1, target=(0, 0)).result == 0  # broadcast is ours


def test_gcs_heartbeats_feed_the_link_loss_failsafe_and_others_do_not(rig):
    ap, server, gs, clock = rig
    gs.say_heartbeat(mav_type=6)
    gs.say_heartbeat(mav_type=2)  # another vehicle's heartbeat is not a ground station
    gs.pump(0.05)
    assert len(ap.heartbeats) == 1


def test_timesync_request_is_answered_with_its_ts1(rig):
    ap, server, gs, clock = rig
    gs.send(M.MAVLink_timesync_message(0, 123456789))
    answer = gs.expect("TIMESYNC")
    assert answer.ts1 == 123456789 and answer.tc1 > 0


# -- events -------------------------------------------------------------------------------
def test_events_become_statustext_item_reached_and_mission_current(rig):
    ap, server, gs, clock = rig
    hello(gs)
    ap.update(mission_total=5, mission_state=3)
    ap.events += [
        Event(kind="text", text="mode standby -> mission", severity=5),
        Event(kind="reached", seq=1),
        Event(kind="current", seq=2),
    ]
    text = gs.expect("STATUSTEXT", lambda m: "mission" in m.text)
    assert (text.text, text.severity) == ("mode standby -> mission", 5)
    assert gs.expect("MISSION_ITEM_REACHED").seq == 1
    cur = gs.expect("MISSION_CURRENT", lambda m: m.seq == 2)
    assert (cur.total, cur.mission_state) == (5, 3)


def test_long_statustext_is_sent_in_chunks(rig):
    ap, server, gs, clock = rig
    hello(gs)
    text = "".join(chr(65 + i % 26) for i in range(120))
    ap.events.append(Event(kind="text", text=text, severity=4))
    parts = [gs.expect("STATUSTEXT", lambda m: m.id != 0) for _ in range(3)]
    assert [p.chunk_seq for p in parts] == [0, 1, 2] and len({p.id for p in parts}) == 1
    assert "".join(p.text for p in parts) == text


def test_mission_current_is_sent_when_the_status_changes(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.forget()
    ap.update(mission_seq=3, mission_total=4, mission_state=3)
    cur = gs.expect("MISSION_CURRENT", lambda m: m.seq == 3, timeout_s=0.5)
    assert (cur.total, cur.mission_state) == (4, 3)


# -- links ----------------------------------------------------------------------------------
def test_udpout_sends_to_a_listening_ground_station_and_answers_it():
    ap, clock = FakeAutopilot(), Clock()
    gs = GroundStation(None, clock)
    server = make_server(ap, [f"udpout:127.0.0.1:{gs.address[1]}"])
    try:
        gs.server, gs.to = server, server.local_addresses[0]
        assert gs.expect("HEARTBEAT").autopilot == 3  # unasked: the ground station listens
        assert gs.command_long(400, 1).result == 0
    finally:
        gs.close()
        server.close()


def test_udpin_sends_to_every_recent_peer():
    ap, clock = FakeAutopilot(), Clock()
    server = make_server(ap, ["udpin:127.0.0.1:0", "udpin:127.0.0.1:0"])
    a = GroundStation(server, clock)
    b = GroundStation(server, clock, system=254, to=server.local_addresses[1])
    c = GroundStation(server, clock, system=253)
    try:
        for gs in (a, b, c):
            gs.say_heartbeat()
        for gs in (a, b, c):
            assert gs.expect("HEARTBEAT").type == 2
        assert sorted(len(link.peers) for link in server.links) == [1, 2]
        ack = b.command_long(400, 1)
        assert ack.target_system == 254
        a.pump(0.05)
        assert not a.unread("COMMAND_ACK")  # a reply goes to the sender only
    finally:
        for gs in (a, b, c):
            gs.close()
        server.close()


@pytest.mark.parametrize(
    "text",
    [
        "udp:1.2.3.4",
        "tcp:127.0.0.1:5760",
        "udpin::14550",
        "udpout:127.0.0.1:0",
        "udpin:127.0.0.1:x",
        "udpin:h:70000",
    ],
)
def test_bad_endpoint_strings_are_refused(text):
    with pytest.raises(ValueError, match="endpoint"):
        parse_endpoint(text)


def test_server_without_endpoints_is_refused():
    with pytest.raises(ValueError, match="endpoint"):
        GcsServer(FakeAutopilot(), [], params=ParamStore())
    with pytest.raises(ValueError, match="endpoint"):
        make_server(FakeAutopilot(), ["serial:/dev/ttyUSB0:57600"])


# -- bad input ------------------------------------------------------------------------------
def test_garbage_bad_crc_and_truncated_frames_are_counted_and_change_nothing(rig):
    ap, server, gs, clock = rig
    rng = random.Random(6)
    for _ in range(50):
        gs.send_raw(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    good = M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(gs.mav)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    gs.send_raw(bytes(bad_crc))
    gs.send_raw(good[:-5])  # truncated
    gs.send_raw(b"\xfd" + bytes(rng.randrange(256) for _ in range(40)))  # a bad header
    gs.pump(0.1)
    assert ap.calls == [] and not gs.unread("COMMAND_ACK")
    assert server.stats["malformed"] >= 52
    # The same ground station is still understood afterwards, in MAVLink 1 as well.
    assert gs.command_long(400, 1).result == 0
    gs.send(M.MAVLink_command_long_message(1, 1, 21, 0, 0, 0, 0, 0, 0, 0, 0), mavlink1=True)
    assert gs.expect("COMMAND_ACK", lambda m: m.command == 21).result == 0
    assert server.stats["handler_errors"] == 0


def test_gaps_in_a_senders_sequence_numbers_are_counted(rig):
    ap, server, gs, clock = rig
    hello(gs)
    gs.mav.seq = 100
    gs.say_heartbeat()
    gs.pump(0.05)
    assert server.stats["seq_gaps"] == 1


def test_a_handler_error_is_counted_and_the_server_keeps_serving(rig):
    ap, server, gs, clock = rig
    hello(gs)

    def broken(*args, **kwargs):
        raise RuntimeError("autopilot bug")

    ap.command = broken
    gs.send(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    gs.pump(0.05)
    assert server.stats["handler_errors"] == 1 and "autopilot bug" in server.last_error
    server.stats["handler_errors"] = 0  # seen; the fixture checks there are no others
    assert gs.command_long(511, 30, 200_000).result == 0


def test_ftp_requests_are_refused_at_once_so_clients_fall_back(rig):
    ap, server, gs, clock = rig
    open_ro = struct.pack("<HBBBBBBI", 7, 0, 4, 17, 0, 0, 0, 0) + b"@PARAM/param.pck"
    gs.send(M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(open_ro.ljust(251, b"\0"))))
    answer = gs.expect("FILE_TRANSFER_PROTOCOL")
    seq, _, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(answer.payload))
    assert (seq, opcode, size, req_opcode, answer.payload[12]) == (8, 129, 1, 4, 10)
    reset = struct.pack("<HBBBBBBI", 9, 0, 2, 0, 0, 0, 0, 0)
    gs.send(M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(reset.ljust(251, b"\0"))))
    assert gs.expect("FILE_TRANSFER_PROTOCOL").payload[3] == 128  # ACK
    assert (answer.target_system, answer.target_component) == (255, 190)
