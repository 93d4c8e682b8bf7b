"""MAVLink 2 message signing, shared by the companion and the ground station.

The protocol (mavlink.io/en/guide/message_signing.html): a signed frame carries a link
id, a 48-bit timestamp in 10 us units since 2015-01-01 and the first 6 bytes of
SHA-256(key + header + payload + CRC + link id + timestamp). A receiver accepts a frame
when the signature matches and the timestamp is newer than the last one of its stream
(link id, system, component); a stream it has not heard yet must be less than a minute
older than its own time. pymavlink does all this in `MAVLink.decode`; this module adds:

- keys in files of their own: `new_key_file` (32 random bytes, mode 0600, never
  overwritten without `force`), `read_key_file` (refuses a file others can read),
  `key_from_passphrase` (MAVProxy's `signing setup PASSPHRASE`: SHA-256 of the text);
- `LinkSigning`, pymavlink's signing state for one link, whose timestamp follows the
  wall clock (the spec's "at least as fast as real time"), whose policy accepts unsigned
  HEARTBEAT and RADIO_STATUS only (`UNSIGNED_ALLOWED`, as the MAVLink guide allows for
  radios) and which counts every rejection by reason;
- `attach(mav, signing)`, which puts a `LinkSigning` on a pymavlink `MAVLink` object
  (any dialect) and replaces its signature check by one that verifies the signature
  *before* it records the timestamp: pymavlink records first, so one forged frame with
  a future timestamp would lock the real sender's stream out.

A `SigningKey` never shows its bytes (`repr` and `str` give a short fingerprint), so it
cannot reach a log by accident.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import time
import types
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

KEY_BYTES = 32
EPOCH_2015_UNIX_S = 1_420_070_400  # the signing timestamp's epoch, 2015-01-01T00:00:00Z
TICKS_PER_S = 100_000  # the timestamp counts 10 us
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S  # a new stream may be this much older than us
SIGNATURE_BLOCK_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # link id 1, timestamp 6, MAC 6
IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
UNSIGNED_ALLOWED = frozenset(
    {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS}
)  # they command nothing; radios (SiK) send them and cannot sign
REASONS = ("unsigned", "bad_signature", "replay", "stale")


class SigningKey:
    """A 32-byte secret; shown only as a fingerprint (the first 8 hex of its SHA-256).

    Deliberately not a dataclass: generic printers (`dataclasses.asdict`, pretty
    printers that walk dataclass fields) would show the bytes.
    """

    __slots__ = ("_secret",)

    def __init__(self, secret: bytes) -> None:
        if not isinstance(secret, bytes) or len(secret) != KEY_BYTES:
            size = len(secret) if isinstance(secret, bytes) else type(secret).__name__
            raise ValueError(f"a signing key is {KEY_BYTES} bytes, got {size}")
        self._secret = secret

    @property
    def secret(self) -> bytes:
        return self._secret

    @property
    def fingerprint(self) -> str:
        return hashlib.sha256(self._secret).hexdigest()[:8]

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SigningKey) and hmac.compare_digest(self._secret, other._secret)

    def __hash__(self) -> int:
        return hash(self._secret)

    def __repr__(self) -> str:
        return f"SigningKey(fingerprint={self.fingerprint!r})"

    __str__ = __repr__


def new_key_file(path: str | Path, *, force: bool = False) -> SigningKey:
    """Write a new random key to `path` (mode 0600); FileExistsError unless `force`."""
    path = Path(path)
    key = SigningKey(secrets.token_bytes(KEY_BYTES))  # the OS's CSPRNG: a key is not seeded
    _write_key(path, key, force=force)
    return key


def write_key_file(path: str | Path, key: SigningKey, *, force: bool = False) -> None:
    """Write `key` to `path` (mode 0600); FileExistsError unless `force`."""
    _write_key(Path(path), key, force=force)


def _write_key(path: Path, key: SigningKey, *, force: bool) -> None:
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    fd = os.open(path, flags, 0o600)
    try:
        os.fchmod(fd, 0o600)  # an existing file overwritten with --force keeps no wider mode
        os.write(fd, key.secret)
    finally:
        os.close(fd)


def read_key_file(path: str | Path) -> SigningKey:
    """The key in `path`: exactly 32 bytes, readable by its owner only (ValueError else)."""
    path = Path(path)
    try:
        info = path.stat()
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read signing key {str(path)!r}: {exc.strerror}") from None
    mode = stat.S_IMODE(info.st_mode)
    if mode & 0o077:
        raise ValueError(
            f"signing key {str(path)!r} is readable by others (mode {mode:04o}): chmod 600 {path}"
        )
    if len(data) != KEY_BYTES:
        raise ValueError(
            f"signing key {str(path)!r} has {len(data)} bytes, a key is {KEY_BYTES} "
            "(make one with: quad-gcs key new FILE)"
        )
    return SigningKey(data)


def key_from_passphrase(passphrase: str) -> SigningKey:
    """MAVProxy's key for `signing setup PASSPHRASE`: SHA-256 of the UTF-8 text."""
    if not passphrase:
        raise ValueError("the passphrase is empty")
    return SigningKey(hashlib.sha256(passphrase.encode("utf-8")).digest())


def timestamp_ticks(unix_s: float) -> int:
    """Unix seconds -> the signing timestamp (10 us ticks since 2015-01-01)."""
    return max(0, int((unix_s - EPOCH_2015_UNIX_S) * TICKS_PER_S))


class LinkSigning(mavlink.MAVLinkSigning):
    """pymavlink's signing state for one link, with a clock, a policy and counters.

    `timestamp` (what the next signed frame carries, and "our time" when a new stream
    is judged) never falls behind the wall clock `clock` (Unix seconds). `rejected`
    counts rejected frames by reason (REASONS); `last_rejected_msg_id` is the message id
    of the latest. `allow_unsigned` lists the message ids accepted without a signature.
    """

    def __init__(
        self,
        key: SigningKey,
        *,
        link_id: int = 0,
        sign_outgoing: bool = True,
        allow_unsigned: frozenset[int] = UNSIGNED_ALLOWED,
        clock: Callable[[], float] = time.time,
    ) -> None:
        if not isinstance(key, SigningKey):
            raise ValueError(f"key must be a SigningKey, got {type(key).__name__}")
        if not (isinstance(link_id, int) and 0 <= link_id <= 255):
            raise ValueError(f"link_id must be 0..255, got {link_id!r}")
        self._clock = clock
        self._timestamp = 0
        super().__init__()
        self.key = key
        self.secret_key = key.secret
        self.link_id = link_id
        self.sign_outgoing = sign_outgoing
        self.allow_unsigned = frozenset(allow_unsigned)
        self.allow_unsigned_callback = self._allow_unsigned
        self.rejected: Counter[str] = Counter({reason: 0 for reason in REASONS})
        self.accepted_unsigned = 0
        self.last_rejected_msg_id: int | None = None
        self._checked_failure: str | None = None  # set by check_signature for the callback

    def __repr__(self) -> str:
        return f"LinkSigning(key={self.key!r}, link_id={self.link_id})"

    @property
    def timestamp(self) -> int:
        return max(self._timestamp, timestamp_ticks(self._clock()))

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = int(value)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def check(self, msgbuf: bytes | bytearray, src_system: int, src_component: int) -> bool:
        """Verify one signed frame: signature first, then its stream's timestamp."""
        link_id = msgbuf[-13]
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        mac = hashlib.sha256(self.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(mac, bytes(msgbuf[-6:])):
            self._checked_failure = "bad_signature"
            return False
        stream = (link_id, src_system, src_component)
        last = self.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            self._checked_failure = "replay"
            return False
        if last is None and timestamp + NEW_STREAM_WINDOW_TICKS < self.timestamp:
            self._checked_failure = "stale"
            return False
        self.stream_timestamps[stream] = timestamp
        self.timestamp = max(self.timestamp, timestamp)
        self._checked_failure = None
        return True

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        """pymavlink asks this for every frame that is unsigned or failed the check."""
        reason = self._checked_failure or "unsigned"
        self._checked_failure = None
        if reason == "unsigned" and msg_id in self.allow_unsigned:
            self.accepted_unsigned += 1
            return True
        self.rejected[reason] += 1
        self.last_rejected_msg_id = msg_id
        return False


def _check_signature(mav, msgbuf, src_system: int, src_component: int) -> bool:
    return mav.signing.check(msgbuf, src_system, src_component)


def attach(mav, signing: LinkSigning):
    """Make the pymavlink `MAVLink` object `mav` sign and verify with `signing`."""
    if not isinstance(signing, LinkSigning):
        raise ValueError(f"signing must be a LinkSigning, got {type(signing).__name__}")
    mav.signing = signing
    mav.check_signature = types.MethodType(_check_signature, mav)
    return mav


def is_signed(msg) -> bool:
    """Whether a received message passed a signature check."""
    return bool(getattr(msg, "_signed", False))


def frame_is_signed(msg) -> bool:
    """Whether a received frame carries a signature block (checked or not)."""
    header = getattr(msg, "_header", None)
    return bool(header is not None and header.incompat_flags & IFLAG_SIGNED)


def message_name(msg_id: int | None) -> str:
    if msg_id is None:
        return "-"
    cls = mavlink.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else f"message {msg_id}"


class RejectionReport:
    """Rate-limited text about rejected frames on some links (STATUSTEXT, Zenoh events).

    `due(now_s)` returns a line when frames were rejected since the last line and at
    least `interval_s` has passed since it (the first rejection is reported at once),
    else None. The line counts the rejections since the last line, by reason.
    """

    def __init__(self, links: dict[str, LinkSigning], *, interval_s: float = 5.0) -> None:
        if not interval_s > 0:
            raise ValueError(f"interval_s must be > 0, got {interval_s!r}")
        self.links = dict(links)
        self.interval_s = interval_s
        self._reported: dict[str, Counter[str]] = {
            name: Counter(s.rejected) for name, s in self.links.items()
        }
        self._last_s: float | None = None
        self.lines = 0

    def due(self, now_s: float) -> str | None:
        if self._last_s is not None and now_s - self._last_s < self.interval_s:
            return None
        parts = []
        for name, signing in self.links.items():
            new = signing.rejected - self._reported[name]
            if not new:
                continue
            self._reported[name] = Counter(signing.rejected)
            counts = ", ".join(f"{n} {r.replace('_', ' ')}" for r, n in new.items() if n)
            last = message_name(signing.last_rejected_msg_id)
            parts.append(f"{counts} on {name} (last {last})")
        if not parts:
            return None
        self._last_s = now_s
        self.lines += 1
        return "Signing rejected " + "; ".join(parts)


__all__ = [
    "KEY_BYTES",
    "REASONS",
    "UNSIGNED_ALLOWED",
    "LinkSigning",
    "RejectionReport",
    "SigningKey",
    "attach",
    "frame_is_signed",
    "is_signed",
    "key_from_passphrase",
    "message_name",
    "new_key_file",
    "read_key_file",
    "timestamp_ticks",
    "write_key_file",
]
