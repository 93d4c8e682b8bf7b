"""Hypothesis strategies for MAVLink input: random bytes, and well-formed frames of any
message of the common dialect with random field values, packed by pymavlink's encoders
(unsigned, or signed with a given key), and mutations of such frames."""

from __future__ import annotations

import struct

from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from core.signing import LinkSigning, SigningKey, attach

M = mavlink
INT_RANGES = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}
# What the companion's ground-station server and the simulator act on, drawn more often.
HANDLED = [
    M.MAVLink_heartbeat_message,
    M.MAVLink_command_long_message,
    M.MAVLink_command_int_message,
    M.MAVLink_set_mode_message,
    M.MAVLink_mission_count_message,
    M.MAVLink_mission_item_int_message,
    M.MAVLink_mission_item_message,
    M.MAVLink_mission_request_list_message,
    M.MAVLink_mission_request_int_message,
    M.MAVLink_mission_request_message,
    M.MAVLink_mission_ack_message,
    M.MAVLink_mission_clear_all_message,
    M.MAVLink_mission_set_current_message,
    M.MAVLink_param_request_list_message,
    M.MAVLink_param_request_read_message,
    M.MAVLink_param_set_message,
    M.MAVLink_file_transfer_protocol_message,
    M.MAVLink_timesync_message,
    M.MAVLink_hil_actuator_controls_message,
]
ALL = sorted(M.mavlink_map.values(), key=lambda cls: cls.id)
# Commands the autopilot and the server know, drawn more often than random numbers.
COMMANDS = [16, 20, 21, 22, 176, 178, 192, 300, 400, 410, 510, 511, 512, 520, 246, 179]
FRAMES = [0, 1, 3, 5, 6, 10, 11]  # MAV_FRAME values a mission item may carry
PARAM_NAMES = [b"WPNAV_SPEED", b"DISARM_DELAY", b"FENCE_RADIUS", b"Q_MIS_MAX_ITEMS", b"RTL_ALT"]

floats32 = st.floats(width=32)  # NaN, infinities, subnormals and all


def _field(name: str, kind: str, length: int, *, aimed: bool) -> st.SearchStrategy:
    if kind == "char":
        if name == "param_id":
            return st.one_of(st.sampled_from(PARAM_NAMES), st.binary(max_size=length))
        return st.binary(max_size=length)
    if kind in ("float", "double"):
        element = floats32 if kind == "float" else st.floats()
        if name in ("param_value", "param1", "param2"):  # in bounds now and then
            element = st.one_of(st.floats(0.0, 20.0, width=32), element)
    else:
        lo, hi = INT_RANGES[kind]
        element = st.integers(lo, hi)
        if aimed and name == "target_system":
            element = st.just(1)
        elif aimed and name == "target_component":
            element = st.sampled_from([0, 1])
        elif name == "command":
            element = st.one_of(st.sampled_from(COMMANDS), element)
        elif name == "frame":
            element = st.one_of(st.sampled_from(FRAMES), element)
    if length:
        return st.lists(element, min_size=length, max_size=length)
    return element


@st.composite
def messages(draw, *, classes=None) -> mavlink.MAVLink_message:
    """A message of a random class (or one of `classes`) with random field values;
    four times in five one the server handles, and then addressed to system 1."""
    handled = draw(st.integers(0, 4)) < 4
    cls = draw(st.sampled_from(classes or (HANDLED if handled else ALL)))
    aimed = draw(st.integers(0, 4)) < 4
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    values = [
        draw(_field(name, kind, lengths[name], aimed=aimed))
        for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True)
    ]
    return cls(*values)


def sender(*, system: int = 255, component: int = 190, key: SigningKey | None = None):
    """A pymavlink encoder, signing with `key` if given."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    if key is not None:
        attach(mav, LinkSigning(key, link_id=9))
    return mav


@st.composite
def frames(draw, *, key: SigningKey | None = None, classes=None) -> bytes:
    """One packed frame (MAVLink 2, sometimes 1) from a random ground station."""
    msg = draw(messages(classes=classes))
    mav = sender(
        system=draw(st.sampled_from([255, 254, 1, 0, 42])),
        component=draw(st.sampled_from([190, 0, 1, 25])),
        key=key,
    )
    mav.seq = draw(st.integers(0, 255))
    if draw(st.booleans()) and msg.id < 256:
        try:
            return msg.pack(mav, force_mavlink1=True)  # MAVLink 1: never signed
        except struct.error:  # a payload too long for a MAVLink 1 frame
            pass
    return msg.pack(mav)


@st.composite
def mutated(draw, frame: st.SearchStrategy[bytes]) -> bytes:
    """A frame with a few bytes changed, cut short, or with bytes inserted."""
    data = bytearray(draw(frame))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "cut", "insert"]))
        if op == "flip" and data:
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= draw(st.integers(1, 255))
        elif op == "cut" and data:
            del data[draw(st.integers(0, len(data) - 1)) :]
        else:
            i = draw(st.integers(0, len(data)))
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
    return bytes(data)


@st.composite
def flipped(draw, frame: st.SearchStrategy[bytes]) -> bytes:
    """A frame with one to three of its own bytes changed (nothing added or removed):
    a signed frame so changed fails its CRC or its signature."""
    data = bytearray(draw(frame))
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(data) - 1))
        data[i] ^= draw(st.integers(1, 255))
    return bytes(data)


def datagrams(*, key: SigningKey | None = None, classes=None) -> st.SearchStrategy[bytes]:
    """Random bytes, a well-formed frame, a mutated frame, or several frames back to back."""
    frame = frames(key=key, classes=classes)
    return st.one_of(
        st.binary(max_size=300),
        frame,
        frame,
        mutated(frame),
        st.lists(st.one_of(frame, st.binary(max_size=20)), min_size=2, max_size=4).map(b"".join),
    )
