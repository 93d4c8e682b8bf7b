"""MAVSDK 4.x's geofence plugin against quad-companion: upload an inclusion polygon and an
exclusion circle (mission type FENCE), download them back as they were, and clear them;
the vehicle says what it accepted (STATUSTEXT, read with MAVSDK's telemetry)."""

from __future__ import annotations

import asyncio
import math

from interop_vehicle import HOME, free_udp_port, start_vehicle  # noqa: E402
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.geofence import (
    Circle,
    FenceType,
    GeofenceAsync,
    GeofenceData,
    Point,
    Polygon,
)
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

LAT, LON, _ = HOME
DLAT = 100.0 / 111_200.0
DLON = 100.0 / (111_320.0 * math.cos(math.radians(LAT)))
SQUARE = [(LAT - DLAT, LON - DLON), (LAT + DLAT, LON - DLON), (LAT + DLAT, LON + DLON),
          (LAT - DLAT, LON + DLON)]  # fmt: skip
HOLE = (LAT + DLAT / 2, LON, 15.0)  # an exclusion circle of 15 m


async def _texts(telemetry: TelemetryAsync, out: list[str]) -> None:
    async for status in telemetry.subscribe_status_text():
        out.append(status.text)


async def _until(out: list[str], text: str, timeout_s: float) -> None:
    async def scan():
        while text not in out:
            await asyncio.sleep(0.1)

    try:
        await asyncio.wait_for(scan(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"no STATUSTEXT {text!r} in {timeout_s} s: {out}") from None


async def _session(port: int) -> tuple:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "no autopilot heard within 20 s"
        fence, telemetry = GeofenceAsync(system), TelemetryAsync(system)
        texts: list[str] = []
        reader = asyncio.ensure_future(_texts(telemetry, texts))
        try:
            data = GeofenceData(
                polygons=[Polygon([Point(a, b) for a, b in SQUARE], FenceType.INCLUSION)],
                circles=[Circle(Point(HOLE[0], HOLE[1]), HOLE[2], FenceType.EXCLUSION)],
            )
            await fence.upload_geofence(data)
            await _until(texts, "fence of 2 zones accepted (1 inclusion, 1 exclusion)", 10.0)
            back = await fence.download_geofence()
            await fence.clear_geofence()
            await _until(texts, "fence of 0 zones accepted (0 inclusion, 0 exclusion)", 10.0)
            empty = await fence.download_geofence()
        finally:
            reader.cancel()
        return back, empty


def test_mavsdk_uploads_downloads_and_clears_a_geofence(spawn):
    port = free_udp_port()
    start_vehicle(spawn, f"udpout:127.0.0.1:{port}")
    back, empty = asyncio.run(asyncio.wait_for(_session(port), 90.0))
    (polygon,) = back.polygons
    assert polygon.fence_type == FenceType.INCLUSION
    got = [(p.latitude_deg, p.longitude_deg) for p in polygon.points]
    assert all(
        abs(a - c) < 1e-7 and abs(b - d) < 1e-7 for (a, b), (c, d) in zip(got, SQUARE, strict=True)
    )
    (circle,) = back.circles
    assert circle.fence_type == FenceType.EXCLUSION and circle.radius == HOLE[2]
    assert abs(circle.point.latitude_deg - HOLE[0]) < 1e-7
    assert not empty.polygons and not empty.circles
