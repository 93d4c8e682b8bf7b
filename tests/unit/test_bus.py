"""core.bus and core.schemas: sessions on loopback, keys, encoding, the topic schemas."""

import base64
import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from core import bus, schemas
from logs import synthetic

REPO = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# Prints, as JSON, the local addresses of the TCP listeners and bound UDP sockets that
# belong to this process after opening a session with the given keyword arguments.
_SOCKETS_SCRIPT = r"""
import json, os, sys, time
from core import bus
session = bus.open_session(**json.loads(sys.argv[1]))
time.sleep(0.3)
inodes = set()
for fd in os.listdir("/proc/self/fd"):
    try:
        link = os.readlink(f"/proc/self/fd/{fd}")
    except OSError:
        continue
    if link.startswith("socket:["):
        inodes.add(link[8:-1])
found = []
for table in ("tcp", "tcp6", "udp", "udp6"):
    for line in open(f"/proc/net/{table}").read().splitlines()[1:]:
        f = line.split()
        listening = table.startswith("udp") or f[3] == "0A"
        if f[9] in inodes and listening:
            found.append([table, f[1].split(":")[0]])
print(json.dumps(found))
session.close()
"""

_LOOPBACK_HEX = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1


def _bound_addresses(**session_kwargs) -> list[list[str]]:
    out = subprocess.run(
        [sys.executable, "-c", _SOCKETS_SCRIPT, json.dumps(session_kwargs)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    )
    return json.loads(out.stdout)


def test_session_without_endpoints_opens_no_listener_at_all():
    assert _bound_addresses() == []


def test_connecting_session_listens_on_loopback_only():
    bound = _bound_addresses(connect=[f"tcp/127.0.0.1:{_free_port()}"])
    assert bound, "a connecting peer listens on loopback for its gossip peers"
    assert all(address in _LOOPBACK_HEX for _, address in bound), bound


def test_socket_check_sees_an_explicit_non_loopback_listener():
    # The check above can fail: an explicit wildcard listener shows up as non-loopback.
    bound = _bound_addresses(listen=["tcp/0.0.0.0:0"])
    assert any(address not in _LOOPBACK_HEX for _, address in bound), bound


def _receive(session, key_expr: str, count: int):
    received, done = [], threading.Event()

    def on_sample(sample):
        received.append((str(sample.key_expr), sample.payload.to_bytes()))
        if len(received) >= count:
            done.set()

    return session.declare_subscriber(key_expr, on_sample), received, done


def test_two_loopback_sessions_exchange_a_telemetry_message():
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    listener = bus.open_session(listen=[endpoint])
    talker = bus.open_session(connect=[endpoint])
    try:
        subscriber, received, done = _receive(listener, bus.subscription_key("v7"), 1)
        publisher = bus.TelemetryPublisher(talker, "v7")
        payload = {"mode": "GUIDED", "armed": True, "landed": False}
        for _ in range(100):  # until the subscription has reached the talker
            publisher.publish("mode", payload, time_us=42)
            if done.wait(0.1):
                break
        assert done.is_set()
        key, data = received[0]
        assert key == "quad/v7/mode"
        assert bus.decode_message(data) == {"schema": "quad.mode/1", "time_us": 42, **payload}
        subscriber.undeclare()
        publisher.close()
    finally:
        talker.close()
        listener.close()


def test_peers_meeting_at_one_endpoint_reach_each_other_through_gossip():
    hub_endpoint = f"tcp/127.0.0.1:{_free_port()}"
    hub = bus.open_session(listen=[hub_endpoint])
    a = bus.open_session(connect=[hub_endpoint])
    b = bus.open_session(connect=[hub_endpoint])
    try:
        subscriber, received, done = _receive(b, "quad/**", 1)
        publisher = bus.TelemetryPublisher(a, "v1")
        for _ in range(100):
            publisher.publish("event", {"severity": "info", "text": "hi"}, time_us=1)
            if done.wait(0.1):
                break
        assert done.is_set(), "a's messages never reached b"
        subscriber.undeclare()
    finally:
        for session in (b, a, hub):
            session.close()


class _CountingSession:
    """Counts declare_publisher calls; its publishers keep what is put."""

    def __init__(self):
        self.declared: list[str] = []
        self.puts: list[bytes] = []

    def declare_publisher(self, key, **_kw):
        self.declared.append(key)
        outer = self

        class _Publisher:
            def put(self, data):
                outer.puts.append(data)

            def undeclare(self):
                pass

        return _Publisher()


def test_publisher_declares_each_topic_once_and_reuses_it():
    session = _CountingSession()
    publisher = bus.TelemetryPublisher(session, "v1")
    for i in range(3):
        publisher.publish("actuators", {"pulse_ms": [1.7] * 4}, time_us=i)
        publisher.publish("mode", {"mode": "LAND", "armed": True, "landed": False}, time_us=i)
    assert session.declared == ["quad/v1/actuators", "quad/v1/mode"]
    assert len(session.puts) == 6


def test_held_messages_go_out_in_order_when_due_when_full_and_on_close():
    session = _CountingSession()
    publisher = bus.TelemetryPublisher(session, "v1", hold_s=0.05)
    publisher.publish("actuators", {"pulse_ms": [1.7] * 4}, time_us=1)
    publisher.publish("mode", {"mode": "LAND", "armed": True, "landed": False}, time_us=2)
    publisher.flush_due()
    assert session.puts == []  # held: the oldest is younger than 50 ms
    time.sleep(0.06)
    publisher.flush_due()
    assert [json.loads(d)["time_us"] for d in session.puts] == [1, 2]
    for i in range(bus.TelemetryPublisher.HOLD_MAX):  # a full hold goes out at once
        publisher.publish("actuators", {"pulse_ms": [1.7] * 4}, time_us=10 + i)
    assert len(session.puts) == 2 + bus.TelemetryPublisher.HOLD_MAX
    publisher.publish("actuators", {"pulse_ms": [1.7] * 4}, time_us=999)
    publisher.close()  # nothing held is lost at the end
    assert [json.loads(d)["time_us"] for d in session.puts[2:]] == [
        *range(10, 10 + bus.TelemetryPublisher.HOLD_MAX),
        999,
    ]
    with pytest.raises(ValueError, match="hold_s"):
        bus.TelemetryPublisher(session, "v1", hold_s=-1.0)


def test_encoding_puts_schema_and_time_first_and_turns_nan_and_numpy_into_json():
    data = bus.encode_message(
        "quad.sensors.imu/1",
        7,
        {"gyro_rad_s": np.array([0.0, np.nan, 1.5]), "accel_mps2": [0, 0, float("inf")]},
    )
    assert data.startswith(b'{"schema":"quad.sensors.imu/1","time_us":7,')
    message = json.loads(data)
    assert message["gyro_rad_s"] == [0.0, None, 1.5]
    assert message["accel_mps2"] == [0, 0, None]


@pytest.mark.parametrize("time_us", [-1, 1.5, True, None])
def test_encoding_rejects_a_bad_time(time_us):
    with pytest.raises(ValueError, match="time_us"):
        bus.encode_message("quad.mode/1", time_us, {})


def test_encoding_rejects_a_payload_that_sets_the_common_fields():
    with pytest.raises(ValueError, match="schema"):
        bus.encode_message("quad.mode/1", 0, {"schema": "x"})


def test_unknown_topics_and_bad_vehicle_ids_are_rejected():
    with pytest.raises(ValueError, match="unknown telemetry topic 'sensors/lidar'"):
        bus.telemetry_key("v1", "sensors/lidar")
    for vehicle_id in ("", "a/b", "a*", "x" * 65, "ä"):
        with pytest.raises(ValueError, match="vehicle id"):
            bus.TelemetryPublisher(_CountingSession(), vehicle_id)


def test_keys_parse_back_into_vehicle_and_topic():
    for topic in schemas.TOPICS:
        assert bus.parse_key(bus.telemetry_key("uav-2", topic)) == ("uav-2", topic)
    for key in ("quad/v1", "other/v1/mode", "quad//mode"):
        with pytest.raises(ValueError):
            bus.parse_key(key)
    assert bus.subscription_key() == "quad/**"
    assert bus.subscription_key("v1") == "quad/v1/**"


def test_decoding_rejects_what_is_not_a_telemetry_message():
    for data in (b"not json", b"[1, 2]", b'{"time_us": 1}', b"\xff\xfe"):
        with pytest.raises(ValueError, match="not a"):
            bus.decode_message(data)


def test_session_options_are_checked():
    with pytest.raises(ValueError, match="mode"):
        bus.session_config(mode="router")
    with pytest.raises(ValueError, match="client session needs"):
        bus.session_config(mode="client")
    with pytest.raises(ValueError, match="cannot listen"):
        bus.session_config(mode="client", connect=["tcp/127.0.0.1:1"], listen=["tcp/127.0.0.1:2"])
    with pytest.raises(ValueError, match="list of endpoints"):
        bus.session_config(connect="tcp/127.0.0.1:1")
    with pytest.raises(ValueError, match="is not like"):
        bus.session_config(listen=["127.0.0.1:7447"])


def test_mavlink_payload_carries_the_frame_bytes_in_base64():
    frame = bytes(range(21))
    payload = bus.mavlink_frame_payload(frame=frame, direction="rx", link="udp:x", msg_name="M")
    assert base64.b64decode(payload["data_b64"]) == frame
    with pytest.raises(ValueError, match="direction"):
        bus.mavlink_frame_payload(frame=frame, direction="in", link="udp:x", msg_name="M")


def test_every_topic_schema_is_a_valid_json_schema_with_a_versioned_id():
    required_topics = {
        "sensors/imu",
        "sensors/gps",
        "sensors/sonar",
        "sensors/baro",
        "truth",
        "estimate/attitude",
        "estimate/position",
        "setpoint",
        "actuators",
        "mode",
        "event",
        "mavlink",
        "meta",
    }
    assert required_topics <= set(schemas.TOPICS)
    for topic, topic_schema in schemas.TOPICS.items():
        jsonschema.Draft202012Validator.check_schema(topic_schema.json_schema())
        assert topic_schema.schema_id == f"quad.{topic.replace('/', '.')}/1"
        assert json.loads(topic_schema.json_schema_bytes()) == topic_schema.json_schema()


def test_synthetic_messages_of_every_topic_validate_against_their_schema():
    for topic, topic_schema in schemas.TOPICS.items():
        message = json.loads(
            bus.encode_message(topic_schema.schema_id, 5, synthetic.synthetic_payload(topic, 1.0))
        )
        jsonschema.validate(message, topic_schema.json_schema())


def test_schemas_reject_wrong_lengths_missing_fields_and_other_schema_ids():
    schema = schemas.schema_for("truth").json_schema()
    good = {"schema": "quad.truth/1", "time_us": 0, **synthetic.synthetic_payload("truth", 0)}
    jsonschema.validate(good, schema)
    for bad in (
        {**good, "quat_wxyz": [1, 0, 0]},
        {k: v for k, v in good.items() if k != "lat_deg"},
        {**good, "schema": "quad.truth/2"},
        {**good, "time_us": -5},
    ):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)
    event = schemas.schema_for("event").json_schema()
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(
            {"schema": "quad.event/1", "time_us": 0, "severity": "loud", "text": ""}, event
        )


def test_telemetry_doc_holds_the_current_generated_table():
    doc = (REPO / "docs" / "TELEMETRY.md").read_text()
    assert schemas.telemetry_table() in doc
