"""`quad-gcs status --all --zenoh EP`: every vehicle on the Zenoh bus, one line each.

Where MAVLink does not reach (vehicles on other machines, behind a Zenoh router), the
companions' own telemetry does: this listens to ``quad/*/mode`` and
``quad/*/estimate/position`` (core/schemas.py) for a while and reports, per vehicle id,
the latest mode, arming, landed flag and estimated position. Through a router, connect
in client mode (docs/FLEETS.md).
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import asdict, dataclass

from core import bus


@dataclass(kw_only=True)
class BusVehicle:
    vehicle_id: str
    mode: str | None = None
    armed: bool | None = None
    landed: bool | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    position_valid: bool | None = None
    time_s: float | None = None  # the vehicle's own clock, last heard
    messages: int = 0


def collect_bus_fleet(
    *, connect: list[str], mode: str = "peer", duration_s: float = 2.0
) -> list[BusVehicle]:
    """Listen `duration_s` on the bus and return every vehicle heard, by id."""
    vehicles: dict[str, BusVehicle] = {}
    lock = threading.Lock()

    def on_sample(sample) -> None:
        try:
            vehicle_id, topic = bus.parse_key(str(sample.key_expr))
            message = bus.decode_message(sample.payload.to_bytes())
        except ValueError:
            return
        with lock:
            v = vehicles.setdefault(vehicle_id, BusVehicle(vehicle_id=vehicle_id))
            v.messages += 1
            v.time_s = message.get("time_us", 0) * 1e-6
            if topic == "mode":
                v.mode, v.armed, v.landed = message["mode"], message["armed"], message["landed"]
            elif topic == "estimate/position":
                v.lat_deg, v.lon_deg = message.get("lat_deg"), message.get("lon_deg")
                v.alt_m, v.position_valid = message.get("alt_m"), message.get("position_valid")

    session = bus.open_session(connect=connect, mode=mode)
    try:
        subscribers = [
            session.declare_subscriber(f"{bus.KEY_PREFIX}/*/{topic}", on_sample)
            for topic in ("mode", "estimate/position")
        ]
        time.sleep(duration_s)
        for subscriber in subscribers:
            subscriber.undeclare()
    finally:
        session.close()
    with lock:
        return [vehicles[k] for k in sorted(vehicles, key=_natural)]


def _natural(vehicle_id: str) -> tuple:
    return (0, int(vehicle_id), "") if vehicle_id.isdigit() else (1, 0, vehicle_id)


def _f(value: float | None, fmt: str) -> str:
    return "-" if value is None else f"{value + 0.0:{fmt}}"


def bus_fleet_text(fleet: list[BusVehicle]) -> str:
    lines = [f"{'vehicle':>7}  {'mode':<9} {'armed':<8} {'landed':<6} {'lat':>11} "
             f"{'lon':>12} {'alt':>7}  {'time s':>7}"]  # fmt: skip
    for v in fleet:
        armed = "-" if v.armed is None else ("ARMED" if v.armed else "disarmed")
        landed = "-" if v.landed is None else ("yes" if v.landed else "no")
        lines.append(
            f"{v.vehicle_id:>7}  {v.mode or '-':<9} {armed:<8} {landed:<6} "
            f"{_f(v.lat_deg, '.7f'):>11} {_f(v.lon_deg, '.7f'):>12} {_f(v.alt_m, '.1f'):>7}  "
            f"{_f(v.time_s, '.1f'):>7}"
        )
    return "\n".join(lines)


def bus_fleet_json(fleet: list[BusVehicle]) -> str:
    return json.dumps({"vehicles": [asdict(v) for v in fleet]}, indent=2)
