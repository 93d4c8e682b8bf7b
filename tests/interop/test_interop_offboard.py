"""MAVSDK's Offboard and "go to" fly the simulated quad through quad-companion (issue 19).

MAVSDK 4.x (its C++ core in-process) against the real simulator and companion on
loopback: take off, start Offboard (with an ArduPilot autopilot MAVSDK asks for GUIDED
and streams SET_POSITION_TARGET_LOCAL_NED at 20 Hz), fly a 20 m square by position
set-points and check that the vehicle comes within 0.5 m of each corner, fly 10 m east by
a velocity set-point (2 m/s) and check the speed, fly one leg by
a global set-point (SET_POSITION_TARGET_GLOBAL_INT, altitude above home), stop Offboard,
then `action.goto_location` (DO_REPOSITION) and land.
"""

from __future__ import annotations

import math

from interop_vehicle import fly_with_mavsdk  # noqa: E402
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import (
    OffboardAsync,
    OffboardError,
    PositionGlobalYaw,
    PositionNedYaw,
    VelocityNedYaw,
)
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync
from test_interop_mavsdk import first

SIDE_M = 20.0
ALT_M = 10.0
CORNER_TOLERANCE_M = 1.5  # "arrived": this close, and slower than 0.5 m/s
VELOCITY_MPS = 2.0
VISITED_M = 0.5  # the closest approach to each corner (measured: 0.03 to 0.12 m)
M_PER_DEG_LAT = 111_200.0


def metres(home, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """North, east (m) of a position from home (small distances)."""
    north = (lat_deg - home.latitude_deg) * M_PER_DEG_LAT
    east = (lon_deg - home.longitude_deg) * 111_320.0 * math.cos(math.radians(home.latitude_deg))
    return north, east


async def fly_to(telemetry, north: float, east: float, timeout_s: float, what: str) -> float:
    """Wait until the vehicle has arrived at (north, east, ALT_M) in local NED: within the
    tolerance and slower than 0.5 m/s; returns the closest horizontal distance seen."""
    closest = math.inf

    def near(pv) -> bool:
        nonlocal closest
        p, v = pv.position, pv.velocity
        off_m = math.hypot(p.north_m - north, p.east_m - east)
        closest = min(closest, off_m)
        slow = math.hypot(v.north_m_s, v.east_m_s) < 0.5
        return off_m <= CORNER_TOLERANCE_M and abs(-p.down_m - ALT_M) <= CORNER_TOLERANCE_M and slow

    await first(telemetry.subscribe_position_velocity_ned(), near, timeout_s, what)
    return closest


async def fly(port: int) -> dict:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "no autopilot heard within 20 s"
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        offboard = OffboardAsync(system)
        await first(
            telemetry.subscribe_health(),
            lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
            45.0,
            "health: global position, home and armable",
        )
        home = await telemetry.home()
        await action.set_takeoff_altitude(ALT_M)
        await action.arm()
        await action.takeoff()
        await first(
            telemetry.subscribe_position(),
            lambda p: p.relative_altitude_m > ALT_M - 0.5,
            60.0,
            "take-off to 10 m",
        )
        here = (await first(telemetry.subscribe_position_velocity_ned(), bool, 5.0, "ned")).position
        start = (here.north_m, here.east_m)
        await offboard.set_position_ned(PositionNedYaw(start[0], start[1], -ALT_M, 0.0))
        await offboard.start()
        active = await offboard.is_active()
        corners = [(SIDE_M, 0.0), (SIDE_M, SIDE_M), (0.0, SIDE_M), (0.0, 0.0)]
        closest = []
        for dn, de in corners:
            north, east = start[0] + dn, start[1] + de
            await offboard.set_position_ned(PositionNedYaw(north, east, -ALT_M, 0.0))
            closest.append(await fly_to(telemetry, north, east, 60.0, f"corner {dn:g} N {de:g} E"))

        # a velocity set-point: 2 m/s east for 10 m (SET_POSITION_TARGET_LOCAL_NED, velocity)
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, VELOCITY_MPS, 0.0, 0.0))
        east_mps: list[float] = []

        def ten_m_east(pv) -> bool:
            east_mps.append(pv.velocity.east_m_s)
            return pv.position.east_m - start[1] > 10.0

        await first(telemetry.subscribe_position_velocity_ned(), ten_m_east, 60.0, "10 m east")

        # one leg by a global set-point: 15 m north of home, 10 m above it
        target_lat = home.latitude_deg + 15.0 / M_PER_DEG_LAT
        await offboard.set_position_global(
            PositionGlobalYaw(
                target_lat, home.longitude_deg, ALT_M, 0.0, PositionGlobalYaw.AltitudeType.REL_HOME
            )  # fmt: skip
        )
        global_closest = await fly_to(telemetry, 15.0, 0.0, 60.0, "the global set-point")
        await offboard.stop()

        # go to: 15 m east of home, 10 m above it (MAVSDK's altitude is above sea level)
        lat, amsl_m = home.latitude_deg, home.absolute_altitude_m + ALT_M
        east_lon = home.longitude_deg + 15.0 / (111_320.0 * math.cos(math.radians(lat)))
        await action.goto_location(lat, east_lon, amsl_m, 0.0)
        goto_closest = await fly_to(telemetry, 0.0, 15.0, 60.0, "go to 15 m east")

        await action.land()
        await first(
            telemetry.subscribe_landed_state(),
            lambda s: s == LandedState.ON_GROUND,
            90.0,
            "landed",
        )
        position = await telemetry.position()
        return dict(
            active=active,
            east_mps=east_mps,
            closest=closest,
            global_closest=global_closest,
            goto_closest=goto_closest,
            landed_at=metres(home, position.latitude_deg, position.longitude_deg),
        )


def test_mavsdk_offboard_flies_a_square_then_goes_to_a_point_and_lands(spawn):
    run = fly_with_mavsdk(spawn, fly, 300.0, catch=(AssertionError, TimeoutError, OffboardError))

    assert run["active"], "MAVSDK did not see Offboard active (GUIDED)"
    assert all(d <= VISITED_M for d in run["closest"]), run["closest"]
    cruise = sorted(run["east_mps"])[len(run["east_mps"]) // 2 :]  # the faster half
    assert abs(cruise[0] - VELOCITY_MPS) < 0.3 and max(cruise) < VELOCITY_MPS + 0.4, cruise
    assert run["global_closest"] <= VISITED_M
    assert run["goto_closest"] <= VISITED_M
    north, east = run["landed_at"]
    assert math.hypot(north, east - 15.0) < 3.0, f"landed at {north:.1f} N {east:.1f} E"
