"""``quad-sitl up --foxglove``: a real Foxglove WebSocket client (``websockets``; the
foxglove-sdk's server speaks the Foxglove WebSocket protocol under the subprotocol name
``foxglove.sdk.v1``, the same protocol as ``foxglove.websocket.v1`` renamed, and refuses
the old name alone) subscribes while a vehicle flies, decodes the
LocationFix and FrameTransform messages with protobuf from the advertised schemas, and
gets them at the rates the flight log has; a client that does not read does not slow
the vehicle. And docs/foxglove_layout.json is the one ``logs.layout`` builds, naming
channels that exist."""

from __future__ import annotations

import asyncio
import base64
import json
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import websockets
from conftest import python_module
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
from mcap.reader import make_reader
from sitl_helpers import TEST_IMU_HZ, short_mission

from sitl.procs import free_port

REPO = Path(__file__).resolve().parents[2]
SUBPROTOCOL = "foxglove.sdk.v1"
OFFERED = [SUBPROTOCOL, "foxglove.websocket.v1"]  # as Foxglove's app offers them
MESSAGE_DATA = 0x01  # binary opcode: subscription id u32, log time u64, payload
LISTEN_S = 12.0  # wall seconds of listening while the vehicle flies
MAX_LISTEN_S = 90.0
SPEED = 1.0  # real time: what a 2-core machine holds beside the other tests
WANTED = ("foxglove/gps", "foxglove/tf", "foxglove/mission", "foxglove/estimate_fix")


def _decoder(channel: dict):
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return lambda data: json_format.MessageToDict(cls.FromString(data))


async def _advertised(ws) -> dict[str, dict]:
    """topic -> channel, from the server's advertise messages (until WANTED are all in)."""
    channels: dict[str, dict] = {}
    deadline = time.monotonic() + 60
    while not set(WANTED) - {"foxglove/mission"} <= set(channels):
        assert time.monotonic() < deadline, f"advertised only {sorted(channels)}"
        frame = await asyncio.wait_for(ws.recv(), timeout=30)
        if isinstance(frame, str):
            message = json.loads(frame)
            if message.get("op") == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
    return channels


async def _clients(url: str) -> dict:
    async with (
        websockets.connect(url, subprotocols=OFFERED, max_size=None) as fast,
        websockets.connect(url, subprotocols=OFFERED, max_queue=1) as slow,
    ):
        assert fast.subprotocol == SUBPROTOCOL
        channels = await _advertised(fast)
        await _advertised(slow)
        subscriptions = [{"id": k, "channelId": channels[t]["id"]}
                         for k, t in enumerate(WANTED) if t in channels]  # fmt: skip
        everything = [{"id": k, "channelId": c["id"]} for k, c in enumerate(channels.values())]
        await fast.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        # the slow client takes everything and then reads nothing at all
        await slow.send(json.dumps({"op": "subscribe", "subscriptions": everything}))
        decoders = {k: (WANTED[k], _decoder(channels[WANTED[k]])) for k in range(len(WANTED))
                    if WANTED[k] in channels}  # fmt: skip
        received: dict[str, list] = {t: [] for t in WANTED}
        start = time.monotonic()
        # LISTEN_S at least, and until the ground station's upload has come (its start-up
        # on a busy machine takes seconds)
        while (time.monotonic() - start < LISTEN_S or not received["foxglove/mission"]) and (
            time.monotonic() - start < MAX_LISTEN_S
        ):
            try:
                frame = await asyncio.wait_for(fast.recv(), timeout=1.0)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                message = json.loads(frame)
                if message.get("op") == "advertise":  # e.g. foxglove/mission, later
                    for c in message["channels"]:
                        channels[c["topic"]] = c
                        if c["topic"] == "foxglove/mission":
                            k = WANTED.index("foxglove/mission")
                            decoders[k] = ("foxglove/mission", _decoder(c))
                            sub = [{"id": k, "channelId": c["id"]}]
                            await fast.send(json.dumps({"op": "subscribe", "subscriptions": sub}))
                continue
            assert frame[0] == MESSAGE_DATA
            sub_id, log_time_ns = struct.unpack_from("<IQ", frame, 1)
            topic, decode = decoders[sub_id]
            received[topic].append((time.monotonic(), log_time_ns, decode(frame[13:])))
    return received


def _file_counts(path: Path, first_ns: int, last_ns: int) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if first_ns <= message.log_time <= last_ns:
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def test_a_websocket_client_gets_location_fixes_and_transforms_while_a_vehicle_flies(
    spawn, tmp_path
):
    port = free_port()
    up = spawn([sys.executable, "-m", "sitl.cli", "up", "--speed", str(SPEED), "--imu-hz",
                TEST_IMU_HZ, "--foxglove", str(port), "--gcs", "udpout:127.0.0.1:9",
                "--out", str(tmp_path / "up")])  # fmt: skip
    url = up.wait_for(r"Foxglove live view (ws://127\.0\.0\.1:\d+)", timeout_s=120)[1]
    assert url == f"ws://127.0.0.1:{port}"
    gcs_port = up.wait_for(r"udpin:127\.0\.0\.1:(\d+) \(send first", timeout_s=10)[1]
    mission = str(short_mission(tmp_path))
    deadline = time.monotonic() + 90
    while True:  # until the vehicle has a position: before it, fly refuses the mission
        fly = spawn(python_module("gcs.cli", "--connect", f"udpout:127.0.0.1:{gcs_port}", "fly",
                                  mission))  # fmt: skip
        time.sleep(3.0)  # the upload and the take-off begin
        if fly.popen.poll() is None or time.monotonic() > deadline:
            break
    received = asyncio.run(_clients(url))
    fly.stop()
    up.popen.send_signal(signal.SIGINT)
    assert up.popen.wait(60) == 0, up.output
    log_path = Path(up.wait_for(r"log (\S+\.mcap)", timeout_s=5)[1])

    fixes, transforms = received["foxglove/gps"], received["foxglove/tf"]
    assert len(fixes) > 10 and len(transforms) > 100
    assert 40 < fixes[-1][2]["latitude"] < 60 and fixes[-1][2]["positionCovarianceType"]
    children = {t[2]["childFrameId"] for t in transforms}
    assert {"base_link_truth", "base_link_estimate"} <= children
    missions = received["foxglove/mission"]  # sent again every second; the last upload's
    assert missions, f"no mission on foxglove/mission; quad-gcs fly said:\n{fly.output[-1500:]}"
    features = json.loads(missions[-1][2]["geojson"])["features"]
    assert features[-1]["geometry"]["type"] == "LineString" and len(features) >= 4

    # the slow client did not slow the vehicle: simulated time kept up with the clock
    wall_s = transforms[-1][0] - transforms[0][0]
    sim_s = (transforms[-1][1] - transforms[0][1]) / 1e9
    assert sim_s > 0.75 * SPEED * wall_s, (sim_s, wall_s)
    # the expected rates: every message the flight file has in the same span of sim time
    for topic, got in (("foxglove/gps", fixes), ("foxglove/tf", transforms)):
        first_ns, last_ns = got[0][1], got[-1][1]
        in_file = _file_counts(log_path, first_ns, last_ns)[topic]
        assert len(got) >= 0.98 * in_file, (topic, len(got), in_file)


def test_the_shipped_foxglove_layout_is_current_and_names_channels_a_flight_log_has(tmp_path):
    built = subprocess.run(
        [sys.executable, "-m", "logs.layout"], cwd=REPO, capture_output=True, text=True
    )
    assert built.returncode == 0, built.stderr
    shipped = (REPO / "docs" / "foxglove_layout.json").read_text()
    assert json.loads(built.stdout) == json.loads(shipped), "python -m logs.layout > docs/..."
    layout = json.loads(shipped)
    panels, stack = [], [layout["content"]]
    while stack:
        node = stack.pop()
        if node.get("type") == "panel":
            panels.append(node)
        stack += [item["content"] for item in node.get("items", [])]
    assert {p["panelType"] for p in panels} >= {"Map", "ThreeDee", "Plot", "Log"}
    from logs.foxglove import DERIVED_FROM  # noqa: F401 (the channels the layout uses)

    topics = {"foxglove/log", "foxglove/estimate_fix"}
    for panel in panels:
        for series in panel["config"].get("paths", []):
            topics.add(series["value"].split(".", 1)[0])
    from core import schemas

    known = {f"quad/1/{t}" for t in schemas.TOPICS} | {
        "foxglove/log", "foxglove/estimate_fix", "foxglove/gps", "foxglove/mission"
    }  # fmt: skip
    assert topics <= known, topics - known
