"""ParamStore (bounds, callbacks, persistence) and the parameter protocol over real UDP."""

from __future__ import annotations

import json
import math

import pytest
from gcs_server_fakes import Clock, FakeAutopilot, GroundStation, make_server  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink

from companion.params import ParamError, ParamStore, float32

M = mavlink


def store_with(path=None) -> ParamStore:
    store = ParamStore(path=path)
    store.register(
        "GF_RADIUS_M",
        default=2000.0,
        min=10.0,
        max=50000.0,
        description="geofence radius about home, m",
    )
    store.register("WPNAV_SPEED", default=5.0, min=0.5, max=15.3, description="speed, m/s")
    store.register("EST_INDEX", default=2, min=0, max=4, integer=True, description="estimator")
    return store


# -- the store ------------------------------------------------------------------------------
def test_registered_params_have_defaults_order_and_specs():
    store = store_with()
    assert store.names() == ["GF_RADIUS_M", "WPNAV_SPEED", "EST_INDEX"]
    assert store["WPNAV_SPEED"] == 5.0 and len(store) == 3
    assert store.index_of("EST_INDEX") == 2 and store.name_at(0) == "GF_RADIUS_M"
    assert store.spec("GF_RADIUS_M").description.startswith("geofence")


def test_set_checks_bounds_whole_numbers_and_finiteness():
    store = store_with()
    assert store.set("WPNAV_SPEED", 7.5) == 7.5
    for name, value in [
        ("WPNAV_SPEED", 0.4),
        ("WPNAV_SPEED", 16.0),
        ("EST_INDEX", 1.5),
        ("EST_INDEX", math.nan),
        ("GF_RADIUS_M", math.inf),
    ]:
        with pytest.raises(ParamError, match=name):
            store.set(name, value)
    assert store["WPNAV_SPEED"] == 7.5 and store["EST_INDEX"] == 2
    with pytest.raises(ParamError, match="unknown"):
        store.set("NOPE", 1.0)


def test_the_float32_maximum_from_the_wire_is_accepted_and_clamped():
    store = store_with()
    wire = float32(15.3)
    assert wire > 15.3
    assert store.set("WPNAV_SPEED", wire) == 15.3


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(name="A" * 17, default=0, min=0, max=1),
        dict(name="HAS SPACE", default=0, min=0, max=1),
        dict(name="", default=0, min=0, max=1),
        dict(name="X", default=2, min=0, max=1),
        dict(name="X", default=0, min=1, max=0),
        dict(name="X", default=math.nan, min=0, max=1),
        dict(name="X", default=0.5, min=0, max=1, integer=True),
    ],
)
def test_bad_registrations_are_refused(kwargs):
    store = ParamStore()
    name = kwargs.pop("name")
    with pytest.raises(ParamError):
        store.register(name, description="d", **kwargs)


def test_a_name_cannot_be_registered_twice():
    store = store_with()
    with pytest.raises(ParamError, match="already"):
        store.register("EST_INDEX", default=0, min=0, max=4, description="again")


def test_callbacks_see_changes_and_may_refuse_them():
    store = store_with()
    seen = []

    def veto_slow(name, value):
        seen.append((name, value))
        if value < 1.0:
            raise ValueError("too slow for the wind")

    store.subscribe("WPNAV_SPEED", veto_slow)
    store.set("WPNAV_SPEED", 6.0)
    with pytest.raises(ParamError, match="too slow"):
        store.set("WPNAV_SPEED", 0.6)
    assert store["WPNAV_SPEED"] == 6.0
    assert seen == [("WPNAV_SPEED", 6.0), ("WPNAV_SPEED", 0.6), ("WPNAV_SPEED", 6.0)]


def test_values_persist_atomically_and_come_back_at_registration(tmp_path):
    path = tmp_path / "params.json"
    store = store_with(path)
    store.set("WPNAV_SPEED", 9.0)
    assert json.loads(path.read_text())["params"]["WPNAV_SPEED"] == 9.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.json"]  # no temp left
    again = store_with(path)
    assert again["WPNAV_SPEED"] == 9.0 and again["GF_RADIUS_M"] == 2000.0


def test_saved_values_out_of_bounds_are_ignored_and_unknown_ones_kept(tmp_path):
    path = tmp_path / "params.json"
    path.write_text(json.dumps({"version": 1, "params": {"WPNAV_SPEED": 99.0, "OLD_P": 3.0}}))
    store = store_with(path)
    assert store["WPNAV_SPEED"] == 5.0
    assert any("WPNAV_SPEED" in w for w in store.warnings)
    store.set("EST_INDEX", 3)
    assert json.loads(path.read_text())["params"]["OLD_P"] == 3.0


@pytest.mark.parametrize(
    "text",
    ["{not json", '{"version": 3, "params": {}}', "[1, 2]", '{"version": 1, "params": {"A": "x"}}'],
)
def test_an_unreadable_parameter_file_is_refused(tmp_path, text):
    path = tmp_path / "params.json"
    path.write_text(text)
    with pytest.raises(ParamError, match="params.json"):
        ParamStore(path=path)


# -- the protocol ---------------------------------------------------------------------------
@pytest.fixture
def rig(tmp_path):
    ap, clock = FakeAutopilot(), Clock()
    store = store_with(tmp_path / "params.json")
    for i in range(40):
        store.register(f"EXTRA_{i:02d}", default=i, min=0, max=100, description="filler")
    server = make_server(ap, params=store, param_rate_hz=200.0)
    gs = GroundStation(server, clock)
    yield store, server, gs, clock
    gs.close()
    server.close()
    assert server.stats["handler_errors"] == 0, server.last_error


def test_request_list_streams_every_value_with_index_and_count_paced(rig):
    store, server, gs, clock = rig
    gs.send(M.MAVLink_param_request_list_message(1, 1))
    gs.expect("PARAM_VALUE")
    gs.pump(0.02)
    assert len(gs.unread("PARAM_VALUE")) + 1 == 20  # one burst, not all 43 at once
    clock.advance(0.0501)  # 200 Hz: 10 more
    gs.pump()
    assert len(gs.unread("PARAM_VALUE")) + 1 == 30
    for _ in range(30):
        clock.advance(0.01)
        gs.pump()
    values = [m for m in gs.received if m.get_type() == "PARAM_VALUE"]
    assert [m.param_index for m in values] == list(range(43))
    assert {m.param_count for m in values} == {43}
    # an integer parameter is INT32 on the wire (issue 17), the others REAL32
    types = {m.param_id: m.param_type for m in values}
    assert types.pop("EST_INDEX") == 6 and set(types.values()) == {9}
    assert values[1].param_id == "WPNAV_SPEED" and values[1].param_value == 5.0
    assert values[42].param_id == "EXTRA_39" and values[42].param_value == 39.0


def test_request_read_by_name_and_by_index_and_unknown_is_not_answered(rig):
    store, server, gs, clock = rig
    gs.send(M.MAVLink_param_request_read_message(1, 1, b"EST_INDEX", -1))
    msg = gs.expect("PARAM_VALUE")
    assert (msg.param_id, msg.param_value, msg.param_index) == ("EST_INDEX", 2.0, 2)
    gs.send(M.MAVLink_param_request_read_message(1, 1, b"", 1))
    assert gs.expect("PARAM_VALUE").param_id == "WPNAV_SPEED"
    gs.send(M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1))
    gs.send(M.MAVLink_param_request_read_message(1, 1, b"", 999))
    gs.pump(0.05)
    assert not gs.unread("PARAM_VALUE") and server.stats["params_unknown"] == 2


def test_set_within_bounds_answers_the_new_value_and_persists(rig, tmp_path):
    store, server, gs, clock = rig
    gs.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 8.25, 9))
    msg = gs.expect("PARAM_VALUE")
    assert (msg.param_id, msg.param_value, msg.param_index, msg.param_count) == (
        "WPNAV_SPEED",
        8.25,
        1,
        43,
    )
    assert store["WPNAV_SPEED"] == 8.25
    saved = json.loads((tmp_path / "params.json").read_text())["params"]
    assert saved["WPNAV_SPEED"] == 8.25


def test_a_16_character_name_without_terminator_works(rig):
    store, server, gs, clock = rig
    store.register("ABCDEFGHIJKLMNOP", default=1, min=0, max=2, description="full width")
    gs.send(M.MAVLink_param_set_message(1, 1, b"ABCDEFGHIJKLMNOP", 2.0, 9))
    assert gs.expect("PARAM_VALUE").param_id == "ABCDEFGHIJKLMNOP"
    assert store["ABCDEFGHIJKLMNOP"] == 2.0


def test_set_out_of_bounds_answers_the_unchanged_value_and_a_reason(rig):
    store, server, gs, clock = rig
    gs.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 40.0, 9))
    msg = gs.expect("PARAM_VALUE")
    assert (msg.param_id, msg.param_value) == ("WPNAV_SPEED", 5.0)
    text = gs.expect("STATUSTEXT")
    assert "WPNAV_SPEED" in text.text and text.severity == 4
    gs.send(M.MAVLink_param_set_message(1, 1, b"EST_INDEX", 2.5, 9))
    assert gs.expect("PARAM_VALUE").param_value == 2.0
    assert store["WPNAV_SPEED"] == 5.0 and server.stats["params_rejected"] == 2


def test_set_of_an_unknown_name_answers_a_reason_only(rig):
    store, server, gs, clock = rig
    gs.send(M.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, 9))
    assert "NOPE" in gs.expect("STATUSTEXT").text
    assert not gs.unread("PARAM_VALUE")


def test_a_set_from_one_station_reaches_every_station(rig):
    store, server, gs, clock = rig
    other = GroundStation(server, clock, system=254)
    try:
        other.say_heartbeat()
        other.pump()
        gs.send(M.MAVLink_param_set_message(1, 1, b"GF_RADIUS_M", 750.0, 9))
        assert gs.expect("PARAM_VALUE").param_value == 750.0
        assert other.expect("PARAM_VALUE").param_value == 750.0
    finally:
        other.close()
