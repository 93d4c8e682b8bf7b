"""MAVLink FTP, refused quickly: the companion has no files to serve.

ArduPilot-minded ground stations (MAVProxy) first try to fetch the parameters as the file
@PARAM/param.pck over MAVLink FTP and fall back to PARAM_REQUEST_LIST only after their
FTP requests time out, which costs seconds. A prompt NAK (FileNotFound for opens and
listings, InvalidSession for reads and writes, UnknownCommand for creating; an ACK for
terminating or resetting sessions, since there are none) makes them fall back at once.

Payload layout (https://mavlink.io/en/services/ftp.html): seq u16, session u8, opcode u8,
size u8, req_opcode u8, burst_complete u8, padding u8, offset u32, data[239].
"""

from __future__ import annotations

import struct

HEADER = struct.Struct("<HBBBBBBI")
PAYLOAD_LEN = 251

OP_TERMINATE_SESSION, OP_RESET_SESSIONS = 1, 2
OP_ACK, OP_NAK = 128, 129
ERR_INVALID_SESSION, ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 4, 7, 10
NOT_FOUND_OPS = frozenset({3, 4, 8, 10, 13, 14})  # list, open, remove, rename, CRC
SESSION_OPS = frozenset({5, 7, 12, 15})  # read, write, truncate, burst read


def reply(payload: bytes | list[int]) -> list[int] | None:
    """The FTP payload answering a request payload, or None for a reply (not a request)."""
    data = bytes(payload)
    if len(data) < HEADER.size:
        return None
    seq, session, opcode, _size, _req, _burst, _pad, offset = HEADER.unpack_from(data)
    if opcode >= OP_ACK:
        return None
    if opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
        answer, body = OP_ACK, b""
    elif opcode in NOT_FOUND_OPS:
        answer, body = OP_NAK, bytes([ERR_FILE_NOT_FOUND])
    elif opcode in SESSION_OPS:
        answer, body = OP_NAK, bytes([ERR_INVALID_SESSION])
    else:
        answer, body = OP_NAK, bytes([ERR_UNKNOWN_COMMAND])
    out = HEADER.pack((seq + 1) & 0xFFFF, session, answer, len(body), opcode, 0, 0, offset)
    return list((out + body).ljust(PAYLOAD_LEN, b"\x00"))
