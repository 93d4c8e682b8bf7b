"""``quad-sitl run --key FILE``: the whole stack flies the default survey over a signed
ground-station link (the companion with ``--key``, ``quad-gcs fly`` with the same key), in
lockstep, and the key shows up in no file of the run: not in the summary, the report,
the processes' output, nor in any message of the MCAP log."""

from __future__ import annotations

import base64
import json
import subprocess
import sys

from mcap.reader import make_reader
from sitl_helpers import TEST_IMU_HZ, describe, mission_problems, run_sitl

from core.signing import new_key_file


def _key_forms(secret: bytes) -> list[bytes]:
    return [secret, secret.hex().encode(), secret.hex().upper().encode(), base64.b64encode(secret)]


def test_quad_sitl_run_with_a_key_flies_the_default_survey_signed_and_shows_no_key(spawn, tmp_path):
    key_path = tmp_path / "key" / "k.bin"
    key_path.parent.mkdir()
    key = new_key_file(key_path)
    summary, proc = run_sitl(spawn, tmp_path, "--key", str(key_path), "--imu-hz", TEST_IMU_HZ)
    detail = describe(summary)
    assert proc.popen.returncode == 0, detail
    assert not mission_problems(summary), "\n".join(mission_problems(summary)) + detail
    assert len(summary["waypoint_seqs"]) == 4  # the default survey
    assert summary["signing_key"] == key.fingerprint
    assert f"signing the ground-station links with key {key.fingerprint}" in proc.output

    run_dir = tmp_path / "run"
    companion = (run_dir / "companion.log").read_text()
    assert f"signing with key {key.fingerprint} on udpin:127.0.0.1:0" in companion, companion
    # Every frame of the harness's ground station was signed: the companion refused none.
    assert "signing rejected 0 frames" in companion, companion

    forms = _key_forms(key.secret)
    files = [p for p in run_dir.rglob("*") if p.is_file()]
    assert {"summary.json", "report.md", "companion.log", "gcs.log"} <= {p.name for p in files}
    for path in files:
        data = path.read_bytes()
        assert not [f for f in forms if f in data], f"the key is in {path}"
    logs = [p for p in files if p.suffix == ".mcap"]
    assert len(logs) == 1
    frames = 0
    with logs[0].open("rb") as stream:  # the compressed file says nothing: every message
        for _schema, channel, message in make_reader(stream).iter_messages():
            assert not [f for f in forms if f in message.data], channel.topic
            if channel.topic.endswith("/mavlink"):
                frame = base64.b64decode(json.loads(message.data)["data_b64"])
                assert key.secret not in frame
                frames += 1
    assert frames > 0  # the raw MAVLink frames were recorded, and checked


def test_quad_sitl_refuses_a_bad_key_file_in_one_line_with_exit_2_before_starting(tmp_path):
    loose = tmp_path / "loose.bin"
    loose.write_bytes(bytes(32))
    loose.chmod(0o644)
    cases = [
        ("run", "--key", str(tmp_path / "missing.bin"), "--out", str(tmp_path / "a")),
        ("run", "--key", str(loose), "--out", str(tmp_path / "b")),
        ("up", "--unsigned-link", "udpout:127.0.0.1:14540", "--out", str(tmp_path / "c")),
    ]
    for args in cases:
        result = subprocess.run([sys.executable, "-m", "sitl.cli", *args], capture_output=True,
                                text=True, timeout=60)  # fmt: skip
        assert result.returncode == 2, (args, result.stdout, result.stderr)
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert "processes" not in result.stdout  # nothing was started
