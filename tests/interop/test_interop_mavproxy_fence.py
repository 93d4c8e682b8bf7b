"""MAVProxy 1.8's fence and rally modules against quad-companion: `fence load` of a
MAVProxy fence file (a return point, the polygon's vertices, the closing point) goes up
with the FENCE mission type as a return point and an inclusion polygon, `fence list`
reads it back, `rally load` sends a rally point (QGC WPL 110 of NAV_RALLY_POINT items)
and `rally list` reads it back; the vehicle says what it accepted, MAVProxy says the
fence is present and OK (SYS_STATUS GEOFENCE bits)."""

from __future__ import annotations

import math

from interop_vehicle import BIN, HOME, Console, free_udp_port, start_vehicle  # noqa: E402

LAT, LON, ALT = HOME
DLAT = 100.0 / 111_200.0  # about 100 m
DLON = 100.0 / (111_320.0 * math.cos(math.radians(LAT)))
SQUARE = [(LAT - DLAT, LON - DLON), (LAT + DLAT, LON - DLON), (LAT + DLAT, LON + DLON),
          (LAT - DLAT, LON + DLON)]  # fmt: skip
RALLY = (LAT - DLAT / 2, LON, 25.0)


def test_mavproxy_loads_and_lists_a_polygon_fence_and_a_rally_point(spawn, tmp_path):
    port = free_udp_port()
    start_vehicle(spawn, f"udpout:127.0.0.1:{port}")
    points = [(LAT, LON), *SQUARE, SQUARE[0]]  # return point, vertices, closing point
    (tmp_path / "fence.txt").write_text("".join(f"{a:.7f} {b:.7f}\n" for a, b in points))
    lat, lon, alt = RALLY
    (tmp_path / "rally.txt").write_text(
        f"QGC WPL 110\n0\t0\t3\t5100\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t{alt:.6f}\t1\n"
    )
    mp = Console(
        [str(BIN / "mavproxy.py"), f"--master=udpin:127.0.0.1:{port}", "--no-state"], cwd=tmp_path
    )
    try:
        mp.wait_for(r"Detected vehicle 1:1", 30.0)
        mp.wait_for(r"fence present", 30.0)
        mp.wait_for(r"Received (\d+) parameters", 30.0)
        mp.send("fence load fence.txt")
        mp.wait_for(r"Sent all 5 fence items", 20.0)
        mp.wait_for(r"AP: fence of 1 zones accepted \(1 inclusion, 0 exclusion\)", 10.0)
        mp.send("fence list")
        listed = [
            mp.wait_for(r"^(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=(-?[\d.]+)", 10.0)
            for _ in range(5)
        ]
        commands = [int(m.group(1)) for m in listed]
        assert commands == [5000, 5001, 5001, 5001, 5001], commands
        for m, (lat_deg, lon_deg) in zip(listed[1:], SQUARE, strict=True):
            # MAVProxy's fence-file loader truncates to 1e-7 degrees (int(lat * 1e7))
            assert abs(float(m.group(3)) - lat_deg) < 2e-7, (m.group(0), lat_deg)
            assert abs(float(m.group(4)) - lon_deg) < 2e-7, (m.group(0), lon_deg)
            assert float(m.group(6)) == 4.0  # the polygon's vertex count
        mp.send("rally load rally.txt")
        mp.wait_for(r"Sent all 1 rally items", 20.0)
        mp.wait_for(r"AP: 1 rally points accepted", 10.0)
        mp.send("rally list")
        m = mp.wait_for(r"^(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=", 10.0)
        assert (int(m.group(1)), int(m.group(2))) == (5100, 3)
        assert (float(m.group(3)), float(m.group(4)), float(m.group(5))) == (
            round(lat, 7),
            round(lon, 7),
            alt,
        )
        mp.send("exit")
    finally:
        mp.stop()
    assert "fence breach" not in "\n".join(mp.lines)
