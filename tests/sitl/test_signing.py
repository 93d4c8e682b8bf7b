"""MAVLink 2 signing: keys, the verification and its policy, the ground station's side."""

from __future__ import annotations

import hashlib
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from gcs_fake_vehicle import FakeVehicle
from pymavlink.dialects.v20 import common as mavlink

from core.errors import LinkTimeout
from core.signing import (
    KEY_BYTES,
    LinkSigning,
    RejectionReport,
    SigningKey,
    attach,
    key_from_passphrase,
    new_key_file,
    read_key_file,
    timestamp_ticks,
)
from gcs.link import Link, Timing
from gcs.params import param_set

QUAD_GCS = Path(sys.executable).with_name("quad-gcs")
KEY = SigningKey(bytes(range(KEY_BYTES)))
OTHER_KEY = SigningKey(bytes(reversed(range(KEY_BYTES))))
FAST = Timing(command_timeout_s=0.3, param_timeout_s=0.3)


class Clock:
    """Unix seconds that only the test moves."""

    def __init__(self, unix_s: float = 1.8e9) -> None:
        self.unix_s = unix_s

    def __call__(self) -> float:
        return self.unix_s


def _sender(key: SigningKey, *, link_id: int = 0, clock=None, system: int = 255):
    signing = LinkSigning(key, link_id=link_id, clock=clock or Clock())
    return attach(mavlink.MAVLink(None, srcSystem=system, srcComponent=190), signing)


def _receiver(key: SigningKey, *, clock=None):
    mav = attach(mavlink.MAVLink(None), LinkSigning(key, clock=clock or Clock()))
    mav.robust_parsing = True
    return mav


def _arm(mav) -> bytes:
    return mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)


def _types(mav, data: bytes) -> list[str]:
    return [m.get_type() for m in mav.parse_buffer(data) or []]


# ----------------------------------------------------------------------------- keys
def test_new_key_file_is_32_random_bytes_readable_by_its_owner_only(tmp_path):
    path = tmp_path / "k.bin"
    key = new_key_file(path)
    assert path.read_bytes() == key.secret and len(key.secret) == KEY_BYTES
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert read_key_file(path) == key
    assert new_key_file(tmp_path / "k2.bin").secret != key.secret


def test_new_key_file_refuses_to_overwrite_unless_forced(tmp_path):
    path = tmp_path / "k.bin"
    first = new_key_file(path)
    with pytest.raises(FileExistsError):
        new_key_file(path)
    assert read_key_file(path) == first
    os.chmod(path, 0o644)
    second = new_key_file(path, force=True)
    assert second != first and stat.S_IMODE(path.stat().st_mode) == 0o600


def test_read_key_file_refuses_short_files_and_files_others_can_read(tmp_path):
    short = tmp_path / "short.bin"
    short.write_bytes(b"x" * 31)
    short.chmod(0o600)
    with pytest.raises(ValueError, match="31 bytes"):
        read_key_file(short)
    shared = tmp_path / "shared.bin"
    shared.write_bytes(b"x" * 32)
    shared.chmod(0o640)
    with pytest.raises(ValueError, match="chmod 600"):
        read_key_file(shared)
    with pytest.raises(ValueError, match="cannot read"):
        read_key_file(tmp_path / "missing.bin")


def test_a_key_never_shows_its_bytes():
    text = repr(KEY) + str(KEY) + repr(LinkSigning(KEY))
    assert KEY.secret.hex() not in text and repr(KEY.secret) not in text
    assert KEY.fingerprint in text


def test_passphrase_key_is_mavproxys_sha256_of_the_text():
    assert key_from_passphrase("correct horse").secret == hashlib.sha256(b"correct horse").digest()
    with pytest.raises(ValueError):
        key_from_passphrase("")


def test_timestamp_counts_10_microseconds_since_2015():
    assert timestamp_ticks(1_420_070_400) == 0
    assert timestamp_ticks(1_420_070_401.5) == 150_000


# --------------------------------------------------------------------- verification
def test_a_signed_frame_is_accepted_once_and_its_replay_is_refused():
    tx, rx = _sender(KEY), _receiver(KEY)
    frame = _arm(tx)
    (msg,) = rx.parse_buffer(frame)
    assert msg.get_type() == "COMMAND_LONG" and msg._signed
    assert _types(rx, frame) == ["BAD_DATA"]
    assert rx.signing.rejected["replay"] == 1
    assert _types(rx, _arm(tx)) == ["COMMAND_LONG"]  # the next one, newer, passes


def test_a_frame_signed_with_another_key_is_refused():
    rx = _receiver(KEY)
    assert _types(rx, _arm(_sender(OTHER_KEY))) == ["BAD_DATA"]
    assert rx.signing.rejected["bad_signature"] == 1


def test_unsigned_heartbeats_pass_but_unsigned_commands_do_not():
    plain = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    rx = _receiver(KEY)
    heartbeat = plain.heartbeat_encode(6, 8, 0, 0, 0).pack(plain)
    assert _types(rx, heartbeat) == ["HEARTBEAT"]
    assert _types(rx, _arm(plain)) == ["BAD_DATA"]
    assert rx.signing.rejected["unsigned"] == 1 and rx.signing.accepted_unsigned == 1


def test_a_new_stream_more_than_a_minute_old_is_refused():
    clock = Clock()
    tx = _sender(KEY, clock=Clock(clock.unix_s - 61.0))
    rx = _receiver(KEY, clock=clock)
    assert _types(rx, _arm(tx)) == ["BAD_DATA"]
    assert rx.signing.rejected["stale"] == 1
    fresh = _sender(KEY, link_id=1, clock=Clock(clock.unix_s - 30.0))
    assert _types(rx, _arm(fresh)) == ["COMMAND_LONG"]


def test_a_forged_frame_with_a_future_timestamp_does_not_lock_the_real_sender_out():
    clock = Clock()
    rx = _receiver(KEY, clock=clock)
    real = _sender(KEY, clock=clock)
    assert _types(rx, _arm(real)) == ["COMMAND_LONG"]
    forger = _sender(OTHER_KEY, clock=Clock(clock.unix_s + 3600.0))  # same stream ids
    assert _types(rx, _arm(forger)) == ["BAD_DATA"]
    clock.unix_s += 0.01
    assert _types(rx, _arm(real)) == ["COMMAND_LONG"]


def test_the_outgoing_timestamp_follows_the_clock_and_never_repeats():
    clock = Clock()
    signing = LinkSigning(KEY, clock=clock)
    tx = attach(mavlink.MAVLink(None, 1, 1), signing)
    first = signing.timestamp
    _arm(tx), _arm(tx)
    assert signing.timestamp == first + 2  # faster than the clock: one tick per frame
    clock.unix_s += 10.0
    assert signing.timestamp == timestamp_ticks(clock.unix_s)


def test_rejection_reports_are_rate_limited_and_count_what_is_new():
    signing = LinkSigning(KEY, clock=Clock())
    report = RejectionReport({"udpin:0.0.0.0:14550": signing}, interval_s=5.0)
    assert report.due(0.0) is None
    rx = attach(mavlink.MAVLink(None), signing)
    rx.robust_parsing = True
    plain = mavlink.MAVLink(None, 255, 190)
    rx.parse_buffer(_arm(plain))
    line = report.due(1.0)
    assert line == "Signing rejected 1 unsigned on udpin:0.0.0.0:14550 (last COMMAND_LONG)"
    for _ in range(3):
        rx.parse_buffer(_arm(plain))
    assert report.due(2.0) is None  # within 5 s of the last line
    assert "3 unsigned" in report.due(6.5)
    assert report.due(20.0) is None  # nothing new


# ---------------------------------------------------------------- the ground station
@pytest.fixture
def signed_vehicle():
    started: list[FakeVehicle] = []

    def make(key: SigningKey | None, **kwargs) -> FakeVehicle:
        vehicle = FakeVehicle(**kwargs)
        if key is not None:
            attach(vehicle.conn.mav, LinkSigning(key, link_id=7))
        started.append(vehicle.start())
        return vehicle

    yield make
    for vehicle in started:
        vehicle.stop()


def test_gcs_with_the_key_commands_a_signing_vehicle(signed_vehicle):
    vehicle = signed_vehicle(KEY)
    with Link(url=f"udpout:127.0.0.1:{vehicle.port}", key=KEY, timeout_s=3, timing=FAST) as link:
        link.wait_vehicle()
        link.arm()
        assert link.signing.rejected_total == 0 and vehicle.armed


def test_gcs_with_a_wrong_key_hears_no_vehicle_and_says_why(signed_vehicle):
    link = Link(url="udpin:127.0.0.1:0", key=OTHER_KEY, timeout_s=1.5)
    signed_vehicle(KEY, device=f"udpout:127.0.0.1:{link.local_port}")  # sends first
    with link, pytest.raises(LinkTimeout, match="bad signature.*does the vehicle sign"):
        link.wait_vehicle()


def test_gcs_without_a_key_is_told_the_vehicle_signs(signed_vehicle):
    vehicle = signed_vehicle(KEY, ignore=("COMMAND_LONG",))
    with Link(url=f"udpout:127.0.0.1:{vehicle.port}", timeout_s=3, timing=FAST) as link:
        link.wait_vehicle()
        with pytest.raises(LinkTimeout, match="the vehicle signs its link: pass --key FILE"):
            link.arm()


# ---------------------------------------------------------------------- quad-gcs key
def _gcs(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(QUAD_GCS), *args], capture_output=True, text=True, input=stdin, timeout=60
    )


def test_quad_gcs_key_new_writes_a_key_and_keeps_an_existing_one(tmp_path):
    path = tmp_path / "k.bin"
    made = _gcs("key", "new", str(path))
    assert made.returncode == 0, made.stderr
    key = read_key_file(path)
    assert key.fingerprint in made.stdout and key.secret.hex() not in made.stdout
    again = _gcs("key", "new", str(path))
    assert again.returncode == 2 and "--force" in again.stderr
    assert read_key_file(path) == key
    forced = _gcs("key", "new", str(path), "--force")
    assert forced.returncode == 0 and read_key_file(path) != key


def test_quad_gcs_key_new_from_a_passphrase_matches_mavproxy(tmp_path):
    path = tmp_path / "k.bin"
    made = _gcs("key", "new", str(path), "--passphrase", stdin="correct horse\n")
    assert made.returncode == 0, made.stderr
    assert read_key_file(path).secret == hashlib.sha256(b"correct horse").digest()


def test_quad_gcs_with_an_unreadable_key_exits_2_in_one_line(tmp_path):
    result = _gcs("--key", str(tmp_path / "none.bin"), "--timeout", "1", "status")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "cannot read signing key" in result.stderr


def test_param_set_without_a_key_on_a_signing_vehicle_says_the_link_is_signed(signed_vehicle):
    # issue 17: it said "vehicle refused: no parameter 'WPNAV_SPEED'"
    vehicle = signed_vehicle(KEY, ignore=("PARAM_REQUEST_READ", "PARAM_SET", "COMMAND_LONG"))
    with Link(url=f"udpout:127.0.0.1:{vehicle.port}", timeout_s=3, timing=FAST) as link:
        link.wait_vehicle()
        with pytest.raises(LinkTimeout, match="the vehicle signs its link: pass --key FILE"):
            param_set(link, "WPNAV_SPEED", 400.0)
