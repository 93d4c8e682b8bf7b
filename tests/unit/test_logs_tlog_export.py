"""MAVLink in the flight log: each frame's fields decoded as JSON beside the raw frame, and
``quad-logs export --tlog`` writing a tlog that pymavlink reads back with the same
messages; a topic with no rows is an error, not an empty file."""

from __future__ import annotations

import json

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from core import bus
from core.mavlink import mavlink_fields
from logs.cli import main
from logs.reader import read_log
from logs.recorder import Recorder, RecorderConfig

START_NS = 1_700_000_000 * 10**9


def _frames() -> list[tuple[str, mavlink.MAVLink_message, bytes]]:
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    out = []
    for k in range(20):
        hb = mavlink.MAVLink_heartbeat_message(2, 3, 129, 3, 4, 3)
        out.append(("tx", hb, hb.pack(vehicle)))
        att = mavlink.MAVLink_attitude_message(k * 100, 0.01 * k, -0.02, 1.5, 0.1, 0.0, -0.1)
        out.append(("tx", att, att.pack(vehicle)))
    text = mavlink.MAVLink_statustext_message(6, b"reached item 1")
    out.append(("tx", text, text.pack(vehicle)))
    param = mavlink.MAVLink_param_value_message(b"WPNAV_RADIUS", 2.0, 9, 120, 7)
    out.append(("tx", param, param.pack(vehicle)))
    count = mavlink.MAVLink_mission_count_message(1, 1, 2, 0)
    out.append(("rx", count, count.pack(gcs)))
    for seq in range(2):
        item = mavlink.MAVLink_mission_item_int_message(
            1, 1, seq, 3, 16, 0, 1, 0, 2, 0, 0, 473977420 + seq * 1000, 85455940, 10.0, 0
        )
        out.append(("rx", item, item.pack(gcs)))
    return out


@pytest.fixture
def mavlink_log(tmp_path):
    """A log with a mavlink channel written by the recorder, as the companion publishes."""
    clock = {"ns": START_NS}
    recorder = Recorder(session=None, config=RecorderConfig(out_dir=tmp_path),
                        clock_ns=lambda: clock["ns"])  # fmt: skip
    frames = _frames()
    for i, (direction, msg, frame) in enumerate(frames):
        payload = bus.mavlink_frame_payload(
            frame=frame,
            direction=direction,
            link="udp:test",
            msg_name=msg.get_type(),
            fields=mavlink_fields(msg),
        )
        message = bus.encode_message("quad.mavlink/1", 1_000_000 + i * 10_000, payload)
        clock["ns"] = START_NS + i * 20_000_000  # the wall clock of the arrival
        recorder.record("quad/m1/mavlink", message, clock["ns"])  # fmt: skip
    (summary,) = recorder.close().files
    return summary.path, frames


def test_each_frame_is_kept_raw_and_decoded_with_pymavlinks_names(mavlink_log):
    path, frames = mavlink_log
    topic = read_log(path).topic("mavlink")
    assert list(topic["msg_name"]) == [m.get_type() for _, m, _ in frames]
    for fields, (_, msg, _) in zip(topic["fields"], frames, strict=True):
        expected = {k: v for k, v in msg.to_dict().items() if k != "mavpackettype"}
        assert fields == json.loads(json.dumps(expected))  # as JSON carries them
    assert topic["fields"][len(frames) - 5]["text"] == "reached item 1"
    assert topic["fields"][len(frames) - 4]["param_id"] == "WPNAV_RADIUS"


def test_a_tlog_export_reads_back_in_pymavlink_with_the_same_messages(mavlink_log, tmp_path):
    path, frames = mavlink_log
    out = tmp_path / "flight.tlog"
    assert main(["export", str(path), "--tlog", str(out)]) == 0
    connection = mavutil.mavlink_connection(str(out), dialect="ardupilotmega")
    read = []
    while (msg := connection.recv_match()) is not None:
        read.append(msg)
    assert [m.get_type() for m in read] == [m.get_type() for _, m, _ in frames]
    parser = mavlink.MAVLink(None)  # the frames as sent, decoded (float32 on the wire)
    for got, (_, _, frame) in zip(read, frames, strict=True):
        (sent,) = parser.parse_buffer(frame)
        assert got.to_dict() == sent.to_dict()
        assert got.get_msgbuf() == frame
    # the time of each frame is the wall clock of its arrival at the recorder
    assert [round(m._timestamp, 3) for m in read] == [
        round((START_NS + i * 20_000_000) / 1e9, 3) for i in range(len(frames))
    ]


def test_an_export_of_a_topic_with_no_rows_is_an_error_not_an_empty_file(tmp_path, capsys):
    recorder = Recorder(session=None, config=RecorderConfig(out_dir=tmp_path),
                        clock_ns=lambda: START_NS)  # fmt: skip
    recorder.record("quad/e1/mode", b'{"schema":"quad.mode/1","mode":"AUTO"}', START_NS)
    recorder.record("quad/e1/event", bus.encode_message(
        "quad.event/1", 5, {"severity": "info", "text": "hello"}), START_NS)  # fmt: skip
    (summary,) = recorder.close().files
    out = tmp_path / "mode.csv"
    assert main(["export", str(summary.path), "--topic", "mode", "--csv", str(out)]) == 2
    error = capsys.readouterr().err
    assert "no rows to export" in error and "mode" in error and not out.exists()
    assert main(["export", str(summary.path), "--tlog", str(tmp_path / "x.tlog")]) == 2
    assert "no topic 'mavlink'" in capsys.readouterr().err
    assert not (tmp_path / "x.tlog").exists()
