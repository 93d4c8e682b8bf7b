"""The ground station's MAVLink link: connect, find the vehicle, send commands.

`Link` wraps one pymavlink connection speaking MAVLink 2 as system 255, component 190
(a ground station). It sends its own HEARTBEAT once a second while it waits, keeps the
latest message of each type from the chosen vehicle (`Link.latest`) and lets listeners
see every message (for STATUSTEXT events). Nothing runs in the background: every wait is
a loop with a deadline, every retry is bounded (`Timing`).

Connection URLs (MAVProxy and MAVSDK styles): `udpin:HOST:PORT` (listen; the default is
`udpin:0.0.0.0:14550`), `udpout:HOST:PORT` (send first), `tcp:HOST:PORT`, the same with
`://`, `udp://HOST:PORT` (= udpin, as in MAVSDK) and `serial:DEVICE[:BAUD]`.

The command protocol (mavlink.io, services/command): COMMAND_LONG is resent with an
incremented `confirmation` until a matching COMMAND_ACK arrives (5 tries, 1 s each by
default); MAV_RESULT_IN_PROGRESS extends the wait; any result but ACCEPTED raises
VehicleRefused with MAVLink's name and description of the result. A COMMAND_ACK counts
only if it names the command and targets us (or 0).

Flight modes follow ArduCopter's custom-mode numbers, which the companion uses with its
ArduCopter-style identity (HEARTBEAT autopilot 3, see docs/INTEROP.md).

Signing (docs/SIGNING.md): with `key`, every frame sent is signed (link id: this
process's id modulo 256 unless `link_id` is given, so that two ground-station processes
do not share a stream) and every frame received must be signed with the same key and
newer than the last of its stream; rejected frames are counted in `Link.signing`.
Without a key, a vehicle heard signing its frames makes timeouts say so.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkError, LinkTimeout, QuadError, VehicleRefused
from core.mavlink import deg_to_e7
from core.signing import LinkSigning, SigningKey, attach, frame_is_signed

GCS_SYSTEM_ID = 255
SIGNED_VEHICLE = "the vehicle signs its link: pass --key FILE (it ignores unsigned messages)"
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA  # 3
MAV_AUTOPILOT_INVALID = mavlink2.MAV_AUTOPILOT_INVALID  # 8
MAV_TYPE_GCS = mavlink2.MAV_TYPE_GCS  # 6
MAV_COMP_ID_AUTOPILOT1 = mavlink2.MAV_COMP_ID_AUTOPILOT1  # 1: the only autopilot MAVSDK takes
MAV_MODE_FLAG_SAFETY_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED  # 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # 1
FORCE_DISARM_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: skip the checks

# The modes `quad-gcs mode` can set (ArduCopter's numbers).
SETTABLE_MODES = {
    name: getattr(mavlink2, f"COPTER_MODE_{name}")
    for name in ("STABILIZE", "AUTO", "GUIDED", "LOITER", "RTL", "LAND", "BRAKE")
}
# Every ArduCopter mode name, for display (pymavlink's COPTER_MODE enum).
ARDUCOPTER_MODE_NAMES = {
    value: entry.name.removeprefix("COPTER_MODE_")
    for value, entry in mavlink2.enums["COPTER_MODE"].items()
    if entry.name != "COPTER_MODE_ENUM_END"
}


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Timeouts and retry counts; the defaults are the MAVLink protocols' recommendations.

    Command protocol: `command_tries` sends, `command_timeout_s` each, and a longer
    `command_in_progress_s` after MAV_RESULT_IN_PROGRESS. Mission protocol: 1500 ms
    default timeout, 250 ms per item while downloading, at most 5 retries. Parameter
    protocol: `param_tries` requests of `param_timeout_s` each.
    """

    heartbeat_interval_s: float = 1.0
    command_timeout_s: float = 1.0
    command_tries: int = 5  # 20 % loss each way: 0.36^5 = 0.6 % of commands lost
    command_in_progress_s: float = 10.0
    mission_timeout_s: float = 1.5
    mission_item_timeout_s: float = 0.25
    mission_retries: int = 5
    param_timeout_s: float = 1.0
    param_tries: int = 5

    def __post_init__(self) -> None:
        for name in (
            "heartbeat_interval_s",
            "command_timeout_s",
            "command_in_progress_s",
            "mission_timeout_s",
            "mission_item_timeout_s",
            "param_timeout_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        for name in ("command_tries", "param_tries"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not (isinstance(self.mission_retries, int) and self.mission_retries >= 0):
            raise ValueError(
                f"mission_retries must be an integer >= 0, got {self.mission_retries!r}"
            )


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """Who answered: system and component ids and what its HEARTBEAT says it is."""

    sysid: int
    compid: int
    mav_type: int
    autopilot: int

    @property
    def is_ardupilot(self) -> bool:
        return self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA


def pymavlink_device(url: str) -> tuple[str, int]:
    """Our connection URL -> (pymavlink device string, serial baud rate)."""
    if not isinstance(url, str) or ":" not in url:
        raise ValueError(
            f"connection URL {url!r} is not SCHEME:HOST:PORT (udpin:, udpout:, tcp:, serial:)"
        )
    scheme, rest = url.split(":", 1)
    scheme = scheme.lower()
    rest = rest[2:] if rest.startswith("//") else rest
    if scheme == "serial":
        device, sep, baud_text = rest.rpartition(":")
        if not (sep and baud_text.isdigit()):
            device, baud_text = rest, "57600"
        if not device:
            raise ValueError(f"connection URL {url!r} names no serial device")
        return device, int(baud_text)
    schemes = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcp": "tcp", "tcpin": "tcpin"}
    if scheme not in schemes:
        raise ValueError(
            f"unknown connection scheme {scheme!r} in {url!r} "
            f"(known: {', '.join(sorted(schemes))}, serial)"
        )
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise ValueError(f"connection URL {url!r} has no port")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"port {port_text!r} in {url!r} is not an integer") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"port {port} in {url!r} is outside 0..65535")
    if not host:
        if schemes[scheme] in ("udpout", "tcp"):
            raise ValueError(f"connection URL {url!r} needs a host to connect to")
        host = "0.0.0.0"
    return f"{schemes[scheme]}:{host}:{port}", 115200


# A process starved of CPU (a loaded machine) reads its socket late, and the kernel's
# default receive buffer (net.core.rmem_default: 208 KiB here, a few hundred small
# datagrams) then drops what does not fit: mission requests among the telemetry. 4 MiB
# (the kernel caps it at net.core.rmem_max) rides out seconds of lockstep telemetry.
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024


def roomy_receive_buffer(sock: socket.socket) -> None:
    """Ask for a RECEIVE_BUFFER_BYTES receive buffer (what the kernel allows)."""
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)


def open_mavlink2(device: str, *, baud: int, source_system: int, source_component: int):
    """A pymavlink connection that speaks MAVLink 2 from the start.

    pymavlink picks its protocol version from an environment variable; instead of
    setting one, the connection's encoder is replaced by the MAVLink 2 one.
    """
    try:
        conn = mavutil.mavlink_connection(
            device,
            baud=baud,
            source_system=source_system,
            source_component=source_component,
            autoreconnect=False,
            retries=1,
        )
    except OSError as error:
        raise LinkTimeout(f"cannot open {device}: {error}") from None
    if isinstance(getattr(conn, "port", None), socket.socket):  # udpin/udpout
        roomy_receive_buffer(conn.port)
    conn.mav = mavlink2.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    return conn


def enum_text(enum_name: str, value: int) -> str:
    """'NAME (description)' of a MAVLink enum value."""
    entry = mavlink2.enums.get(enum_name, {}).get(value)
    if entry is None:
        return f"{enum_name} {value}"
    description = entry.description.strip().rstrip(".")
    return f"{entry.name} ({description})" if description else entry.name


def command_name(command: int) -> str:
    entry = mavlink2.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"


def mode_name(vehicle: Vehicle | None, custom_mode: int) -> str:
    if vehicle is not None and vehicle.is_ardupilot:
        return ARDUCOPTER_MODE_NAMES.get(custom_mode, f"MODE_{custom_mode}")
    return f"custom mode {custom_mode}"


class Link:
    """One MAVLink connection to one vehicle. Use as a context manager, or call close()."""

    def __init__(
        self,
        *,
        url: str,
        sysid: int | None = None,
        timeout_s: float = 10.0,
        timing: Timing | None = None,
        source_system: int = GCS_SYSTEM_ID,
        source_component: int = GCS_COMPONENT_ID,
        key: SigningKey | None = None,
        link_id: int | None = None,
    ) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be a positive number, got {timeout_s!r}")
        if sysid is not None and not 1 <= sysid <= 255:
            raise ValueError(f"sysid must be in 1..255, got {sysid!r}")
        self.url = url
        self.wanted_sysid = sysid
        self.timeout_s = timeout_s
        self.timing = timing if timing is not None else Timing()
        self.source_system = source_system
        self.source_component = source_component
        device, baud = pymavlink_device(url)
        self._conn = open_mavlink2(
            device, baud=baud, source_system=source_system, source_component=source_component
        )
        self.mav = self._conn.mav
        self.signing: LinkSigning | None = None
        if key is not None:
            self.signing = LinkSigning(
                key,
                link_id=os.getpid() % 256 if link_id is None else link_id,
                allow_unsigned=frozenset(),  # a vehicle signs everything it sends
            )
            attach(self.mav, self.signing)
        self.vehicle_signs = False  # a frame with a signature block was heard
        self.param_encoding: str | None = None  # "cast"/"bytewise", see gcs.params
        self.vehicle: Vehicle | None = None
        self.latest: dict[str, object] = {}
        self.listeners: list[Callable[[object], None]] = []
        self._next_heartbeat_s = 0.0
        self._last_vehicle_heartbeat_s: float | None = None

    # ----------------------------------------------------------------- plumbing
    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def local_port(self) -> int | None:
        """The local UDP port (useful with udpin:HOST:0)."""
        port = getattr(self._conn, "port", None)
        return port.getsockname()[1] if port is not None else None

    def send_heartbeat(self) -> None:
        self.mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self._next_heartbeat_s = time.monotonic() + self.timing.heartbeat_interval_s

    def _service(self) -> None:
        if time.monotonic() >= self._next_heartbeat_s:
            self.send_heartbeat()

    def _is_vehicle_heartbeat(self, msg) -> bool:
        return self.is_vehicle_heartbeat(msg) and (
            self.wanted_sysid is None or msg.get_srcSystem() == self.wanted_sysid
        )

    def receive_any(self, deadline_s: float):
        """The next valid message from anyone before `deadline_s` (monotonic), or None."""
        while True:
            self._service()
            msg = self._conn.recv_msg()
            if msg is None:
                remaining = deadline_s - time.monotonic()
                if remaining <= 0:
                    return None
                wait = min(remaining, max(0.0, self._next_heartbeat_s - time.monotonic()), 0.05)
                self._conn.select(wait)
                continue
            if msg.get_type() == "BAD_DATA":
                continue
            if not self.vehicle_signs and frame_is_signed(msg):
                self.vehicle_signs = True
            return msg

    def is_vehicle_heartbeat(self, msg) -> bool:
        """A HEARTBEAT of an autopilot (component 1, not a ground station), any system."""
        return (
            msg.get_type() == "HEARTBEAT"
            and msg.type != MAV_TYPE_GCS
            and msg.autopilot != MAV_AUTOPILOT_INVALID
            and msg.get_srcComponent() == MAV_COMP_ID_AUTOPILOT1
        )

    def receive(self, deadline_s: float):
        """The next message from the vehicle before `deadline_s` (monotonic), or None."""
        while True:
            msg = self.receive_any(deadline_s)
            if msg is None:
                return None
            if self.vehicle is None:
                if self._is_vehicle_heartbeat(msg):
                    self.vehicle = Vehicle(
                        sysid=msg.get_srcSystem(),
                        compid=msg.get_srcComponent(),
                        mav_type=msg.type,
                        autopilot=msg.autopilot,
                    )
                else:
                    continue
            if msg.get_srcSystem() != self.vehicle.sysid:
                continue
            if msg.get_type() == "HEARTBEAT":
                if msg.get_srcComponent() != self.vehicle.compid:
                    continue
                self._last_vehicle_heartbeat_s = time.monotonic()
            self.latest[msg.get_type()] = msg
            for listener in self.listeners:
                listener(msg)
            return msg

    def wait_for(self, types: set[str], timeout_s: float, predicate=None):
        """The first message of one of `types` (passing `predicate`) within `timeout_s`."""
        deadline_s = time.monotonic() + timeout_s
        while True:
            msg = self.receive(deadline_s)
            if msg is None:
                return None
            if msg.get_type() in types and (predicate is None or predicate(msg)):
                return msg

    def wait_vehicle(self) -> Vehicle:
        """Wait (up to the link's timeout) for a vehicle's HEARTBEAT; LinkTimeout if none."""
        if self.vehicle is not None:
            return self.vehicle
        deadline_s = time.monotonic() + self.timeout_s
        while self.vehicle is None:
            if self.receive(deadline_s) is None:
                which = f"vehicle {self.wanted_sysid}" if self.wanted_sysid else "vehicle"
                raise LinkTimeout(
                    f"no {which} heartbeat on {self.url} within {self.timeout_s:g} s"
                    + self.signing_hint()
                )
        return self.vehicle

    def signing_hint(self) -> str:
        """Why a signing mismatch may be the cause of a timeout ("" if none is likely)."""
        if self.signing is not None and self.signing.rejected_total:
            counts = ", ".join(
                f"{n} {reason.replace('_', ' ')}"
                for reason, n in self.signing.rejected.items()
                if n
            )
            return (
                f"; rejected {self.signing.rejected_total} frames ({counts}): "
                "does the vehicle sign with this key?"
            )
        if self.signing is None and self.vehicle_signs:
            return f"; {SIGNED_VEHICLE}"
        return ""

    @property
    def unsigned_to_signed(self) -> bool:
        """The vehicle's frames come back signed and ours go out unsigned: it ignores us."""
        return self.signing is None and self.vehicle_signs

    def unanswered(self, error: QuadError) -> QuadError:
        """What to raise when the vehicle did not answer: ``error``, or, when the vehicle
        signs and we do not, a LinkTimeout saying so (whatever the request was)."""
        if self.unsigned_to_signed:
            return LinkTimeout(f"{error}; {SIGNED_VEHICLE}")
        return error

    def heartbeat_age_s(self) -> float | None:
        if self._last_vehicle_heartbeat_s is None:
            return None
        return time.monotonic() - self._last_vehicle_heartbeat_s

    @property
    def target(self) -> tuple[int, int]:
        vehicle = self.wait_vehicle()
        return vehicle.sysid, vehicle.compid

    def is_for_us(self, msg) -> bool:
        """Whether a targeted message (with target_system/target_component) is addressed to us."""
        return msg.target_system in (0, self.source_system) and msg.target_component in (
            0,
            self.source_component,
        )

    # ------------------------------------------------------------------ vehicle state
    @property
    def armed(self) -> bool | None:
        heartbeat = self.latest.get("HEARTBEAT")
        if heartbeat is None:
            return None
        return bool(heartbeat.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str | None:
        heartbeat = self.latest.get("HEARTBEAT")
        return None if heartbeat is None else mode_name(self.vehicle, heartbeat.custom_mode)

    # ----------------------------------------------------------------------- commands
    def _wait_ack(self, command: int, name: str):
        deadline_s = time.monotonic() + self.timing.command_timeout_s
        while True:
            msg = self.receive(deadline_s)
            if msg is None:
                return None
            if msg.get_type() != "COMMAND_ACK" or msg.command != command:
                continue
            if not self.is_for_us(msg):
                continue
            if msg.result == mavlink2.MAV_RESULT_IN_PROGRESS:
                deadline_s = time.monotonic() + self.timing.command_in_progress_s
                continue
            if msg.result == mavlink2.MAV_RESULT_ACCEPTED:
                return msg
            raise VehicleRefused(f"{name}: {enum_text('MAV_RESULT', msg.result)}")

    def command_long(
        self, command: int, *params: float, achieved: Callable[[], bool] | None = None
    ) -> None:
        """Send a COMMAND_LONG (params 1-7, missing ones 0) until ACCEPTED.

        ``achieved``: whether the vehicle's own telemetry (its HEARTBEAT) shows the
        command carried out; asked after each try that got no answer, since on a lossy
        link an ACK can be lost while its command went through (20 % each way: 0.36^5 of
        commands get no answer in five tries, though most of them were carried out)."""
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        values = [float(p) for p in params] + [0.0] * (7 - len(params))
        sysid, compid = self.target
        name = command_name(command)
        first_sent_s = time.monotonic()
        for confirmation in range(self.timing.command_tries):
            self.mav.command_long_send(sysid, compid, command, confirmation, *values)
            if self._wait_ack(command, name) is not None:
                return
            heard_s = self._last_vehicle_heartbeat_s
            if achieved is not None and heard_s is not None and heard_s > first_sent_s:
                if achieved():  # a HEARTBEAT sent after the command says it was done
                    return
        raise LinkTimeout(
            f"no COMMAND_ACK for {name} after {self.timing.command_tries} tries of "
            f"{self.timing.command_timeout_s:g} s" + self.signing_hint()
        )

    def command_int(
        self,
        command: int,
        *,
        frame: int,
        params: tuple[float, float, float, float],
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
    ) -> None:
        """Send a COMMAND_INT (position in degrees, scaled here) until ACCEPTED."""
        sysid, compid = self.target
        name = command_name(command)
        for _ in range(self.timing.command_tries):
            self.mav.command_int_send(
                sysid,
                compid,
                frame,
                command,
                0,
                0,
                *params,
                deg_to_e7(lat_deg),
                deg_to_e7(lon_deg),
                alt_m,
            )
            if self._wait_ack(command, name) is not None:
                return
        raise LinkTimeout(
            f"no COMMAND_ACK for {name} after {self.timing.command_tries} tries of "
            f"{self.timing.command_timeout_s:g} s" + self.signing_hint()
        )

    def arm(self) -> None:
        self.command_long(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1,
                          achieved=lambda: self.armed is True)  # fmt: skip

    def disarm(self, *, force: bool = False) -> None:
        self.command_long(
            mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_DISARM_MAGIC if force else 0,
            achieved=lambda: self.armed is False,
        )  # fmt: skip

    def set_mode(self, name: str) -> None:
        """DO_SET_MODE with ArduCopter's custom mode number for `name`."""
        key = name.upper()
        if key not in SETTABLE_MODES:
            raise ValueError(f"unknown mode {name!r} (known: {', '.join(SETTABLE_MODES)})")
        vehicle = self.wait_vehicle()
        if not vehicle.is_ardupilot:
            raise VehicleRefused(
                f"mode names follow ArduCopter; this vehicle reports autopilot "
                f"{enum_text('MAV_AUTOPILOT', vehicle.autopilot)}"
            )
        base_mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        )
        self.command_long(mavlink2.MAV_CMD_DO_SET_MODE, base_mode, SETTABLE_MODES[key],
                          achieved=lambda: self.mode == key)  # fmt: skip

    def takeoff(self, alt_m: float) -> None:
        """GUIDED, then NAV_TAKEOFF to `alt_m` above home (the ArduPilot way)."""
        if not (math.isfinite(alt_m) and alt_m > 0):
            raise ValueError(
                f"take-off altitude must be a positive number of metres, got {alt_m!r}"
            )
        self.set_mode("GUIDED")
        self.command_long(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, alt_m)

    def start_mission(self) -> None:
        """AUTO, then MISSION_START (as MAVSDK does with ArduPilot); never arms."""
        self.set_mode("AUTO")
        self.command_long(mavlink2.MAV_CMD_MISSION_START, 0, 0)

    def hold(self) -> None:
        """Hold position: ArduCopter's LOITER."""
        self.set_mode("LOITER")

    def return_to_launch(self) -> None:
        self.command_long(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    def land(self) -> None:
        self.command_long(mavlink2.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0)

    def goto(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        """DO_REPOSITION to a point, altitude above home, switching to GUIDED if needed."""
        if not (-90 <= lat_deg <= 90 and -180 <= lon_deg <= 180 and math.isfinite(alt_m)):
            raise ValueError(f"goto target ({lat_deg!r}, {lon_deg!r}, {alt_m!r}) is out of range")
        self.command_int(
            mavlink2.MAV_CMD_DO_REPOSITION,
            frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            params=(-1.0, float(mavlink2.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, math.nan),
            lat_deg=lat_deg,
            lon_deg=lon_deg,
            alt_m=alt_m,
        )


__all__ = [
    "ARDUCOPTER_MODE_NAMES",
    "GCS_COMPONENT_ID",
    "GCS_SYSTEM_ID",
    "Link",
    "LinkError",
    "SETTABLE_MODES",
    "Timing",
    "Vehicle",
    "command_name",
    "enum_text",
    "mode_name",
    "open_mavlink2",
    "pymavlink_device",
]
