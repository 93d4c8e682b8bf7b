"""The recorder, `quad-logs info` and `recover`: real recorder and publisher processes on
loopback, files read back with mcap's own readers."""

import itertools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import jsonschema
import pytest
from conftest import Proc, python_module
from foxglove import messages as foxglove_sdk_messages
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import IndexType, Writer

from core import bus, schemas
from core.errors import StorageError
from logs import synthetic
from logs.flight_file import FlightFile
from logs.reading import TAIL_ERRORS
from logs.recorder import Recorder, RecorderConfig

REPO = Path(__file__).resolve().parents[2]

# The field names of the Foxglove schema reference (docs.foxglove.dev message schemas).
FOXGLOVE_FIELDS = {
    "foxglove.LocationFix": {
        "timestamp",
        "frame_id",
        "latitude",
        "longitude",
        "altitude",
        "position_covariance",
        "position_covariance_type",
    },
    "foxglove.FrameTransform": {
        "timestamp",
        "parent_frame_id",
        "child_frame_id",
        "translation",
        "rotation",
    },
    "foxglove.PoseInFrame": {"timestamp", "frame_id", "pose"},
    "foxglove.Log": {"timestamp", "level", "message", "name", "file", "line"},
}


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _record(spawn, out: Path, endpoint: str, *extra: str):
    recorder = spawn(
        python_module("logs.cli", "record", "--out", str(out), "--listen", endpoint, *extra)
    )
    recorder.wait_for(r"^recording quad/\S+ -> ")
    return recorder


def _publish(endpoint: str, *args: str, timeout_s: float = 60) -> dict:
    done = subprocess.run(
        python_module("logs.synthetic", "--connect", endpoint, "--block", *args),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _read_all(path: Path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = list(reader.iter_messages())
        metadata = list(reader.iter_metadata())
    return summary, messages, metadata


def _stream_messages(path: Path):
    """(channel topic, message) pairs a streaming reader gets from a possibly cut file."""
    channels, pairs = {}, []
    with open(path, "rb") as f:
        records = StreamReader(f).records
        try:
            for record in records:
                if type(record).__name__ == "Channel":
                    channels[record.id] = record.topic
                elif type(record).__name__ == "Message":
                    pairs.append((channels[record.channel_id], record))
        except TAIL_ERRORS:
            pass  # the cut-off tail
    return pairs


def _quad_logs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        python_module("logs.cli", *args), cwd=REPO, capture_output=True, text=True, timeout=60
    )


ROUNDS = 150


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One recording of every topic (ROUNDS rounds) by the real recorder, ended by SIGTERM."""
    out = tmp_path_factory.mktemp("flights")
    endpoint = _endpoint()
    recorder = Proc(
        python_module(
            "logs.cli", "record", "--out", str(out), "--listen", endpoint, "--meta", "seed=11"
        )
    )
    try:
        recorder.wait_for(r"^recording quad/\*\* -> ")
        published = _publish(endpoint, "--vehicle", "rec1", "--rate", "300", "--count", str(ROUNDS))
        time.sleep(0.5)
        code = recorder.stop(signal.SIGTERM)
    finally:
        recorder.stop(signal.SIGKILL)
    assert code == 0, recorder.output
    (path,) = out.glob("rec1_*.mcap")
    return {"path": path, "published": published, "output": recorder.output}


def test_recorder_writes_every_published_message_on_one_channel_per_key(recorded):
    summary, messages, _ = _read_all(recorded["path"])
    assert summary is not None, "SIGTERM must finish the file with its summary"
    seen = {}
    for _, channel, message in messages:
        if channel.topic.startswith("quad/"):
            seen.setdefault(channel.topic, []).append(json.loads(message.data)["time_us"])
    expected_keys = {f"quad/rec1/{topic}" for topic in schemas.TOPICS}
    assert set(seen) == expected_keys
    period_us = int(1e6 / 300)
    for key, times in seen.items():
        want = [0] if key.endswith("/meta") else [i * period_us for i in range(ROUNDS)]
        assert sorted(times) == want, key
    assert sum(len(t) for t in seen.values()) == recorded["published"]["published"]
    topics = [c.topic for c in summary.channels.values()]
    assert len(topics) == len(set(topics)), "one channel per key"
    assert f"wrote {recorded['path']}" in recorded["output"]


def _protobuf_class(schema):
    """The message class of a protobuf schema (a FileDescriptorSet), by protobuf itself."""
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def _foxglove_messages(path: Path) -> dict:
    """(channel topic, schema name) -> the derived messages, decoded as dicts."""
    _, messages, _ = _read_all(path)
    classes, derived = {}, {}
    for schema, channel, message in messages:
        if channel.topic.startswith("foxglove/"):
            if schema.name not in classes:
                classes[schema.name] = _protobuf_class(schema)
            decoded = json_format.MessageToDict(
                classes[schema.name].FromString(message.data),
                preserving_proto_field_name=True,
                always_print_fields_with_no_presence=True,
            )
            decoded["log_time"] = message.log_time
            derived.setdefault((channel.topic, schema.name), []).append(decoded)
    return derived


def test_recorded_messages_validate_against_the_schema_registered_in_the_file(recorded):
    _, messages, _ = _read_all(recorded["path"])
    validators = {}
    for schema, channel, message in messages:
        if channel.topic.startswith("foxglove/"):
            continue  # protobuf, below
        assert channel.message_encoding == "json"
        assert schema is not None and schema.encoding == "jsonschema", channel.topic
        if schema.name not in validators:
            validators[schema.name] = jsonschema.Draft202012Validator(json.loads(schema.data))
        validators[schema.name].validate(json.loads(message.data))
    assert {t.schema_id for t in schemas.TOPICS.values()} <= set(validators)


def test_foxglove_channels_carry_the_foxglove_sdks_own_schemas(recorded):
    _, messages, _ = _read_all(recorded["path"])
    seen = {}
    for schema, channel, _ in messages:
        if channel.topic.startswith("foxglove/"):
            assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
            seen[schema.name] = schema.data
    assert set(seen) == set(FOXGLOVE_FIELDS)
    for name, data in seen.items():
        shipped = getattr(foxglove_sdk_messages, name.split(".")[1]).get_schema()
        assert (shipped.name, bytes(shipped.data)) == (name, data)
        fields = set(
            _protobuf_class(SimpleNamespace(name=name, data=data)).DESCRIPTOR.fields_by_name
        )
        assert FOXGLOVE_FIELDS[name] <= fields, name


def test_foxglove_messages_are_derived_with_foxglove_field_values(recorded):
    derived = _foxglove_messages(recorded["path"])
    assert set(derived) == {
        ("foxglove/gps", "foxglove.LocationFix"),
        ("foxglove/estimate_fix", "foxglove.LocationFix"),
        ("foxglove/tf", "foxglove.FrameTransform"),
        ("foxglove/pose_truth", "foxglove.PoseInFrame"),
        ("foxglove/pose_estimate", "foxglove.PoseInFrame"),
        ("foxglove/log", "foxglove.Log"),
    }
    fix = derived[("foxglove/gps", "foxglove.LocationFix")][0]
    assert 47.39 < fix["latitude"] < 47.41 and 8.54 < fix["longitude"] < 8.55
    assert fix["position_covariance"][0] == pytest.approx(1.5**2)  # eph_m squared, ENU
    assert len(derived[("foxglove/gps", "foxglove.LocationFix")]) == ROUNDS  # every fix
    transforms = derived[("foxglove/tf", "foxglove.FrameTransform")]
    assert (transforms[0]["parent_frame_id"], transforms[0]["child_frame_id"]) == ("enu", "ned")
    assert transforms[0]["rotation"]["x"] == pytest.approx(math.sqrt(0.5))
    children = {t["child_frame_id"] for t in transforms[1:]}
    assert children == {"base_link_truth", "base_link_estimate"}
    logs = derived[("foxglove/log", "foxglove.Log")]
    assert len(logs) == ROUNDS and logs[0]["level"] == "INFO"  # every event, info = 2
    # poses are thinned to 50 Hz of sample time; the bus sent 300 Hz
    poses = derived[("foxglove/pose_truth", "foxglove.PoseInFrame")]
    intervals_ns = [b["log_time"] - a["log_time"] for a, b in itertools.pairwise(poses)]
    assert min(intervals_ns) >= 20_000_000 and len(poses) >= ROUNDS / 8


def test_metadata_comes_from_the_meta_topic_and_the_command_line(recorded):
    _, _, metadata = _read_all(recorded["path"])
    by_name = {m.name: m.metadata for m in metadata}
    assert set(by_name) == {"recorder", "meta/synthetic"}
    assert by_name["recorder"]["vehicle"] == "rec1"
    assert by_name["recorder"]["seed"] == "11"
    assert by_name["recorder"]["software_version"]
    meta = by_name["meta/synthetic"]
    assert meta["seed"] == "1" and meta["estimator"] == "synthetic"
    assert meta["parameters.mass_kg"] == "2.26"


def test_info_reports_duration_channels_rates_and_metadata(recorded):
    done = _quad_logs("info", str(recorded["path"]), "--json")
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert info["has_summary"] is True
    channels = {c["topic"]: c for c in info["channels"]}
    assert channels["quad/rec1/sensors/imu"]["message_count"] == ROUNDS
    assert channels["quad/rec1/sensors/imu"]["rate_hz"] == pytest.approx(300, rel=0.5)
    assert channels["quad/rec1/meta"]["rate_hz"] is None
    _, messages, _ = _read_all(recorded["path"])
    assert info["message_count"] == len(messages)
    assert 0 < info["duration_s"] < 30
    assert {m["name"] for m in info["metadata"]} == {"recorder", "meta/synthetic"}
    text = _quad_logs("info", str(recorded["path"]))
    assert text.returncode == 0
    assert "quad/rec1/sensors/imu" in text.stdout and "duration" in text.stdout


def test_info_scans_a_file_without_a_summary(tmp_path):
    path = tmp_path / "nosummary.mcap"
    with open(path, "wb") as f:
        writer = Writer(
            f,
            index_types=IndexType.NONE,
            repeat_channels=False,
            repeat_schemas=False,
            use_statistics=False,
            use_summary_offsets=False,
        )
        writer.start()
        channel = writer.register_channel("quad/x/mode", "json", 0)
        for i in range(10):
            writer.add_message(channel, 10**9 + i * 10**8, b'{"schema":"s"}', 0)
        writer.finish()
    done = _quad_logs("info", str(path), "--json")
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert info["has_summary"] is False
    assert info["channels"][0]["message_count"] == 10
    assert info["channels"][0]["rate_hz"] == pytest.approx(10.0)
    assert info["duration_s"] == pytest.approx(0.9)


def test_bad_inputs_get_one_line_and_a_nonzero_exit(tmp_path, recorded):
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello, this is not a flight log\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    data = recorded["path"].read_bytes()
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(data[: len(data) // 2])
    no_messages = tmp_path / "nomsg.mcap"
    with open(no_messages, "wb") as f:
        writer = Writer(f)
        writer.start()
        writer.finish()
    cases = {
        not_mcap: "not an MCAP file",
        empty: "empty file",
        truncated: "truncated",
        no_messages: "no messages",
        tmp_path / "missing.mcap": "no such file",
    }
    for path, reason in cases.items():
        done = _quad_logs("info", str(path))
        assert done.returncode == 2, (path, done.stderr)  # bad input
        assert "Traceback" not in done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and reason in lines[0], (path, done.stderr)
    assert _quad_logs("info").returncode == 2
    done = _quad_logs("recover", str(not_mcap))
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_kill_9_loses_at_most_about_the_last_second_and_recover_completes_the_file(spawn, tmp_path):
    endpoint = _endpoint()
    recorder = _record(spawn, tmp_path, endpoint)
    publisher = spawn(
        python_module("logs.synthetic", "--connect", endpoint, "--vehicle", "k9", "--block")
        + ["--topics", "sensors/imu", "--rate", "500", "--count", "5000"]
    )
    deadline = time.monotonic() + 20
    while not list(tmp_path.glob("k9_*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(2.0)
    kill_ns = time.time_ns()
    os.kill(recorder.popen.pid, signal.SIGKILL)
    recorder.popen.wait(10)
    publisher.stop()
    (path,) = tmp_path.glob("k9_*.mcap")

    pairs = _stream_messages(path)
    times_us = [json.loads(m.data)["time_us"] for topic, m in pairs if topic.endswith("/imu")]
    assert times_us == [i * 2000 for i in range(len(times_us))], "a gap-free prefix"
    last_log_ns = max(m.publish_time for _, m in pairs)  # the wall clock of the write
    # flushed every 0.5 s: what was lost is at most about a second (1.5 s for a busy CI)
    assert kill_ns - last_log_ns < 1.5e9, (kill_ns - last_log_ns) / 1e9

    done = _quad_logs("info", str(path))
    assert done.returncode == 2 and "recover" in done.stderr
    done = _quad_logs("recover", str(path))
    assert done.returncode == 0, done.stderr
    recovered = path.with_name(f"{path.stem}.recovered.mcap")
    summary, messages, metadata = _read_all(recovered)
    assert summary is not None and summary.statistics.message_count == len(pairs)
    assert [m.log_time for _, _, m in messages] == sorted(m.log_time for _, m in pairs)
    assert [m.name for m in metadata] == ["recorder"]


def test_sigint_finishes_the_file_and_exits_zero(spawn, tmp_path):
    endpoint = _endpoint()
    recorder = _record(spawn, tmp_path, endpoint)
    _publish(endpoint, "--vehicle", "int", "--topics", "mode", "--rate", "100", "--count", "20")
    time.sleep(0.3)
    assert recorder.stop(signal.SIGINT) == 0, recorder.output
    (path,) = tmp_path.glob("int_*.mcap")
    summary, messages, _ = _read_all(path)
    assert summary is not None and len(messages) == 20


def test_full_disk_is_reported_in_one_line_and_recording_stops(spawn, tmp_path):
    LIMIT_BYTES = 1 << 20
    # A 1 MiB file size limit: writing past it fails with EFBIG (Python ignores SIGXFSZ),
    # as writing to a full disk fails with ENOSPC.
    script = (
        "import resource, sys; "
        f"resource.setrlimit(resource.RLIMIT_FSIZE, ({LIMIT_BYTES}, {LIMIT_BYTES})); "
        "from logs.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    endpoint = _endpoint()
    recorder = spawn(
        [sys.executable, "-c", script, "record", "--out", str(tmp_path), "--listen", endpoint]
        + ["--compression", "none"]
    )
    recorder.wait_for(r"^recording ")
    publisher = spawn(
        python_module("logs.synthetic", "--connect", endpoint, "--vehicle", "full")
        + ["--rate", "200", "--count", "20000"]
    )
    recorder.popen.wait(30)
    publisher.stop()
    assert recorder.popen.returncode == 1, recorder.output
    assert "Traceback" not in recorder.output
    errors = [line for line in recorder.lines if line.startswith("quad-logs:")]
    assert len(errors) == 1 and "storage full" in errors[0], recorder.output
    (path,) = tmp_path.glob("full_*.mcap")
    assert path.stat().st_size <= LIMIT_BYTES
    assert len(_stream_messages(path)) > 100, "what was written before is readable"


# -- the recorder in process: deterministic clock, no network --------------------------


class _Clock:
    def __init__(self):
        self.ns = 1_700_000_000 * 10**9

    def __call__(self):
        return self.ns


def _message(topic: str, time_us: int) -> bytes:
    schema_id = schemas.schema_for(topic).schema_id
    return bus.encode_message(schema_id, time_us, synthetic.synthetic_payload(topic, 0.0))


def test_chunks_reach_the_file_every_flush_interval_without_closing(tmp_path):
    clock = _Clock()
    recorder = Recorder(session=None, config=RecorderConfig(out_dir=tmp_path), clock_ns=clock)

    def on_disk() -> int:  # what a reader gets now, as after a kill -9
        (path,) = tmp_path.glob("f1_*.mcap")
        return sum(topic == "quad/f1/sensors/imu" for topic, _ in _stream_messages(path))

    recorder.record("quad/f1/sensors/imu", _message("sensors/imu", 0), clock.ns)
    recorder.poll(timeout_s=0)
    assert on_disk() == 1
    for i in range(1, 50):
        recorder.record("quad/f1/sensors/imu", _message("sensors/imu", i), clock.ns)
    clock.ns += int(0.4e9)
    recorder.poll(timeout_s=0)
    assert on_disk() == 1, "not yet due"
    clock.ns += int(0.1e9)
    recorder.poll(timeout_s=0)
    assert on_disk() == 50
    recorder.close()


def test_each_vehicle_gets_its_own_file_and_silence_starts_a_new_flight(tmp_path):
    clock = _Clock()
    config = RecorderConfig(out_dir=tmp_path, split_after_silence_s=5.0)
    recorder = Recorder(session=None, config=config, clock_ns=clock)
    recorder.record("quad/a/mode", _message("mode", 0), clock.ns)
    recorder.record("quad/b/mode", _message("mode", 0), clock.ns)
    clock.ns += int(6e9)
    recorder.record("quad/a/mode", _message("mode", 1), clock.ns)
    summary = recorder.close()
    names = sorted(f.path.name for f in summary.files)
    assert names == [
        "a_20231114T221320Z.mcap",
        "a_20231114T221326Z.mcap",
        "b_20231114T221320Z.mcap",
    ]
    assert all(f.complete and f.message_count == 1 for f in summary.files)


def test_samples_that_are_not_telemetry_are_counted_and_unknown_schemas_kept(tmp_path):
    clock = _Clock()
    recorder = Recorder(session=None, config=RecorderConfig(out_dir=tmp_path), clock_ns=clock)
    recorder.record("quad/u/mode", b"not json", clock.ns)
    recorder.record("elsewhere", _message("mode", 0), clock.ns)
    recorder.record("quad/u/lidar", b'{"schema":"quad.lidar/3","time_us":0}', clock.ns)
    summary = recorder.close()
    assert (summary.received, summary.rejected) == (3, 2)
    _, messages, _ = _read_all(summary.files[0].path)
    ((schema, channel, _),) = messages
    assert schema is None and channel.metadata == {"schema": "quad.lidar/3"}


def test_vehicle_filter_subscribes_to_that_vehicle_only():
    assert RecorderConfig(out_dir=Path("x"), vehicle_id="v2").key_expr == "quad/v2/**"
    assert RecorderConfig(out_dir=Path("x")).key_expr == "quad/**"
    with pytest.raises(ValueError, match="vehicle id"):
        RecorderConfig(out_dir=Path("x"), vehicle_id="v/2")
    with pytest.raises(ValueError, match="flush_interval_s"):
        RecorderConfig(out_dir=Path("x"), flush_interval_s=0)


def test_a_full_disk_mid_flight_raises_storage_error_and_keeps_the_file_streamable(tmp_path):
    flight = FlightFile(path=tmp_path / "f.mcap", vehicle_id="w")
    flight.write("quad/w/mode", None, _message("mode", 0), 1)
    flight.flush()
    # From here on the file's descriptor writes to /dev/full: ENOSPC, as on a full disk.
    full = os.open("/dev/full", os.O_WRONLY)
    os.dup2(full, flight._stream.fileno())
    os.close(full)
    with pytest.raises(StorageError) as raised:
        flight.write("quad/w/mode", None, _message("mode", 1), 2)
        flight.flush()
    assert raised.value.full and "storage full" in str(raised.value)
    assert flight.close().complete is False
    assert len(_stream_messages(tmp_path / "f.mcap")) == 1
