"""The companion's fast path for the simulator's datagrams: whole frames split by their
length, only the sensor messages decoded (by pymavlink); anything else takes pymavlink's
forgiving parser, as before."""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.vehicle_link import VehicleLink


@pytest.fixture
def link():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sim:
        sim.bind(("127.0.0.1", 0))
        vl = VehicleLink(f"udpout:127.0.0.1:{sim.getsockname()[1]}")
        yield vl, sim
        vl.close()


def _datagram(mav: mavlink.MAVLink, time_us: int) -> bytes:
    parts = [
        mav.hil_sensor_encode(time_us, 0.1, -0.2, -9.8, 0.01, 0.02, -0.03, 0.2, 0.0, 0.4,
                              1013.0, 0.0, 12.5, 21.0, 0x1BFF, 0),
        mav.hil_state_quaternion_encode(time_us, [1, 0, 0, 0], 0, 0, 0, 518935000, -84920000,
                                        20000, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.hil_gps_encode(time_us, 3, 518935000, -84920000, 20000, 80, 120, 5, 1, 2, 3,
                           9000, 12),
        mav.heartbeat_encode(0, 8, 0, 0, 4),
    ]  # fmt: skip
    return b"".join(m.pack(mav) for m in parts)


def test_sensor_frames_decode_as_pymavlinks_parser_does_and_the_rest_is_skipped(link):
    vl, _ = link
    data = _datagram(mavlink.MAVLink(None, srcSystem=1, srcComponent=25), 4000)
    fast = vl._wanted(data)
    slow = mavlink.MAVLink(None).parse_buffer(data) or []
    assert [m.get_type() for m in fast] == ["HIL_SENSOR", "HIL_GPS"]
    wanted = [m for m in slow if m.get_type() in ("HIL_SENSOR", "HIL_GPS")]
    assert [m.to_dict() for m in fast] == [m.to_dict() for m in wanted]


def test_a_damaged_or_cut_datagram_takes_the_forgiving_parser(link):
    vl, sim = link
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=25)
    good = _datagram(mav, 8000)
    damaged = bytearray(good)
    damaged[20] ^= 0xFF  # inside the HIL_SENSOR payload: its CRC no longer matches
    assert vl._wanted(bytes(damaged)) is None
    assert vl._wanted(good[:-3]) is None  # the last frame cut short
    assert vl._wanted(b"\x00garbage" + good) is None
    # Through the socket: the damaged step is counted and dropped, the good one runs.
    vl.hello()
    _, address = sim.recvfrom(1024)
    sim.sendto(bytes(damaged), address)
    sim.sendto(good, address)
    steps = []
    for _ in range(50):
        steps += vl.receive()
        if steps:
            break
        time.sleep(0.01)
    assert [imu.time_us for imu, _, _ in steps] == [8000]
    assert vl.stats["malformed"] >= 1
