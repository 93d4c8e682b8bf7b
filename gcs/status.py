"""`quad-gcs status`: one snapshot of the vehicle's telemetry."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass

from core.mavlink import Battery, GlobalPosition, GpsFix, battery, global_position, gps_fix
from gcs.link import Link, enum_text

LANDED_STATES = {0: "UNDEFINED", 1: "ON_GROUND", 2: "IN_AIR", 3: "TAKEOFF", 4: "LANDING"}
MISSION_STATES = {
    0: "UNKNOWN",
    1: "NO_MISSION",
    2: "NOT_STARTED",
    3: "ACTIVE",
    4: "PAUSED",
    5: "COMPLETE",
}
GPS_FIX_TYPES = {
    0: "NO_GPS",
    1: "NO_FIX",
    2: "2D",
    3: "3D",
    4: "DGPS",
    5: "RTK_FLOAT",
    6: "RTK_FIXED",
    7: "STATIC",
    8: "PPP",
}


@dataclass(frozen=True, kw_only=True)
class Status:
    sysid: int
    compid: int
    autopilot: str
    mode: str | None
    armed: bool | None
    landed_state: str | None
    gps: GpsFix | None
    position: GlobalPosition | None
    north_m: float | None
    east_m: float | None
    down_m: float | None
    roll_deg: float | None
    pitch_deg: float | None
    yaw_deg: float | None
    ground_speed_m_s: float | None
    climb_m_s: float | None
    battery: Battery | None
    mission_seq: int | None
    mission_total: int | None
    mission_state: str | None
    messages: tuple[str, ...]


def collect_status(link: Link, *, duration_s: float) -> Status:
    """Wait for the vehicle, then listen `duration_s` and summarize what was heard."""
    link.wait_vehicle()
    texts: list[str] = []

    def on_message(msg) -> None:
        if msg.get_type() == "STATUSTEXT":
            texts.append(msg.text)

    link.listeners.append(on_message)
    try:
        deadline_s = time.monotonic() + duration_s
        while link.receive(deadline_s) is not None:
            pass
    finally:
        link.listeners.remove(on_message)
    return status_from(link, messages=tuple(texts))


def status_from(link: Link, *, messages: tuple[str, ...] = ()) -> Status:
    vehicle = link.wait_vehicle()
    latest = link.latest
    local = latest.get("LOCAL_POSITION_NED")
    attitude = latest.get("ATTITUDE")
    hud = latest.get("VFR_HUD")
    position = (
        global_position(latest["GLOBAL_POSITION_INT"]) if "GLOBAL_POSITION_INT" in latest else None
    )
    if hud is not None:
        ground_speed_m_s, climb_m_s = float(hud.groundspeed), float(hud.climb)
    elif position is not None:
        ground_speed_m_s, climb_m_s = position.ground_speed_m_s, -position.down_m_s
    else:
        ground_speed_m_s = climb_m_s = None
    extended = latest.get("EXTENDED_SYS_STATE")
    current = latest.get("MISSION_CURRENT")
    return Status(
        sysid=vehicle.sysid,
        compid=vehicle.compid,
        autopilot=enum_text("MAV_AUTOPILOT", vehicle.autopilot).split(" ")[0],
        mode=link.mode,
        armed=link.armed,
        landed_state=LANDED_STATES.get(extended.landed_state) if extended else None,
        gps=gps_fix(latest["GPS_RAW_INT"]) if "GPS_RAW_INT" in latest else None,
        position=position,
        north_m=local.x if local else None,
        east_m=local.y if local else None,
        down_m=local.z if local else None,
        roll_deg=math.degrees(attitude.roll) if attitude else None,
        pitch_deg=math.degrees(attitude.pitch) if attitude else None,
        yaw_deg=math.degrees(attitude.yaw) if attitude else None,
        ground_speed_m_s=ground_speed_m_s,
        climb_m_s=climb_m_s,
        battery=battery(latest["BATTERY_STATUS"]) if "BATTERY_STATUS" in latest else None,
        mission_seq=current.seq if current else None,
        mission_total=current.total if current else None,
        mission_state=MISSION_STATES.get(current.mission_state) if current else None,
        messages=messages,
    )


def status_json(status: Status) -> str:
    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        return value

    return json.dumps(clean(dataclasses.asdict(status)), indent=2)


def _f(value: float | None, fmt: str, unit: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        value = value + 0.0 if abs(value) >= 0.05 else 0.0  # no "-0.0"
    return f"{value:{fmt}}{unit}"


def status_text(status: Status) -> str:
    armed = "-" if status.armed is None else ("ARMED" if status.armed else "disarmed")
    gps = status.gps
    position = status.position
    battery_text = "-"
    if status.battery is not None:
        battery_text = (
            f"{_f(status.battery.voltage_v, '.2f', ' V')}, "
            f"{_f(status.battery.remaining_pct, 'd', ' %')}"
        )
    lines = [
        f"vehicle    sysid {status.sysid} compid {status.compid} ({status.autopilot})",
        f"mode       {status.mode or '-'}, {armed}, {status.landed_state or '-'}",
        "gps        "
        + (
            "-"
            if gps is None
            else f"{GPS_FIX_TYPES.get(gps.fix_type, gps.fix_type)}, "
            f"{_f(gps.satellites, 'd')} satellites, eph {_f(gps.eph_m, '.1f', ' m')}"
        ),
        "position   "
        + (
            "-"
            if position is None
            else f"{position.lat_deg:.7f}, {position.lon_deg:.7f}, "
            f"{position.alt_msl_m:.1f} m MSL, {position.relative_alt_m:.1f} m above home"
        ),
        f"local NED  {_f(status.north_m, '.1f')}, {_f(status.east_m, '.1f')}, "
        f"{_f(status.down_m, '.1f')} m",
        f"attitude   roll {_f(status.roll_deg, '.1f')}, pitch {_f(status.pitch_deg, '.1f')}, "
        f"yaw {_f(status.yaw_deg, '.1f')} deg",
        f"speed      {_f(status.ground_speed_m_s, '.1f', ' m/s')} ground, "
        f"{_f(status.climb_m_s, '.1f', ' m/s')} climb",
        f"battery    {battery_text}",
        "mission    "
        + (
            "-"
            if status.mission_seq is None
            else f"item {status.mission_seq} of {status.mission_total}, {status.mission_state}"
        ),
    ]
    lines += [f"message    {text}" for text in status.messages]
    return "\n".join(lines)


def status_line(status: Status) -> str:
    """One line for `status --watch`."""
    position = status.position
    where = (
        "-"
        if position is None
        else (f"{position.lat_deg:.7f},{position.lon_deg:.7f} {position.relative_alt_m:.1f} m")
    )
    armed = "-" if status.armed is None else ("ARMED" if status.armed else "disarmed")
    return (
        f"{status.mode or '-'} {armed} {status.landed_state or '-'} {where} "
        f"{_f(status.ground_speed_m_s, '.1f', ' m/s')} "
        f"item {status.mission_seq if status.mission_seq is not None else '-'}"
    )
