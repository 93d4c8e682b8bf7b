"""`quad-gcs status --all`: every vehicle heard on one link, one line each.

Several vehicles reach one ground station when they all send to the same `udpin` port
(as PX4's multi-vehicle SITL does to 14550), each with its own system id. The link
listens for `duration_s` and keeps, per system id, the latest message of each type from
its autopilot (component 1); each vehicle's `Status` is then made as `quad-gcs status`
makes it (`gcs.status.status_from`). Commands go to one vehicle: `quad-gcs --sysid N`.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

from core.errors import LinkTimeout
from gcs.link import MAV_MODE_FLAG_SAFETY_ARMED, Link, Vehicle, mode_name
from gcs.status import Status, status_from, status_json

FIRST_LISTEN_S = 1.2  # after the first vehicle: telemetry at 1 Hz has come at least once


@dataclass(kw_only=True)
class VehicleView:
    """What was heard from one vehicle, with the attributes `status_from` reads."""

    vehicle: Vehicle
    latest: dict[str, object] = field(default_factory=dict)

    def wait_vehicle(self) -> Vehicle:
        return self.vehicle

    @property
    def armed(self) -> bool | None:
        heartbeat = self.latest.get("HEARTBEAT")
        return None if heartbeat is None else bool(heartbeat.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str | None:
        heartbeat = self.latest.get("HEARTBEAT")
        return None if heartbeat is None else mode_name(self.vehicle, heartbeat.custom_mode)


def collect_fleet(link: Link, *, duration_s: float, timeout_s: float) -> list[Status]:
    """The status of every vehicle heard within `duration_s`, by system id.

    Waits up to `timeout_s` for the first vehicle (LinkTimeout if none), and listens at
    least `FIRST_LISTEN_S` after it so that its telemetry is in."""
    views: dict[int, VehicleView] = {}
    start_s = time.monotonic()
    end_s: float | None = None  # set when the first vehicle is heard
    while True:
        limit_s = start_s + timeout_s if end_s is None else end_s
        msg = link.receive_any(limit_s)
        if msg is None or time.monotonic() >= limit_s:
            if end_s is None:
                raise LinkTimeout(
                    f"no vehicle heartbeat on {link.url} within {timeout_s:g} s"
                    + link.signing_hint()
                )
            break
        sysid = msg.get_srcSystem()
        if link.wanted_sysid is not None and sysid != link.wanted_sysid:
            continue
        view = views.get(sysid)
        if view is None:
            if not link.is_vehicle_heartbeat(msg):
                continue
            view = views[sysid] = VehicleView(
                vehicle=Vehicle(
                    sysid=sysid,
                    compid=msg.get_srcComponent(),
                    mav_type=msg.type,
                    autopilot=msg.autopilot,
                )
            )
            if end_s is None:
                end_s = max(start_s + duration_s, time.monotonic() + FIRST_LISTEN_S)
        if msg.get_srcComponent() == view.vehicle.compid:
            view.latest[msg.get_type()] = msg
    return [status_from(views[sysid]) for sysid in sorted(views)]


def _f(value: float | None, fmt: str) -> str:
    return "-" if value is None else f"{value + 0.0:{fmt}}"


def fleet_text(fleet: list[Status]) -> str:
    """A table: one line per vehicle."""
    lines = [
        f"{'sysid':>5}  {'mode':<9} {'armed':<8} {'landed':<9} {'lat':>11} {'lon':>12} "
        f"{'alt':>6}  {'speed':>5}  mission"
    ]
    for s in fleet:
        armed = "-" if s.armed is None else ("ARMED" if s.armed else "disarmed")
        p = s.position
        mission = (
            "-" if s.mission_seq is None else f"{s.mission_seq}/{s.mission_total} {s.mission_state}"
        )
        lines.append(
            f"{s.sysid:>5}  {s.mode or '-':<9} {armed:<8} {s.landed_state or '-':<9} "
            f"{_f(p and p.lat_deg, '.7f'):>11} {_f(p and p.lon_deg, '.7f'):>12} "
            f"{_f(p and p.relative_alt_m, '.1f'):>6}  {_f(s.ground_speed_m_s, '.1f'):>5}  {mission}"
        )
    return "\n".join(lines)


def fleet_json(fleet: list[Status]) -> str:
    return json.dumps({"vehicles": [json.loads(status_json(s)) for s in fleet]}, indent=2)
