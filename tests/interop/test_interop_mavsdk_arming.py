"""MAVSDK as its examples use it (issue 17): wait for health "global position ok" and
"home position ok", then arm, once. Under load the health used to say ready while the
estimator was still settling, and the arming was refused. Here the client arms on the
first try, take off and land follow, and an integer parameter (MAV_PARAM_TYPE_INT32 on
the wire) reads back as an integer through MAVSDK's typed getters.

Run it on a loaded machine too (docs/TESTING.md, "Under load")."""

from __future__ import annotations

from interop_vehicle import fly_with_mavsdk
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync
from test_interop_mavsdk import first

from companion.autopilot import INTEGER_PARAMS, PARAMS


def integer_param() -> tuple[str, int, int]:
    """(name, default, another valid value) of one of the vehicle's integer parameters."""
    name = sorted(INTEGER_PARAMS)[0]
    spec = PARAMS[name]
    other = int(spec.max) if spec.default != spec.max else int(spec.min)
    return name, int(spec.default), other


async def session(port: int) -> dict:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    name, default, other = integer_param()
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "no autopilot heard within 20 s"
        telemetry, action, param = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)

        # typed parameters: an INT32 parameter is an integer to MAVSDK, not a float
        read = await param.get_param_int(name)
        await param.set_param_int(name, other)
        read_back = await param.get_param_int(name)
        wrong_type = None
        try:
            await param.get_param_float(name)
        except ParamError as exc:
            wrong_type = exc
        await param.set_param_int(name, default)

        # MAVSDK's examples: wait for these two, then arm; nothing else
        health = await first(
            telemetry.subscribe_health(),
            lambda h: h.is_global_position_ok and h.is_home_position_ok,
            90.0,
            "health: global position and home position ok",
        )
        await action.arm()  # ActionError (COMMAND_DENIED) if the health said ready too soon
        await action.set_takeoff_altitude(5.0)
        await action.takeoff()
        await first(telemetry.subscribe_in_air(), bool, 60.0, "in the air after take-off")
        await action.land()
        await first(
            telemetry.subscribe_landed_state(),
            lambda s: s == LandedState.ON_GROUND,
            90.0,
            "landed",
        )
        return dict(health=health, read=read, read_back=read_back, wrong_type=wrong_type)


def test_mavsdk_arms_on_the_first_try_after_its_health_wait_and_reads_integers_typed(spawn):
    run = fly_with_mavsdk(spawn, session, 240.0, catch=Exception,
                          said=lambda t: "MAVLink" in t or "denied" in t.lower())  # fmt: skip
    name, default, other = integer_param()
    assert (run["read"], run["read_back"]) == (default, other), name
    assert run["wrong_type"] is not None, f"{name} read as a float: not typed INT32"
    assert "WRONG_TYPE" in str(run["wrong_type"]).upper(), run["wrong_type"]
    # the vehicle's own pre-arm bit agreed when the client armed
    assert run["health"].is_armable, run["health"]
