"""MAVSDK 4.x (Python, its C++ core in-process) flies the simulated quad through quad-companion.

The story of MAVSDK's examples, every wait bounded: connect, wait for health, upload a
two-waypoint mission, download it raw, read and set a parameter, arm, start, follow the
progress to the end, return to launch, land, disarm.
"""

from __future__ import annotations

import asyncio
import math

from interop_vehicle import fly_with_mavsdk  # noqa: E402
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync

NORTH_25_M = 25.0 / 111_200.0  # degrees of latitude


async def first(gen, predicate, timeout_s: float, what: str):
    """The first value of an async generator that meets `predicate`, within `timeout_s`."""

    async def scan():
        async for value in gen:
            if predicate(value):
                return value
        return None

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"{what}: not within {timeout_s} s") from None


def waypoint(lat_deg: float, lon_deg: float) -> MissionItem:
    return MissionItem(
        latitude_deg=lat_deg,
        longitude_deg=lon_deg,
        relative_altitude_m=10.0,
        speed_m_s=5.0,
        is_fly_through=False,
        acceptance_radius_m=2.0,
        yaw_deg=math.nan,
        loiter_time_s=0.0,
    )


async def fly(port: int) -> dict:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "no autopilot heard within 20 s"
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        mission, raw, param = MissionAsync(system), MissionRawAsync(system), ParamAsync(system)
        await first(
            telemetry.subscribe_health(),
            lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
            45.0,
            "health: global position, home and armable",
        )
        home = await telemetry.home()
        lat, lon = home.latitude_deg, home.longitude_deg
        east_25_m = 25.0 / (111_320.0 * math.cos(math.radians(lat)))
        plan = [waypoint(lat + NORTH_25_M, lon), waypoint(lat + NORTH_25_M, lon + east_25_m)]
        await mission.upload_mission(MissionPlan(plan))
        downloaded = await raw.download_mission()

        assert await param.get_param_float("WPNAV_SPEED") == 500.0  # cm/s, ArduCopter's
        await param.set_param_float("WPNAV_SPEED", 600.0)
        assert await param.get_param_float("WPNAV_SPEED") == 600.0
        refused = None
        try:
            await param.set_param_float("WPNAV_SPEED", 9900.0)
        except ParamError as exc:
            refused = exc

        await action.arm()
        await mission.start_mission()
        progress = []
        await first(
            mission.subscribe_mission_progress(),
            lambda p: progress.append(p.current) or p.current == p.total == 2,
            60.0,
            "mission progress to the end",
        )
        await action.return_to_launch()
        await first(
            telemetry.subscribe_landed_state(),
            lambda s: s == LandedState.ON_GROUND,
            90.0,
            "landed after return to launch",
        )
        await first(telemetry.subscribe_armed(), lambda armed: not armed, 30.0, "disarmed")
        position = await telemetry.position()
        return dict(
            home=home,
            plan=plan,
            downloaded=downloaded,
            refused=refused,
            progress=progress,
            position=position,
        )


def test_mavsdk_flies_a_mission_then_returns_lands_and_disarms(spawn):
    texts: list[str] = []
    run = fly_with_mavsdk(spawn, fly, 240.0, said=lambda t: "MAVLink" in t, log=texts)

    # MissionRaw download: MAVSDK's waypoints as it sent them (seq 0 is the first one,
    # frame 3, each followed by its DO_CHANGE_SPEED in frame 2), nothing added.
    items = run["downloaded"]
    assert [(it.seq, it.command, it.frame) for it in items] == [
        (0, 16, 3),
        (1, 178, 2),
        (2, 16, 3),
        (3, 178, 2),
    ]
    for it, wp in zip(items[::2], run["plan"], strict=True):
        assert (it.x, it.y) == (round(wp.latitude_deg * 1e7), round(wp.longitude_deg * 1e7))
        assert it.z == 10.0
    assert [it.param2 for it in items[1::2]] == [5.0, 5.0]
    assert run["refused"] is not None, "a parameter set out of bounds was accepted"
    assert run["progress"][-1] == 2 and run["progress"] == sorted(run["progress"])
    home, here = run["home"], run["position"]
    north_m = (here.latitude_deg - home.latitude_deg) * 111_200.0
    east_m = (
        (here.longitude_deg - home.longitude_deg)
        * 111_320.0
        * math.cos(math.radians(home.latitude_deg))
    )
    assert math.hypot(north_m, east_m) < 5.0, "did not land near home"
    assert any("reached item 2" in t for t in texts)
