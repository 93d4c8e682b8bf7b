"""The companion's ground-station server with signing: who may command, upload and set."""

from __future__ import annotations

import pytest
from gcs_server_fakes import Clock, FakeAutopilot, GroundStation, make_server  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink

from companion.params import ParamStore
from core.signing import KEY_BYTES, LinkSigning, SigningKey, attach

M = mavlink
KEY = SigningKey(bytes(range(KEY_BYTES)))
WRONG_KEY = SigningKey(bytes(KEY_BYTES))
ARM = M.MAV_CMD_COMPONENT_ARM_DISARM
HOME = (47.397742, 8.545594, 488.0)


def _store() -> ParamStore:
    store = ParamStore()
    store.register("WPNAV_SPEED", default=5.0, min=0.5, max=15.3, description="speed, m/s")
    return store


@pytest.fixture
def rig():
    """A server with a signed udpin link (0) and an unsigned one (1), and a client maker."""
    autopilot = FakeAutopilot()
    store = _store()
    signing = LinkSigning(KEY, link_id=0)
    server = make_server(
        autopilot,
        ["udpin:127.0.0.1:0", "udpin:127.0.0.1:0"],
        params=store,
        signing=[signing, None],
    )
    clock = Clock()
    clients: list[GroundStation] = []

    def client(key: SigningKey | None, *, link: int = 0, link_id: int = 5) -> GroundStation:
        gs = GroundStation(server, clock, to=server.local_addresses[link])
        if key is not None:
            attach(gs.mav, LinkSigning(key, link_id=link_id))
        clients.append(gs)
        return gs

    yield autopilot, store, server, signing, client
    for gs in clients:
        gs.close()
    server.close()


def _mission_upload(gs: GroundStation) -> None:
    gs.send(M.MAVLink_mission_count_message(1, 1, 1, 0))


def _item(seq: int) -> M.MAVLink_mission_item_int_message:
    lat, lon = round(HOME[0] * 1e7), round(HOME[1] * 1e7)
    return M.MAVLink_mission_item_int_message(1, 1, seq, 6, 16, 0, 1, 0, 0, 0, 0, lat, lon, 10, 0)


def test_a_signed_client_arms_uploads_and_sets_a_parameter(rig):
    autopilot, store, server, signing, client = rig
    gs = client(KEY)
    assert gs.command_long(ARM, 1).result == M.MAV_RESULT_ACCEPTED
    _mission_upload(gs)
    request = gs.expect("MISSION_REQUEST_INT")
    gs.send(_item(request.seq))
    assert gs.expect("MISSION_ACK").type == 0
    gs.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 7.5, 9))
    gs.expect("PARAM_VALUE", lambda m: m.param_id == "WPNAV_SPEED")
    assert store["WPNAV_SPEED"] == 7.5
    assert autopilot.called("command") and autopilot.called("replace_mission")
    assert server.stats["signing_rejected"] == 0


@pytest.mark.parametrize("key", [None, WRONG_KEY], ids=["unsigned", "wrong-key"])
def test_unsigned_and_wrongly_signed_clients_can_neither_arm_upload_nor_set(rig, key):
    autopilot, store, server, signing, client = rig
    gs = client(key)
    gs.send(M.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    _mission_upload(gs)
    gs.send(_item(0))
    gs.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 7.5, 9))
    gs.send(M.MAVLink_set_mode_message(1, 1, 4))
    gs.pump(0.2)
    assert autopilot.calls == []
    assert store["WPNAV_SPEED"] == 5.0
    assert not {"COMMAND_ACK", "MISSION_REQUEST_INT", "MISSION_ACK"} & set(gs.received_types())
    assert server.stats["signing_rejected"] == 5
    reason = "unsigned" if key is None else "bad_signature"
    assert signing.rejected[reason] == 5


def test_a_replayed_signed_command_is_refused_from_any_address(rig):
    autopilot, store, server, signing, client = rig
    gs = client(KEY)
    frame = M.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(gs.mav)
    gs.send_raw(frame)
    gs.expect("COMMAND_ACK")
    gs.send_raw(frame)  # the same bytes again
    other = client(None)  # another socket: another parser on the server side
    other.send_raw(frame)
    gs.pump(0.2)
    other.pump(0.1)
    assert len(autopilot.called("command")) == 1
    assert signing.rejected["replay"] == 2


def test_the_unsigned_link_takes_unsigned_commands_while_the_signed_link_refuses_them(rig):
    autopilot, store, server, signing, client = rig
    loopback = client(None, link=1)
    assert loopback.command_long(ARM, 1).result == M.MAV_RESULT_ACCEPTED
    radio = client(None, link=0)
    radio.send(M.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    radio.pump(0.2)
    assert len(autopilot.called("command")) == 1 and signing.rejected["unsigned"] == 1


def test_an_unsigned_heartbeat_passes_but_does_not_keep_the_link_loss_failsafe_away(rig):
    autopilot, store, server, signing, client = rig
    radio = client(None)
    radio.say_heartbeat()
    radio.pump(0.1)
    assert autopilot.heartbeats == [] and signing.accepted_unsigned == 1
    assert radio.address[1] in {port for _, port in server.links[0].peers}  # it gets telemetry
    gcs = client(KEY)
    gcs.say_heartbeat()
    gcs.pump(0.1)
    assert len(autopilot.heartbeats) == 1


def test_everything_the_companion_sends_on_a_signed_link_is_signed(rig):
    autopilot, store, server, signing, client = rig
    gs = client(KEY)
    gs.rx = attach(M.MAVLink(None), LinkSigning(KEY, allow_unsigned=frozenset()))
    gs.rx.robust_parsing = True
    gs.say_heartbeat()
    gs.command_long(ARM, 1)
    gs.pump(0.3)
    assert len(gs.received) >= 2 and all(m._signed for m in gs.received)
    assert gs.rx.signing.rejected_total == 0


def test_signing_needs_one_entry_per_endpoint():
    with pytest.raises(ValueError, match="one entry per endpoint"):
        make_server(FakeAutopilot(), ["udpin:127.0.0.1:0"], signing=[None, None])
