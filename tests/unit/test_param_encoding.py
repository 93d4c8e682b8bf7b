"""Integer parameters typed and encoded as the vehicle declares (issue 17).

The companion sends an integer parameter as MAV_PARAM_TYPE_INT32 and takes only whole
numbers for it; its AUTOPILOT_VERSION declares ArduPilot's cast encoding by default, or
PX4's bytewise one; the ground station reads that bit and encodes and decodes by it.
Before, 1.5 was accepted for FS_GCS_ACTION (now FS_GCS_ENABLE), and a bytewise INT32 2
(the float 2.8e-45) was stored as 2.8e-45, which switched the GCS failsafe off."""

from __future__ import annotations

import pytest
from gcs_fake_vehicle import FakeVehicle
from gcs_server_fakes import Clock, FakeAutopilot, GroundStation, make_server
from pymavlink.dialects.v20 import common as mavlink

from companion.autopilot import INTEGER_PARAMS, PARAMS
from companion.params import ParamStore
from core.mavlink import param_to_wire
from gcs.link import Link, Timing
from gcs.params import param_get, param_list, param_set

M = mavlink
INT32, REAL32 = M.MAV_PARAM_TYPE_INT32, M.MAV_PARAM_TYPE_REAL32
C_CAST = M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
BYTEWISE = M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE


def store_like_the_service() -> ParamStore:
    store = ParamStore()
    for spec in PARAMS.values():
        store.add(spec)
    assert {n for n in PARAMS if store.spec(n).integer} == INTEGER_PARAMS
    return store


@pytest.fixture(params=["cast", "bytewise"])
def vehicle(request):
    store = store_like_the_service()
    server = make_server(FakeAutopilot(), params=store, param_encoding=request.param)
    gs = GroundStation(server, Clock())
    yield request.param, store, gs
    gs.close()
    server.close()


def read(gs, name):
    gs.send(M.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    return gs.expect("PARAM_VALUE", lambda m: m.param_id == name)


def test_the_vehicle_declares_its_encoding_and_types_integer_parameters(vehicle):
    encoding, store, gs = vehicle
    assert gs.command_long(512, 148).result == 0
    caps = gs.expect("AUTOPILOT_VERSION").capabilities
    assert (bool(caps & C_CAST), bool(caps & BYTEWISE)) == (encoding == "cast", encoding != "cast")
    action = read(gs, "FS_GCS_ENABLE")
    assert action.param_type == INT32
    assert action.param_value == param_to_wire(1, INT32, encoding)  # exact: 1.4e-45 bytewise
    speed = read(gs, "WPNAV_SPEED")
    assert (speed.param_type, speed.param_value) == (REAL32, 500.0)  # cm/s


def test_a_set_in_the_declared_encoding_is_stored_as_the_integer(vehicle):
    encoding, store, gs = vehicle
    gs.send(M.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", param_to_wire(2, INT32, encoding),
                                        INT32))  # fmt: skip
    gs.expect("PARAM_VALUE", lambda m: m.param_id == "FS_GCS_ENABLE")
    assert store["FS_GCS_ENABLE"] == 2


def test_a_fraction_for_an_integer_parameter_is_refused():
    store = store_like_the_service()
    server = make_server(FakeAutopilot(), params=store)
    gs = GroundStation(server, Clock())
    try:
        gs.send(M.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", 1.5, REAL32))
        assert gs.expect("PARAM_VALUE").param_value == 1.0
        gs.expect("STATUSTEXT", lambda m: "not set" in m.text)
        # PX4's bytewise 2 sent to a vehicle that declares the cast: 2.8e-45, not an integer
        px4_two = param_to_wire(2, INT32, "bytewise")
        gs.send(M.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", px4_two, INT32))
        assert gs.expect("PARAM_VALUE").param_value == 1.0
        assert store["FS_GCS_ENABLE"] == 1
    finally:
        gs.close()
        server.close()


@pytest.mark.parametrize("encoding", ["cast", "bytewise"])
def test_the_ground_station_follows_the_encoding_the_vehicle_declares(encoding):
    raw = {n: param_to_wire(v, INT32, encoding) for n, v in (("FS_GCS_ENABLE", 1), ("N", 70000))}
    fake = FakeVehicle(param_encoding=encoding, params={
        "FS_GCS_ENABLE": (raw["FS_GCS_ENABLE"], INT32), "BIG": (raw["N"], INT32),
        "WPNAV_SPEED": (5.0, REAL32)}).start()  # fmt: skip
    fast = Timing(command_timeout_s=0.3, param_timeout_s=0.3)
    try:
        with Link(url=f"udpout:127.0.0.1:{fake.port}", timeout_s=3.0, timing=fast) as link:
            link.wait_vehicle()
            assert param_get(link, "FS_GCS_ENABLE").value == 1
            assert param_list(link)["BIG"].text == "70000"
            confirmed = param_set(link, "FS_GCS_ENABLE", 3)
            assert confirmed.value == 3 and confirmed.text == "3"
            assert link.param_encoding == encoding
    finally:
        fake.stop()
    sent = [v for name, v, _ in fake.log.param_sets if name == "FS_GCS_ENABLE"]
    assert sent == [param_to_wire(3, INT32, encoding)]
