"""For the GcsServer tests: a recording fake Autopilot and a pymavlink ground station.

The fake implements `companion.interfaces.Autopilot` with canned statuses and results
and records every call; its `replace_mission` runs the real `core.mission.plan.check_items`
so that result codes are the vehicle's. The ground station is a raw UDP socket with
pymavlink's encoder and parser on 127.0.0.1; it pumps the server (single-threaded, as
the companion's loop does) while it waits for an answer, with a timeout on every wait.
The server's clock is `Clock`, which only the tests move: timeouts and stream intervals
pass without sleeping, whatever the machine's load.
"""

from __future__ import annotations

import dataclasses
import math
import select
import socket
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from companion.gcs_server import GcsServer
from companion.interfaces import CommandResult, Event, VehicleStatus
from companion.params import ParamStore
from core.mission.fence import zones_from_items
from core.mission.plan import MissionItem, MissionLimits, check_items

HOME = (47.397742, 8.545594, 488.0)
SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x10000000  # gyro accel mag baro gps prearm


def make_status(**changes) -> VehicleStatus:
    base = dict(
        time_boot_ms=123_456,
        armed=False,
        mode="standby",
        custom_mode=0,
        system_status=3,
        landed_state=1,
        quat_wxyz=(0.9, 0.1, -0.2, 0.3742),
        roll_rad=0.1,
        pitch_rad=-0.05,
        yaw_rad=math.radians(350.0),
        rates_rad_s=(0.01, -0.02, 0.03),
        lat_deg=HOME[0] + 1e-4,
        lon_deg=HOME[1] - 2e-4,
        alt_msl_m=HOME[2] + 12.5,
        rel_alt_m=12.5,
        pos_ned_m=(11.1, -15.1, -12.5),
        vel_ned_mps=(1.0, -2.0, -0.5),
        home=HOME,
        gps_fix_type=3,
        gps_satellites=11,
        gps_lat_deg=HOME[0] + 1e-4,
        gps_lon_deg=HOME[1] - 2e-4,
        gps_alt_msl_m=HOME[2] + 12.0,
        gps_eph_m=1.2,
        gps_epv_m=2.5,
        gps_speed_mps=2.236,
        gps_course_deg=296.6,
        battery_voltage_v=12.34,
        battery_current_a=15.5,
        battery_remaining_pct=87,
        sensors_present=SENSORS,
        sensors_health=SENSORS,
        mission_seq=0,
        mission_total=0,
        mission_state=1,
        position_valid=True,
    )
    base.update(changes)
    return VehicleStatus(**base)


class FakeAutopilot:
    """Records calls; answers with `results` (per command number) or ACCEPTED."""

    def __init__(self, *, limits: MissionLimits | None = None) -> None:
        self.state = make_status()
        self.limits = limits or MissionLimits(max_items=50, ceiling_m=120.0, fence_radius_m=500.0)
        self.items: list[MissionItem] = []
        self.results: dict[int, CommandResult] = {}
        self.mode_results: dict[int, CommandResult] = {}
        self.calls: list[tuple] = []
        self.events: list[Event] = []
        self.heartbeats: list[float] = []
        self.geo: dict[int, list] = {}  # fence (1) and rally (2) items

    def status(self) -> VehicleStatus:
        return self.state

    def update(self, **changes) -> None:
        self.state = dataclasses.replace(self.state, **changes)

    def command(self, command: int, params: tuple[float, ...], *, frame: int = 0) -> CommandResult:
        self.calls.append(("command", command, tuple(params), frame))
        return self.results.get(command, CommandResult(0))

    def set_mode(self, custom_mode: int) -> CommandResult:
        self.calls.append(("set_mode", custom_mode))
        return self.mode_results.get(custom_mode, CommandResult(0))

    def position_target(self, target) -> str:
        self.calls.append(("position_target", target))
        return ""

    def mission_items(self) -> list[MissionItem]:
        return list(self.items)

    def replace_mission(self, items: list[MissionItem]) -> tuple[int, str]:
        self.calls.append(("replace_mission", len(items)))
        result, reason = check_items(items, self.limits, self.state.home)
        if result == mavlink.MAV_MISSION_ACCEPTED:
            self.items = list(items)
            self.update(mission_total=len(items), mission_seq=0, mission_state=2 if items else 1)
        return result, reason

    def clear_mission(self) -> tuple[int, str]:
        self.calls.append(("clear_mission",))
        return self.replace_mission([])

    def geo_items(self, mission_type: int) -> list:
        return list(self.geo.get(mission_type, []))

    def replace_geo(self, mission_type: int, items: list) -> tuple[int, str]:
        self.calls.append(("replace_geo", mission_type, len(items)))
        try:
            if mission_type == mavlink.MAV_MISSION_TYPE_FENCE:
                zones_from_items(items)
        except ValueError as exc:
            return mavlink.MAV_MISSION_INVALID, str(exc)
        self.geo[mission_type] = list(items)
        return mavlink.MAV_MISSION_ACCEPTED, ""

    def set_current(self, seq: int) -> bool:
        self.calls.append(("set_current", seq))
        if not 0 <= seq < len(self.items):
            return False
        self.update(mission_seq=seq)
        return True

    def drain_events(self) -> list[Event]:
        out, self.events = self.events, []
        return out

    def gcs_heartbeat(self, wall_time_s: float) -> None:
        self.heartbeats.append(wall_time_s)

    def called(self, name: str) -> list[tuple]:
        return [c for c in self.calls if c[0] == name]


class Clock:
    """The server's wall clock for tests: it moves only when the test advances it, so
    that stream intervals, pacing and protocol timeouts do not depend on machine load."""

    def __init__(self) -> None:
        self.now_s = time.monotonic()

    def __call__(self) -> float:
        return self.now_s

    def advance(self, dt_s: float) -> None:
        self.now_s += dt_s


class GroundStation:
    """A pymavlink client on 127.0.0.1 that pumps the server while it waits."""

    def __init__(
        self,
        server: GcsServer | None,
        clock: Clock,
        *,
        system: int = 255,
        component: int = 190,
        to: tuple[str, int] | None = None,
    ) -> None:
        self.server = server
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.to = to or (server.local_addresses[0] if server is not None else None)
        self.mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True
        self.received: list[mavlink.MAVLink_message] = []
        self._unread: list[mavlink.MAVLink_message] = []

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: mavlink.MAVLink_message, *, mavlink1: bool = False) -> None:
        self.send_raw(msg.pack(self.mav, force_mavlink1=mavlink1))

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.to)

    def pump(self, duration_s: float = 0.0) -> None:
        """Run the server and read what it sent, for about `duration_s` of wall time."""
        end = time.monotonic() + duration_s
        while True:
            self._step(0.002)
            if time.monotonic() >= end:
                break
        self._step(0.0)

    def _step(self, wait_s: float) -> None:
        socks = [self.sock] + (self.server.sockets if self.server else [])
        select.select(socks, [], [], wait_s)
        if self.server is not None:
            now = self.clock()
            self.server.poll(now)
            self.server.tick(now)
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            for msg in self.rx.parse_buffer(data) or []:
                if not isinstance(msg, mavlink.MAVLink_bad_data):
                    self.received.append(msg)
                    self._unread.append(msg)

    def expect(
        self,
        kind: str,
        condition: Callable[[mavlink.MAVLink_message], bool] | None = None,
        *,
        timeout_s: float = 2.0,
    ) -> mavlink.MAVLink_message:
        """The first unread message of `kind` meeting `condition`, marked read."""
        deadline = time.monotonic() + timeout_s
        while True:
            for i, msg in enumerate(self._unread):
                if msg.get_type() == kind and (condition is None or condition(msg)):
                    del self._unread[i]
                    return msg
            if time.monotonic() > deadline:
                seen = sorted({m.get_type() for m in self._unread})
                raise AssertionError(f"no {kind} within {timeout_s} s; unread: {seen}")
            self._step(0.005)

    def expect_any(self, kinds: tuple[str, ...], *, timeout_s: float = 2.0):
        """The first unread message of any of `kinds`, marked read."""
        deadline = time.monotonic() + timeout_s
        while True:
            for i, msg in enumerate(self._unread):
                if msg.get_type() in kinds:
                    del self._unread[i]
                    return msg
            if time.monotonic() > deadline:
                raise AssertionError(f"none of {kinds} within {timeout_s} s")
            self._step(0.005)

    def received_types(self) -> list[str]:
        return [m.get_type() for m in self.received]

    def forget(self) -> None:
        """Drop everything unread (telemetry before the part a test looks at)."""
        self.pump()
        self._unread.clear()

    def take_unread(self) -> list[mavlink.MAVLink_message]:
        out, self._unread = self._unread, []
        return out

    def unread(self, kind: str) -> list[mavlink.MAVLink_message]:
        return [m for m in self._unread if m.get_type() == kind]

    # -- shortcuts -------------------------------------------------------------------
    def command_long(self, command: int, *params: float, target=(1, 1), confirmation=0):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(*target, command, confirmation, *p))
        return self.expect("COMMAND_ACK", lambda m: m.command == command)

    def say_heartbeat(self, mav_type: int = 6) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(mav_type, 8, 0, 0, 0, 3))


def make_server(
    autopilot: FakeAutopilot,
    endpoints: list[str] | None = None,
    params: ParamStore | None = None,
    **kw,
) -> GcsServer:
    return GcsServer(
        autopilot,
        endpoints or ["udpin:127.0.0.1:0"],
        params=params if params is not None else ParamStore(),
        **kw,
    )
